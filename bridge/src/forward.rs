//! Forwarding between one iceoryx2 domain and the Zenoh session, both ways, for every topic
//! the other side may need.
//!
//! A bridge is symmetric: it does not know on which side the plant is. For each topic, one
//! thread takes what this domain's processes publish and puts it on the link ("out"), and
//! one thread, for all topics, publishes in this domain what comes from the link ("in"). The
//! "in" thread's samples carry its iceoryx2 node id, and the "out" threads skip every sample
//! of that node, so nothing comes back the way it came; on the link, each side receives only
//! the other's publications (Zenoh `Locality::Remote`). A topic published on neither side
//! (ψ, published by vision or by the plant's motion capture, depending on the config) simply
//! never flows.
//!
//! Payloads are the `#[repr(C)]` messages' bytes as they lie in shared memory; a camera frame
//! goes as its pixel bytes with its [`FrameHeader`] as the Zenoh attachment. Received
//! samples are written straight into a loaned iceoryx2 sample ([`Publisher::forward`],
//! [`FramePublisher::forward`]) with the original sender's stamps, so that the processes on
//! either side cannot tell a bridged sample from a local one, except by its latency. Copies
//! per sample: out, shared memory → a Zenoh buffer (one copy; Zenoh then serialises it into
//! its batch); in, the Zenoh buffer(s) → the loaned sample (one copy).
//!
//! Topics not forwarded: the ground truth (`{domain}/eval/truth`), which only the plant's
//! evaluation reads and which must not reach the controller's and estimator's host.
//!
//! Hops recorded (`timing_bridge.json`): `{topic}_to_bridge`, from the sender's publish stamp
//! to the "out" thread taking the sample (same host); `{topic}_across_link`, from the
//! sender's publish stamp (the other host's clock) to the "in" thread taking it off the link.
//! The latter is the one-way network hop when both sides share `CLOCK_MONOTONIC` (one machine,
//! network namespaces); between real hosts it is off by the clocks' offset. On one clock
//! whatever the hosts: `controller_round_trip`, on the plant's side, from a state's publish
//! stamp to the bridge taking the torque that answers it (`TorqueCmd::state_seq` =
//! `PlantState::seq`) off the link: the remote controller's latency, network included, in
//! lockstep and in real time (where the plant itself reads torques only at its deadlines).

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context, Result};
use common::contract::{as_bytes, Described};
use common::msg::{FrameHeader, HeadPose, PlantState, TorqueCmd};
use ipc::node::Node;
use ipc::service::{Domain, Topic};
use ipc::timing::Timings;
use ipc::{monotonic_ns, FramePublisher, IpcError, Message, NodeId, Publisher};
use zenoh::bytes::ZBytes;
use zenoh::qos::CongestionControl;
use zenoh::sample::Locality;
use zenoh::Wait;

use crate::link;

/// What every forwarding thread shares.
#[derive(Clone)]
pub struct Shared {
    /// The iceoryx2 domain of this side.
    pub domain: Domain,
    /// The Zenoh session.
    pub session: zenoh::Session,
    /// The key prefix ([`link::key`]).
    pub prefix: String,
    /// Set when any thread stops (a signal, or an error): the others stop too.
    pub stop: Arc<AtomicBool>,
    /// The states this side sent, for `controller_round_trip`.
    pub sent: Arc<Mutex<SentStates>>,
}

/// The sequence numbers and publish stamps of the last states this side put on the link.
#[derive(Debug, Default)]
pub struct SentStates(VecDeque<(u64, u64)>);

impl SentStates {
    /// States remembered (a few periods of a controller's latency).
    const KEEP: usize = 256;

    fn push(&mut self, seq: u64, stamp: u64) {
        if self.0.len() == Self::KEEP {
            self.0.pop_front();
        }
        self.0.push_back((seq, stamp));
    }

    fn stamp_of(&self, seq: u64) -> Option<u64> {
        self.0
            .iter()
            .rev()
            .find(|(s, _)| *s == seq)
            .map(|(_, t)| *t)
    }
}

impl Shared {
    fn stopping(&self, node: &Node) -> bool {
        if node.stop_requested() {
            self.stop.store(true, Ordering::Relaxed);
        }
        self.stop.load(Ordering::Relaxed)
    }
}

/// The topics that cross: every topic but the ground truth (module docs). Exhaustive, so a new
/// topic needs a decision here.
pub fn forwarded(topic: Topic) -> bool {
    match topic {
        Topic::PlantState | Topic::Torque | Topic::HeadPose | Topic::CameraImage => true,
        Topic::EvalTruth => false,
    }
}

/// The byte offset of the `u64` field `name` of `M`, from the contract's field table.
fn field_offset<M: Described>(name: &str) -> Option<usize> {
    M::fields()
        .iter()
        .find(|f| f.name == name && f.scalar == common::contract::Scalar::U64 && f.count == 1)
        .map(|f| f.offset)
}

/// The byte offset of `stamp_publish_ns` in `M`.
fn stamp_offset<M: Described>() -> Result<usize> {
    field_offset::<M>("stamp_publish_ns")
        .ok_or_else(|| anyhow!("{} has no stamp_publish_ns field", M::TYPE_NAME))
}

fn stamp_at(bytes: &[u8], offset: usize) -> Option<u64> {
    let b: [u8; 8] = bytes.get(offset..offset + 8)?.try_into().ok()?;
    Some(u64::from_ne_bytes(b))
}

/// Hop names, one pair per topic (the timing table wants `'static` names).
fn hop_names(topic: Topic) -> (&'static str, &'static str) {
    match topic {
        Topic::PlantState => ("state_to_bridge", "state_across_link"),
        Topic::Torque => ("torque_to_bridge", "torque_across_link"),
        Topic::HeadPose => ("psi_to_bridge", "psi_across_link"),
        Topic::CameraImage => ("image_to_bridge", "image_across_link"),
        Topic::EvalTruth => ("truth_to_bridge", "truth_across_link"),
    }
}

/// Says when the peer's subscription to a topic appears or goes (a link up or down).
struct PeerWatch {
    service: String,
    matched: Option<bool>,
    last: Instant,
}

impl PeerWatch {
    const EVERY: Duration = Duration::from_millis(100);

    fn new(service: String) -> Self {
        Self {
            service,
            matched: None,
            last: Instant::now() - Self::EVERY,
        }
    }

    /// Looks (at most every [`Self::EVERY`]) whether the peer subscribes, says so when that
    /// changes, and returns true when the peer has just come.
    fn check(&mut self, publisher: &zenoh::pubsub::Publisher<'_>) -> bool {
        if self.last.elapsed() < Self::EVERY {
            return false;
        }
        self.last = Instant::now();
        let now = match publisher.matching_status().wait() {
            Ok(s) => s.matching(),
            Err(e) => {
                eprintln!("bridge: {}: cannot query the link: {e}", self.service);
                return false;
            }
        };
        let came = now && self.matched != Some(true);
        match (self.matched, now) {
            (Some(true), false) => eprintln!(
                "bridge: error: the link is down (no peer subscribes to {}); its samples are \
                 dropped until the peer is back",
                self.service
            ),
            (Some(false) | None, true) => {
                eprintln!(
                    "bridge: {}: the peer is connected, forwarding",
                    self.service
                )
            }
            _ => {}
        }
        self.matched = Some(now);
        came
    }
}

/// The history of a topic across the link: iceoryx2 gives a late subscriber the last sample
/// of a topic with history ([`ipc::Qos`]); so does the link. The last sample sent is
/// kept and sent again when the peer (re)appears, so that e.g. the plant's first state and
/// first camera frame, published before the peer bridge connected, still reach it.
struct History {
    keep: bool,
    last: Option<(ZBytes, Option<ZBytes>)>,
}

impl History {
    fn new(topic: Topic) -> Self {
        Self {
            keep: ipc::Qos::of(topic).history > 0,
            last: None,
        }
    }

    fn send(
        &mut self,
        publisher: &zenoh::pubsub::Publisher<'_>,
        service: &str,
        payload: ZBytes,
        attachment: Option<ZBytes>,
    ) -> Result<()> {
        if self.keep {
            self.last = Some((payload.clone(), attachment.clone()));
        }
        put(publisher, service, payload, attachment)
    }

    fn resend(&self, publisher: &zenoh::pubsub::Publisher<'_>, service: &str) -> Result<()> {
        match &self.last {
            Some((p, a)) => put(publisher, service, p.clone(), a.clone()),
            None => Ok(()),
        }
    }
}

fn put(
    publisher: &zenoh::pubsub::Publisher<'_>,
    service: &str,
    payload: ZBytes,
    attachment: Option<ZBytes>,
) -> Result<()> {
    publisher
        .put(payload)
        .attachment(attachment)
        .wait()
        .map_err(|e| anyhow!("cannot put {service} on the link: {e}"))
}

fn declare_publisher<'a>(shared: &'a Shared, topic: Topic) -> Result<zenoh::pubsub::Publisher<'a>> {
    let key = link::key(&shared.prefix, topic);
    shared
        .session
        .declare_publisher(key.clone())
        // Lockstep must lose nothing; a dead link has no subscriber, so nothing waits then.
        .congestion_control(CongestionControl::Block)
        .express(true)
        .allowed_destination(Locality::Remote)
        .wait()
        .map_err(|e| anyhow!("cannot declare the Zenoh publisher {key}: {e}"))
}

/// The "out" thread of a fixed-size topic: this domain's `M` (except `own`'s) to the link.
pub fn out_fixed<M: Message + Described>(shared: &Shared, own: NodeId) -> Result<Timings> {
    let topic = M::TOPIC;
    let mut node = Node::join(&shared.domain, &format!("bridge-{}", topic.spec().short))?;
    let input = node.input::<M>()?;
    let publisher = declare_publisher(shared, topic)?;
    let (to_bridge, _) = hop_names(topic);
    let mut watch = PeerWatch::new(input.service().to_owned());
    let offset = stamp_offset::<M>()?;
    let seq_offset = field_offset::<M>("seq").filter(|_| topic == Topic::PlantState);
    let mut last = History::new(topic);
    while !shared.stopping(&node) {
        if watch.check(&publisher) {
            last.resend(&publisher, input.service())?;
        }
        let Some((m, _)) = input.wait_from(Node::SLICE, |_, from| from != own)? else {
            continue;
        };
        let bytes = as_bytes(&m);
        if let Some(stamp) = stamp_at(bytes, offset) {
            node.hop_to_now(to_bridge, stamp);
            if let Some(seq) = seq_offset.and_then(|o| stamp_at(bytes, o)) {
                if let Ok(mut sent) = shared.sent.lock() {
                    sent.push(seq, stamp);
                }
            }
        }
        last.send(
            &publisher,
            input.service(),
            ZBytes::from(bytes.to_vec()),
            None,
        )?;
    }
    Ok(node.timings().clone())
}

/// The "out" thread of the camera frames.
pub fn out_frames(shared: &Shared, own: NodeId) -> Result<Timings> {
    let topic = Topic::CameraImage;
    let mut node = Node::join(&shared.domain, &format!("bridge-{}", topic.spec().short))?;
    let input = node.frame_input()?;
    let publisher = declare_publisher(shared, topic)?;
    let (to_bridge, _) = hop_names(topic);
    let mut watch = PeerWatch::new(input.service().to_owned());
    let mut last = History::new(topic);
    while !shared.stopping(&node) {
        if watch.check(&publisher) {
            last.resend(&publisher, input.service())?;
        }
        let Some(frame) = input.wait(Node::SLICE)? else {
            continue;
        };
        if frame.origin() == own {
            continue;
        }
        node.hop_to_now(to_bridge, frame.header().stamp_publish_ns);
        let pixels = ZBytes::from(frame.pixels().to_vec());
        let header = ZBytes::from(as_bytes(frame.header()).to_vec());
        // Return the shared-memory slot before the network send.
        drop(frame);
        last.send(&publisher, input.service(), pixels, Some(header))?;
    }
    Ok(node.timings().clone())
}

/// The "in" thread's publishers, made when a topic's first sample arrives.
#[derive(Default)]
struct InPorts {
    state: Option<Publisher<PlantState>>,
    torque: Option<Publisher<TorqueCmd>>,
    psi: Option<Publisher<HeadPose>>,
    frames: Option<(FramePublisher, usize)>,
}

fn forward_fixed<M: Message + Described>(
    shared: &Shared,
    node: &mut Node,
    port: &mut Option<Publisher<M>>,
    payload: &ZBytes,
) -> Result<()> {
    let publisher = match port {
        Some(p) => p,
        None => port.insert(node.output::<M>()?),
    };
    let bytes = payload.to_bytes();
    let now = monotonic_ns();
    if let Some(stamp) = stamp_at(&bytes, stamp_offset::<M>()?) {
        node.hop(hop_names(M::TOPIC).1, stamp, now);
    }
    // A torque answering a state this side sent: the controller's round trip, one clock.
    let answered = field_offset::<M>("state_seq")
        .filter(|_| M::TOPIC == Topic::Torque)
        .and_then(|o| stamp_at(&bytes, o));
    if let Some(seq) = answered {
        let sent = shared.sent.lock().ok().and_then(|s| s.stamp_of(seq));
        if let Some(stamp) = sent {
            node.hop("controller_round_trip", stamp, now);
        }
    }
    publisher
        .forward(&bytes)
        .with_context(|| format!("a sample from the link for {}", publisher.service()))?;
    Ok(())
}

fn forward_frame(
    node: &mut Node,
    port: &mut Option<(FramePublisher, usize)>,
    sample: &zenoh::sample::Sample,
) -> Result<()> {
    let header_bytes = sample
        .attachment()
        .map(|a| a.to_bytes().into_owned())
        .unwrap_or_default();
    let header: FrameHeader = common::contract::from_bytes(&header_bytes).ok_or_else(|| {
        anyhow!(
            "a camera frame from the link with a {}-byte header, not {}",
            header_bytes.len(),
            core::mem::size_of::<FrameHeader>()
        )
    })?;
    let len = sample.payload().len();
    if port.as_ref().is_none_or(|(_, max)| *max < len) {
        *port = None; // drop the smaller one first: one publisher per node and service
        *port = Some((node.frame_output(len)?, len));
    }
    let Some((publisher, _)) = port.as_ref() else {
        return Err(anyhow!("no camera frame publisher"));
    };
    node.hop_to_now(hop_names(Topic::CameraImage).1, header.stamp_publish_ns);
    publisher.forward(&header, len, sample.payload().slices())?;
    Ok(())
}

/// The "in" thread: everything the link brings, published in this domain. Joins the domain
/// as `node` (whose id the "out" threads skip).
pub fn inbound(shared: &Shared, mut node: Node) -> Result<Timings> {
    let key = format!("{}/v{}/**", shared.prefix, common::contract::WIRE_VERSION);
    let subscriber = shared
        .session
        .declare_subscriber(key.clone())
        .allowed_origin(Locality::Remote)
        .wait()
        .map_err(|e| anyhow!("cannot declare the Zenoh subscriber {key}: {e}"))?;
    let mut ports = InPorts::default();
    let mut bad = 0u64;
    while !shared.stopping(&node) {
        let sample = match subscriber.recv_timeout(Node::SLICE) {
            Ok(Some(s)) => s,
            Ok(None) => {
                node.refresh_outputs()?;
                continue;
            }
            Err(e) => return Err(anyhow!("the Zenoh subscriber {key} failed: {e}")),
        };
        let topic = link::topic_of(&shared.prefix, sample.key_expr().as_str());
        let done = match topic {
            Some(Topic::PlantState) => {
                forward_fixed(shared, &mut node, &mut ports.state, sample.payload())
            }
            Some(Topic::Torque) => {
                forward_fixed(shared, &mut node, &mut ports.torque, sample.payload())
            }
            Some(Topic::HeadPose) => {
                forward_fixed(shared, &mut node, &mut ports.psi, sample.payload())
            }
            Some(Topic::CameraImage) => forward_frame(&mut node, &mut ports.frames, &sample),
            Some(Topic::EvalTruth) | None => Err(anyhow!(
                "a sample on {} which this bridge does not forward",
                sample.key_expr()
            )),
        };
        if let Err(e) = done {
            // A malformed sample is the peer's problem: say it (a few times), drop it, go on.
            // A failure of this domain's shared memory stops the bridge.
            if e.downcast_ref::<IpcError>()
                .is_some_and(|e| !matches!(e, IpcError::Io { op: "forward", .. }))
            {
                return Err(e);
            }
            bad += 1;
            if bad <= 5 {
                eprintln!("bridge: dropped: {e:#}");
            }
        }
    }
    Ok(node.timings().clone())
}
