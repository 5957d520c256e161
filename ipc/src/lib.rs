//! How the processes of a run talk and run: the iceoryx2 transport of the wire messages of
//! [`common::msg`], and what every process builds its loop from.
//!
//! - the crate root: the thin typed layer over iceoryx2 0.10 that the plant, vision and
//!   controller share (described below);
//! - [`service`]: every service name of a run (`--domain`), and the whole wire contract
//!   derived from the topic table of [`common::contract`];
//! - [`node`]: the small runtime every process loop is built on;
//! - [`timing`]: per-hop latency histograms and their summaries;
//! - [`config`]: the run configuration file (TOML) all processes read;
//! - [`cli`]: the command-line arguments every process shares.
//!
//! One [`Participant`] per process owns the iceoryx2 node; it hands out a
//! [`Publisher`] / [`Subscriber`] per [`Message`] type. Every choice that both ends of a
//! service must agree on (service name, payload type name, [`Qos`], the iceoryx2 config)
//! is made here, so two processes built from this crate always open the same service.
//!
//! # Service settings ([`Qos`]) and why
//!
//! The values are each topic's entry of the table [`common::contract::Topic::spec`] (with the
//! settings of its notify service, [`NotifyQos`]), which the contract (`wire.json`, the C
//! header) is made from; the reasons:
//!
//! - **Safe overflow on, every topic**: a full subscriber buffer drops its *oldest*
//!   sample instead of blocking the publisher. A frozen or dead controller can therefore
//!   never block the plant's `publish`, and a slow vision process never blocks anyone.
//! - **History 1 for state and ψ**: a process that joins late (controller restarted
//!   mid-walk) receives the latest state/ψ at once instead of waiting for the next one.
//!   iceoryx2 delivers history when the *publisher* next sends or calls
//!   [`Publisher::update_connections`] — a publisher that is blocked waiting (lockstep
//!   plant waiting for its torque) must call it periodically or re-publish.
//!   Torque has history 0: a torque answers one state, a stale one is worthless.
//! - **Buffer 4**: lockstep keeps one message in flight; the slack lets a reader that
//!   was descheduled see the few most recent, and [`Subscriber::receive_latest`] drains.
//! - **Camera frames** (`{domain}/camera/image`, 230 kB each): buffer 2 and history 1, and a
//!   subscriber may hold 2 frames at once while it works on them in place
//!   ([`FrameSubscriber`]); the publisher's shared memory is sized for that.
//! - **Publishers 4, subscribers 8, nodes 16 per service**: a killed controller's port
//!   stays registered until dead-node cleanup runs, so a replacement (or a Python
//!   controller, or a logger) must fit next to it.
//!
//! # Wait strategies ([`WaitStrategy`])
//!
//! - [`WaitStrategy::BusyPoll`]: spin on the subscriber. Lowest latency (about 1–2 µs
//!   round trip) but burns a core; on a 2-core machine two busy-pollers starve a third
//!   process.
//! - [`WaitStrategy::Blocking`]: sleep on an iceoryx2 event (a `Listener` woken by the
//!   publisher's `Notifier`, a Unix datagram underneath). No CPU while idle; the wake-up
//!   costs a syscall on both sides and a scheduler hop (about 20 µs round trip).
//! - [`WaitStrategy::Hybrid`]: spin for a bounded time, then block. Gets busy-poll
//!   latency when the answer comes quickly (lockstep, fast controller) and frees the
//!   core when it does not (real time between periods).
//!
//! Blocking and hybrid subscribers create an event `Listener`; publishers always own a
//! `Notifier` and notify after every send, which costs (almost) nothing while no
//! listener is attached, so a busy-polling pair pays no syscalls.
//!
//! # Resources and cleanup
//!
//! All files live under the domain's iceoryx2 prefix (see [`service`]). Dropping
//! every port and the [`Participant`] removes them. A process killed with SIGKILL leaves
//! them behind; the next [`Participant::new`] in the same domain detects the dead node
//! (its monitoring lock is gone) and removes its resources, reporting how many in
//! [`Participant::dead_nodes_cleaned`].
//!
//! iceoryx2 installs SIGINT/SIGTERM handlers (installed when the participant is created):
//! the signals no longer kill the process but set a flag that
//! [`Participant::termination_requested`] reports, so the loop can exit and drop its
//! ports cleanly. Loops must poll it (blocking waits use timeouts for that reason).

use core::fmt::Debug;
use std::cell::Cell;
use std::time::{Duration, Instant};

use iceoryx2::node::NodeView;
use iceoryx2::node::NodeWaitFailure;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};

use crate::service::{Domain, Topic};
use common::contract::{OnTopic, Payload};
use common::msg::FrameHeader;

pub mod cli;
pub mod config;
mod frames;
pub mod node;
pub mod service;
pub mod timing;
mod topic;

pub use frames::{Frame, FramePublisher, FrameSubscriber};
pub use topic::{Publisher, Subscriber};

/// The iceoryx2 node a sample came from ([`Participant::node_id`], [`Subscriber::wait_from`],
/// [`Frame::origin`]): lets a process that both publishes and subscribes a topic (a bridge
/// between domains) tell its own samples from its peers'.
pub type NodeId = iceoryx2::identifiers::UniqueNodeId;

/// The iceoryx2 service type used between processes: shared memory, inter-process.
pub type Ipc = ipc::Service;

/// `CLOCK_MONOTONIC` now, in ns: the time base of every `stamp_*_ns` field. The clock is
/// system-wide, so stamps taken in different processes are comparable.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

pub use common::contract::{NotifyQos, Qos};

/// A wire type with its topic: what [`Participant::publisher`] and
/// [`Participant::subscriber`] accept. Every [`wire_message!`](common::wire_message) declared
/// with a `#[topic(…)]` is one; a topic's entry of the table says how its services are opened.
pub trait Message: OnTopic + Debug + Copy + ZeroCopySend + 'static {}

impl<M: OnTopic + Debug + Copy + ZeroCopySend + 'static> Message for M {}

/// A port whose connections can be refreshed: iceoryx2 delivers a publisher's history to a
/// subscriber that joined late only when the publisher sends or updates its connections, so
/// an idle publisher must do the latter now and then ([`crate::node::Node`] does it for its
/// outputs while it waits).
pub trait Refresh {
    /// Connects subscribers that joined since, delivering their history.
    fn refresh(&self) -> Result<(), String>;
}

/// How a [`Subscriber`] waits for the next message (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitStrategy {
    /// Spin on the subscriber until a message arrives or the timeout passes.
    BusyPoll,
    /// Sleep on the topic's iceoryx2 event until notified or the timeout passes.
    Blocking,
    /// Spin for `spin`, then sleep as [`WaitStrategy::Blocking`].
    Hybrid {
        /// How long to spin before blocking.
        spin: Duration,
    },
}

impl WaitStrategy {
    fn needs_listener(self) -> bool {
        !matches!(self, WaitStrategy::BusyPoll)
    }
}

/// Waits up to `timeout` for `poll` to yield something, with `strategy`: spinning, then
/// (blocking, hybrid) sleeping on `listener`, the topic's event. A notification that arrived
/// between a poll and the sleep is still pending, so the sleep returns at once: no lost
/// wake-up; a stale one only costs one more poll. `Ok(None)` on timeout.
/// The longest single sleep on a listener. A publisher that sends without notifying (against
/// the contract) is still seen within this, not after the whole timeout, and said once
/// ([`Unnotified`]).
pub const SLEEP_SLICE: Duration = Duration::from_millis(10);

/// Samples that came without their notify event, on one subscriber: said once, naming the
/// service, when [`Unnotified::STREAK`] sleeps in a row ended without an event and found a
/// sample (one such sleep can be a sample whose notify was still on its way).
#[derive(Debug, Default)]
pub struct Unnotified {
    streak: Cell<u32>,
    said: Cell<bool>,
    count: Cell<u64>,
}

impl Unnotified {
    /// Consecutive unnotified samples before it is said.
    pub const STREAK: u32 = 3;

    /// A sample was received after a sleep that ended with (`notified`) or without an event.
    fn saw(&self, notified: bool, service: &str) {
        if notified {
            self.streak.set(0);
            return;
        }
        self.count.set(self.count.get() + 1);
        self.streak.set(self.streak.get() + 1);
        if self.streak.get() >= Self::STREAK && !self.said.replace(true) {
            eprintln!(
                "{service}: samples arrive without an event on {service}/notify: their publisher \
                 does not notify after sending, as the contract asks; each wait for one lasts up \
                 to {} ms instead of ending at once",
                SLEEP_SLICE.as_millis()
            );
        }
    }

    /// Samples received so far after a sleep that ended without their event.
    pub fn count(&self) -> u64 {
        self.count.get()
    }
}

fn wait_with<T>(
    strategy: WaitStrategy,
    listener: Option<&Listener<Ipc>>,
    service: &str,
    timeout: Duration,
    unnotified: &Unnotified,
    mut poll: impl FnMut() -> Result<Option<T>, IpcError>,
) -> Result<Option<T>, IpcError> {
    let start = Instant::now();
    let spin = match strategy {
        WaitStrategy::BusyPoll => timeout,
        WaitStrategy::Blocking => Duration::ZERO,
        WaitStrategy::Hybrid { spin } => spin.min(timeout),
    };
    // Whether the last sleep ended without an event.
    let mut slept_unwoken = false;
    loop {
        if let Some(t) = poll()? {
            if listener.is_some() && start.elapsed() >= spin {
                unnotified.saw(!slept_unwoken, service);
            }
            return Ok(Some(t));
        }
        let elapsed = start.elapsed();
        if elapsed >= timeout {
            return Ok(None);
        }
        if elapsed < spin {
            core::hint::spin_loop();
            continue;
        }
        let Some(listener) = listener else {
            continue;
        };
        let mut woke = false;
        let sleep = (timeout - elapsed).min(SLEEP_SLICE);
        let waited = listener.timed_wait(|_| woke = true, sleep);
        slept_unwoken = !woke;
        match waited {
            Ok(_) => {}
            // A signal (SIGTERM, SIGINT) woke the wait: a timeout to the caller, whose loop
            // then sees `termination_requested` and stops cleanly.
            Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => return Ok(None),
            Err(e) => {
                return Err(IpcError::Io {
                    op: "wait",
                    service: service.to_owned(),
                    reason: format!("{e:?}"),
                })
            }
        }
    }
}

/// What went wrong in the IPC layer; every variant names the service involved.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The domain's iceoryx2 prefix or a service name was rejected by iceoryx2.
    #[error("invalid iceoryx2 name {name:?}: {reason}")]
    InvalidName {
        /// The rejected name.
        name: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// The iceoryx2 node could not be created.
    #[error("cannot create the iceoryx2 node {node:?} in domain {domain:?}: {reason}")]
    Node {
        /// Node name.
        node: String,
        /// The domain.
        domain: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// The service exists with a different payload layout: the peer was built from a
    /// different version of `common::msg` (or declares the type differently).
    #[error(
        "service {service:?} carries {theirs}, but this process speaks {ours}: the peer \
         was built with another wire version or message layout; both sides must use the same \
         common::msg (wire version {version})",
        version = common::contract::WIRE_VERSION
    )]
    IncompatibleTypes {
        /// The service.
        service: String,
        /// Our payload: type name, size and alignment.
        ours: String,
        /// What the existing service carries (read from its static config), or "an unknown
        /// type" if it could not be read.
        theirs: String,
    },
    /// The service exists with settings (buffer, history, port counts, overflow,
    /// deadline…) below what we require: the peer uses another `Qos`.
    #[error(
        "service {service:?} exists with incompatible settings ({detail}); the contract's are \
         {expected}"
    )]
    IncompatibleSettings {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        detail: String,
        /// The settings the contract requires ([`Qos`] or [`NotifyQos`], as Rust prints them).
        expected: String,
    },
    /// Opening or creating the service failed for another reason.
    #[error("cannot open or create service {service:?}: {reason}")]
    Service {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// A port (publisher, subscriber, notifier, listener) could not be created.
    #[error("cannot create a {port} on service {service:?}: {reason}")]
    Port {
        /// Which kind of port.
        port: &'static str,
        /// The service.
        service: String,
        /// iceoryx2's reason (e.g. the service's port limit is reached).
        reason: String,
    },
    /// Sending, receiving or waiting failed at run time.
    #[error("{op} on service {service:?} failed: {reason}")]
    Io {
        /// The operation (`send`, `receive`, `wait`).
        op: &'static str,
        /// The service.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
}

/// The iceoryx2 configuration every process uses: iceoryx2's global config (its defaults,
/// or the user's `iceoryx2.toml`), with dead-node cleanup on node creation off because
/// [`Participant::new`] runs it itself to count the cleaned nodes. The prefix is iceoryx2's
/// own, the same for every domain, so that iceoryx2's `iox2` command line sees every run's
/// services without a config of its own; domains are told apart by their names (services
/// `{domain}/…`, nodes `{domain}.{role}-{pid}`).
pub fn iceoryx2_config() -> Config {
    let mut config = Config::global_config().clone();
    config.global.node.cleanup_dead_nodes_on_creation = false;
    config
}

/// One process's membership in a domain: owns the iceoryx2 node.
///
/// Not `Send`: create it in the thread that runs the loop.
#[derive(Debug)]
pub struct Participant {
    // `Option` only so that `Drop` can drop the node before releasing the domain.
    node: Option<Node<Ipc>>,
    config: Config,
    domain: Domain,
    node_name: String,
    dead_nodes_cleaned: u64,
    dead_nodes_failed: u64,
    terminated: Cell<bool>,
}

impl Participant {
    /// Joins `domain` as `role` (e.g. `"plant"`): creates the node `{role}-{pid}`, removes
    /// what dead nodes of this domain left behind, and installs iceoryx2's SIGINT/SIGTERM
    /// handling.
    pub fn new(domain: &Domain, role: &str) -> Result<Self, IpcError> {
        // iceoryx2 warns on every start that it found no config file (we build the config in
        // code, on purpose); keep its errors, drop that noise. IOX2_LOG_LEVEL still overrides.
        set_log_level_from_env_or(LogLevel::Error);
        let config = iceoryx2_config();
        let node_name = domain.node_name(role);
        let name = NodeName::new(&node_name).map_err(|e| IpcError::InvalidName {
            name: node_name.clone(),
            reason: format!("{e:?}"),
        })?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .create::<Ipc>()
            .map_err(|e| IpcError::Node {
                node: node_name.clone(),
                domain: domain.to_string(),
                reason: format!("{e:?}"),
            })?;
        let (cleaned, failed) = clean_dead_nodes(&config, domain);
        let participant = Self {
            node: Some(node),
            config,
            domain: domain.clone(),
            node_name,
            dead_nodes_cleaned: cleaned,
            dead_nodes_failed: failed,
            terminated: Cell::new(false),
        };
        // The first query installs iceoryx2's signal handlers (lazily, process-wide).
        participant.termination_requested();
        Ok(participant)
    }

    /// The domain this participant lives in.
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// The node name, `{domain}.{role}-{pid}`.
    pub fn node_name(&self) -> &str {
        &self.node_name
    }

    /// The underlying iceoryx2 node (for WaitSets, discovery, custom services).
    pub fn node(&self) -> &Node<Ipc> {
        self.node.as_ref().expect("the node lives until drop")
    }

    /// The iceoryx2 config of this participant's domain ([`iceoryx2_config`]).
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The id of this participant's iceoryx2 node, which every sample it publishes carries.
    pub fn node_id(&self) -> NodeId {
        *self.node().id()
    }

    /// Dead nodes of this domain whose resources were removed when joining (dead nodes of
    /// other domains are removed too, and not counted).
    pub fn dead_nodes_cleaned(&self) -> u64 {
        self.dead_nodes_cleaned
    }

    /// Dead nodes that could not be cleaned (permissions, or another process is cleaning).
    pub fn dead_nodes_failed(&self) -> u64 {
        self.dead_nodes_failed
    }

    /// True once SIGINT or SIGTERM was received (sticky). Cheap enough to call every
    /// loop iteration (a `nanosleep(0)` syscall; iceoryx2 has no lighter public query).
    pub fn termination_requested(&self) -> bool {
        if !self.terminated.get() {
            match self.node().wait(Duration::ZERO) {
                Ok(()) => {}
                Err(NodeWaitFailure::TerminationRequest | NodeWaitFailure::Interrupt) => {
                    self.terminated.set(true)
                }
            }
        }
        self.terminated.get()
    }

    /// Opens (or creates) `M`'s service and its event service, and a publisher on it.
    pub fn publisher<M: Message>(&self) -> Result<Publisher<M>, IpcError> {
        let service = self.pubsub::<M>()?;
        let name = self.domain.service_name(M::TOPIC);
        let publisher = service
            .publisher_builder()
            .create()
            .map_err(|e| port_error("publisher", &name, e))?;
        Ok(Publisher::new(publisher, self.notifier(M::TOPIC)?, name))
    }

    /// Opens (or creates) `M`'s service and a subscriber waiting with `strategy`
    /// ([`WaitStrategy::Blocking`] and [`WaitStrategy::Hybrid`] also open the event service
    /// and attach a listener).
    pub fn subscriber<M: Message>(
        &self,
        strategy: WaitStrategy,
    ) -> Result<Subscriber<M>, IpcError> {
        let service = self.pubsub::<M>()?;
        let name = self.domain.service_name(M::TOPIC);
        let subscriber = service
            .subscriber_builder()
            .buffer_size(Qos::of(M::TOPIC).buffer)
            .create()
            .map_err(|e| port_error("subscriber", &name, e))?;
        let listener = self.listener_for(M::TOPIC, strategy)?;
        Ok(Subscriber::new(subscriber, listener, strategy, name))
    }

    /// A publisher of camera frames of up to `max_bytes` pixel bytes on
    /// `{domain}/camera/image`.
    pub fn frame_publisher(&self, max_bytes: usize) -> Result<FramePublisher, IpcError> {
        let topic = Topic::CameraImage;
        let service = self.frames_pubsub()?;
        let name = self.domain.service_name(topic);
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(max_bytes)
            .allocation_strategy(AllocationStrategy::Static)
            .create()
            .map_err(|e| port_error("publisher", &name, e))?;
        Ok(FramePublisher::new(publisher, self.notifier(topic)?, name))
    }

    /// A subscriber of camera frames, waiting with `strategy`.
    pub fn frame_subscriber(&self, strategy: WaitStrategy) -> Result<FrameSubscriber, IpcError> {
        let topic = Topic::CameraImage;
        let service = self.frames_pubsub()?;
        let name = self.domain.service_name(topic);
        let subscriber = service
            .subscriber_builder()
            .buffer_size(Qos::of(topic).buffer)
            .create()
            .map_err(|e| port_error("subscriber", &name, e))?;
        let listener = self.listener_for(topic, strategy)?;
        Ok(FrameSubscriber::new(subscriber, listener, strategy, name))
    }

    fn notifier(&self, topic: Topic) -> Result<Notifier<Ipc>, IpcError> {
        self.event(topic)?
            .notifier_builder()
            .default_event_id(EventId::new(topic.spec().notify.event_id))
            .create()
            .map_err(|e| port_error("notifier", &self.domain.event_service_name(topic), e))
    }

    fn listener_for(
        &self,
        topic: Topic,
        strategy: WaitStrategy,
    ) -> Result<Option<Listener<Ipc>>, IpcError> {
        if !strategy.needs_listener() {
            return Ok(None);
        }
        self.event(topic)?
            .listener_builder()
            .create()
            .map(Some)
            .map_err(|e| port_error("listener", &self.domain.event_service_name(topic), e))
    }

    /// Opens or creates the publish-subscribe service of `topic`: `attempt` runs iceoryx2's
    /// builder (payload and header types differ between fixed messages and frames, so the
    /// builder chain is the caller's), retried while the service is half-created by another
    /// process; `ours` names our side in errors.
    fn open_pubsub<F>(
        &self,
        topic: Topic,
        ours: fn() -> String,
        attempt: impl Fn(&ServiceName, Qos) -> Result<F, PublishSubscribeOpenOrCreateError>,
    ) -> Result<F, IpcError> {
        let name = self.domain.service_name(topic);
        let service_name = ServiceName::new(&name).map_err(|e| IpcError::InvalidName {
            name: name.clone(),
            reason: format!("{e:?}"),
        })?;
        let qos = Qos::of(topic);
        let mut last = None;
        // Two processes creating the same service at the same instant can observe a
        // half-created service ("system in flux"); retrying resolves it.
        for _ in 0..20 {
            match attempt(&service_name, qos) {
                Ok(factory) => return Ok(factory),
                Err(PublishSubscribeOpenOrCreateError::SystemInFlux) => {
                    last = Some("system in flux".to_owned());
                    std::thread::sleep(Duration::from_millis(5));
                }
                Err(PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(e)) => {
                    return Err(self.pubsub_open_error(&service_name, qos, ours(), e));
                }
                Err(e) => {
                    return Err(IpcError::Service {
                        service: name,
                        reason: format!("{e:?}"),
                    })
                }
            }
        }
        Err(IpcError::Service {
            service: name,
            reason: last.unwrap_or_default(),
        })
    }

    fn pubsub<M: Message>(
        &self,
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, M, ()>, IpcError>
    {
        const {
            assert!(
                matches!(M::TOPIC.spec().payload, Payload::Fixed),
                "a byte-slice topic's header is not a fixed-size message: use the frame ports"
            )
        };
        self.open_pubsub(M::TOPIC, describe_message::<M>, |name, qos| {
            self.node()
                .service_builder(name)
                .publish_subscribe::<M>()
                .history_size(qos.history)
                .subscriber_max_buffer_size(qos.buffer)
                .subscriber_max_borrowed_samples(qos.max_borrowed_samples)
                .max_publishers(qos.max_publishers)
                .max_subscribers(qos.max_subscribers)
                .max_nodes(qos.max_nodes)
                .enable_safe_overflow(true)
                .open_or_create()
        })
    }

    fn frames_pubsub(
        &self,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, [u8], FrameHeader>,
        IpcError,
    > {
        self.open_pubsub(Topic::CameraImage, describe_frames, |name, qos| {
            self.node()
                .service_builder(name)
                .publish_subscribe::<[u8]>()
                .user_header::<FrameHeader>()
                .history_size(qos.history)
                .subscriber_max_buffer_size(qos.buffer)
                .subscriber_max_borrowed_samples(qos.max_borrowed_samples)
                .max_publishers(qos.max_publishers)
                .max_subscribers(qos.max_subscribers)
                .max_nodes(qos.max_nodes)
                .enable_safe_overflow(true)
                .open_or_create()
        })
    }

    /// The error for a failed open; on `IncompatibleTypes` it reads what the existing
    /// service carries from its static config, so the message names both sides.
    fn pubsub_open_error(
        &self,
        service: &ServiceName,
        qos: Qos,
        ours: String,
        e: PublishSubscribeOpenError,
    ) -> IpcError {
        use PublishSubscribeOpenError as E;
        let name = service.as_str().to_owned();
        match e {
            E::IncompatibleTypes => IpcError::IncompatibleTypes {
                service: name,
                ours,
                theirs: existing_type(service, &self.config)
                    .unwrap_or_else(|| "an unknown type".to_owned()),
            },
            E::IncompatibleMessagingPattern
            | E::IncompatibleAttributes
            | E::DoesNotSupportRequestedMinBufferSize
            | E::DoesNotSupportRequestedMinHistorySize
            | E::DoesNotSupportRequestedMinSubscriberBorrowedSamples
            | E::DoesNotSupportRequestedAmountOfPublishers
            | E::DoesNotSupportRequestedAmountOfSubscribers
            | E::DoesNotSupportRequestedAmountOfNodes
            | E::IncompatibleOverflowBehavior => IpcError::IncompatibleSettings {
                service: name,
                detail: format!("{e:?}"),
                expected: format!("{qos:?}"),
            },
            other => IpcError::Service {
                service: name,
                reason: format!("{other:?}"),
            },
        }
    }

    fn event(
        &self,
        topic: Topic,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>, IpcError> {
        let name = self.domain.event_service_name(topic);
        let service_name = ServiceName::new(&name).map_err(|e| IpcError::InvalidName {
            name: name.clone(),
            reason: format!("{e:?}"),
        })?;
        let n = topic.spec().notify;
        let mut last = None;
        for _ in 0..20 {
            let mut builder = self
                .node()
                .service_builder(&service_name)
                .event()
                .max_notifiers(n.max_notifiers)
                .max_listeners(n.max_listeners)
                .max_nodes(n.max_nodes)
                .event_id_max_value(n.event_id_max_value);
            builder = match n.notifier_created_event {
                Some(id) => builder.notifier_created_event(EventId::new(id)),
                None => builder.disable_notifier_created_event(),
            };
            builder = match n.notifier_dropped_event {
                Some(id) => builder.notifier_dropped_event(EventId::new(id)),
                None => builder.disable_notifier_dropped_event(),
            };
            builder = match n.notifier_dead_event {
                Some(id) => builder.notifier_dead_event(EventId::new(id)),
                None => builder.disable_notifier_dead_event(),
            };
            builder = match n.deadline_ns {
                Some(ns) => builder.deadline(Duration::from_nanos(ns)),
                None => builder.disable_deadline(),
            };
            let result = builder.open_or_create();
            match result {
                Ok(factory) => return Ok(factory),
                Err(EventOpenOrCreateError::SystemInFlux) => {
                    last = Some("system in flux".to_owned());
                    std::thread::sleep(Duration::from_millis(5));
                }
                Err(EventOpenOrCreateError::EventOpenError(
                    e @ (EventOpenError::IncompatibleDeadline
                    | EventOpenError::IncompatibleNotifierCreatedEvent
                    | EventOpenError::IncompatibleNotifierDroppedEvent
                    | EventOpenError::IncompatibleNotifierDeadEvent
                    | EventOpenError::IncompatibleAttributes
                    | EventOpenError::IncompatibleMessagingPattern
                    | EventOpenError::DoesNotSupportRequestedAmountOfNotifiers
                    | EventOpenError::DoesNotSupportRequestedAmountOfListeners
                    | EventOpenError::DoesNotSupportRequestedAmountOfNodes
                    | EventOpenError::DoesNotSupportRequestedMaxEventId),
                )) => {
                    return Err(IpcError::IncompatibleSettings {
                        service: name,
                        detail: format!("{e:?}"),
                        expected: format!("{n:?}"),
                    })
                }
                Err(e) => {
                    return Err(IpcError::Service {
                        service: name,
                        reason: format!("{e:?}"),
                    })
                }
            }
        }
        Err(IpcError::Service {
            service: name,
            reason: last.unwrap_or_default(),
        })
    }
}

fn port_error(port: &'static str, service: &str, e: impl Debug) -> IpcError {
    IpcError::Port {
        port,
        service: service.to_owned(),
        reason: format!("{e:?}"),
    }
}

/// How our side of a fixed-size topic is named in errors: its type name and size, e.g.
/// "`biped::v2::PlantState` (352 bytes)".
fn describe_message<M: Message>() -> String {
    // SAFETY: reading the derive-generated constant name.
    let name = unsafe { <M as ZeroCopySend>::type_name() };
    format!("`{name}` ({} bytes)", core::mem::size_of::<M>())
}

/// How our side of the camera topic is named in errors.
fn describe_frames() -> String {
    // SAFETY: as above.
    let header = unsafe { <FrameHeader as ZeroCopySend>::type_name() };
    format!(
        "`u8` slices with header `{header}` ({} bytes)",
        core::mem::size_of::<FrameHeader>()
    )
}

/// What the existing publish-subscribe service `service` carries, from its static config.
fn existing_type(service: &ServiceName, config: &Config) -> Option<String> {
    use iceoryx2::service::messaging_pattern::MessagingPattern;
    use iceoryx2::service::Service as _;
    let details = Ipc::details(service, config, MessagingPattern::PublishSubscribe).ok()??;
    let t = details
        .static_details
        .publish_subscribe()
        .message_type_details();
    let (p, h) = (&t.payload, &t.user_header);
    let header = h.type_name().to_string();
    Some(if header == "()" {
        format!("`{}` ({} bytes)", p.type_name(), p.size())
    } else {
        format!(
            "`{}` slices with header `{header}` ({} bytes)",
            p.type_name(),
            h.size()
        )
    })
}

/// Removes what `domain`'s dead nodes (processes killed with SIGKILL) left behind; returns
/// how many were removed, and how many could not be (permissions, or another process is
/// cleaning them). Other domains' dead nodes are left to their own next participant (or
/// `biped leftovers --clean`), so that runs on other domains never race for them.
fn clean_dead_nodes(config: &Config, domain: &Domain) -> (u64, u64) {
    let (mut cleaned, mut failed) = (0, 0);
    let _ = Node::<Ipc>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            let ours = view
                .details()
                .as_ref()
                .is_some_and(|d| domain.owns_node(d.name().as_str()));
            if ours {
                match view.try_remove_stale_resources() {
                    Ok(_) => cleaned += 1,
                    Err(_) => failed += 1,
                }
            }
        }
        CallbackProgression::Continue
    });
    (cleaned, failed)
}

/// Every entry (files and directories) of `/dev/shm` and, recursively, of iceoryx2's root
/// (`/tmp/iceoryx2/`): where iceoryx2 keeps its resources.
pub fn resource_entries() -> Vec<std::path::PathBuf> {
    set_log_level_from_env_or(LogLevel::Error);
    let mut found = Vec::new();
    let root = Config::global_config().global.root_path().to_string();
    let mut dirs = vec![std::path::PathBuf::from("/dev/shm"), root.into()];
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                dirs.push(path.clone());
            }
            found.push(path);
        }
    }
    found.sort();
    found
}

/// Files of `domain` currently present in `/dev/shm` and under iceoryx2's root: those of its
/// services (their names carry the service's hash) and of its nodes (their names or
/// directories carry the node's id). Empty after a clean shutdown of every participant; used
/// by tests and benchmarks to prove nothing leaked.
pub fn domain_files(domain: &Domain) -> Vec<std::path::PathBuf> {
    use iceoryx2::service::messaging_pattern::MessagingPattern;
    use iceoryx2::service::service_hash::ServiceHash;
    type Hasher = <Ipc as iceoryx2::service::Service>::ServiceNameHasher;
    let mut marks: Vec<String> = Vec::new();
    for topic in Topic::ALL {
        for (name, pattern) in [
            (
                domain.service_name(topic),
                MessagingPattern::PublishSubscribe,
            ),
            (domain.event_service_name(topic), MessagingPattern::Event),
        ] {
            if let Ok(n) = ServiceName::new(&name) {
                marks.push(ServiceHash::new::<Hasher>(&n, pattern).as_str().to_owned());
            }
        }
    }
    let _ = Node::<Ipc>::list(&iceoryx2_config(), |state| {
        let (id, details) = match &state {
            NodeState::Alive(v) => (v.id().to_string(), v.details().clone()),
            NodeState::Dead(v) => (v.id().to_string(), v.details().clone()),
            NodeState::Inaccessible(id) | NodeState::Undefined(id) => (id.to_string(), None),
        };
        if details.is_some_and(|d| domain.owns_node(d.name().as_str())) {
            marks.push(id);
        }
        CallbackProgression::Continue
    });
    resource_entries()
        .into_iter()
        .filter(|p| !p.is_dir())
        .filter(|p| {
            let s = p.to_string_lossy();
            marks.iter().any(|m| s.contains(m.as_str()))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::contract::Described;
    use common::msg::{HeadPose, PlantState, TorqueCmd};

    #[test]
    fn iceoryx2_type_names_are_the_described_ones() {
        // SAFETY: `type_name` is unsafe only because implementors promise uniqueness.
        let names = unsafe {
            [
                PlantState::type_name(),
                TorqueCmd::type_name(),
                HeadPose::type_name(),
                FrameHeader::type_name(),
            ]
        };
        assert_eq!(
            names,
            [
                PlantState::TYPE_NAME,
                TorqueCmd::TYPE_NAME,
                HeadPose::TYPE_NAME,
                FrameHeader::TYPE_NAME,
            ]
        );
    }

    #[test]
    fn qos_history_fits_the_buffer() {
        for topic in Topic::ALL {
            let q = Qos::of(topic);
            assert!(q.history <= q.buffer, "{topic:?}");
            assert!(q.max_publishers >= 2, "a replacement publisher must fit");
        }
    }

    #[test]
    fn monotonic_clock_advances() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(b >= a && a > 0);
    }

    #[test]
    fn round_trip_in_one_process() -> Result<(), IpcError> {
        let domain = Domain::unique("unit");
        {
            let p = Participant::new(&domain, "unit")?;
            let tx = p.publisher::<TorqueCmd>()?;
            let rx = p.subscriber::<TorqueCmd>(WaitStrategy::Blocking)?;
            for seq in 0..3 {
                let cmd = TorqueCmd {
                    seq,
                    ..Default::default()
                };
                assert_eq!(tx.publish(&cmd)?, 1);
            }
            let got = rx
                .wait_for(Duration::from_secs(1), |m| m.seq == 1)?
                .expect("seq 1 arrives");
            assert_eq!(got.seq, 1);
            assert!(got.stamp_publish_ns > 0);
            assert_eq!(rx.receive_latest()?.map(|m| m.seq), Some(2));
            assert_eq!(rx.wait(Duration::from_millis(5))?, None);
            assert!(!domain_files(&domain).is_empty());
        }
        assert_eq!(domain_files(&domain), Vec::<std::path::PathBuf>::new());
        Ok(())
    }

    #[test]
    fn frames_are_read_in_place() -> Result<(), IpcError> {
        let domain = Domain::unique("frames");
        {
            let p = Participant::new(&domain, "unit")?;
            let tx = p.frame_publisher(12)?;
            let rx = p.frame_subscriber(WaitStrategy::Blocking)?;
            let reached = tx.publish_with(12, |h, px| {
                h.seq = 7;
                h.width = 2;
                h.height = 2;
                px.copy_from_slice(&[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]);
            })?;
            assert_eq!(reached, 1);
            let f = rx.wait(Duration::from_secs(1))?.expect("a frame");
            assert_eq!((f.header().seq, f.header().width), (7, 2));
            assert!(f.header().stamp_publish_ns > 0);
            assert_eq!(f.pixels()[11], 12);
            let loaned = tx.publish_with(13, |_, _| {});
            assert!(
                loaned.is_err(),
                "a frame larger than the publisher's maximum"
            );
        }
        assert_eq!(domain_files(&domain), Vec::<std::path::PathBuf>::new());
        Ok(())
    }

    #[test]
    fn a_peer_of_another_type_is_named() -> Result<(), IpcError> {
        // A peer that opened the state topic with another payload (here: the torque type
        // under the state's service name, as an old or foreign build would).
        #[derive(Debug, Clone, Copy, ZeroCopySend)]
        #[repr(C)]
        #[type_name("biped::v1::PlantState")]
        struct OldState {
            seq: u64,
        }
        impl OnTopic for OldState {
            const TOPIC: Topic = Topic::PlantState;
            fn seq(&self) -> u64 {
                self.seq
            }
            fn set_stamp_publish_ns(&mut self, _: u64) {}
        }
        let domain = Domain::unique("types");
        let p = Participant::new(&domain, "unit")?;
        let _old = p.publisher::<OldState>()?;
        let err = p
            .subscriber::<PlantState>(WaitStrategy::BusyPoll)
            .expect_err("refused");
        let text = err.to_string();
        assert!(text.contains("biped::v1::PlantState"), "{text}");
        assert!(text.contains(PlantState::TYPE_NAME), "{text}");
        assert!(
            text.contains("8 bytes") && text.contains("352 bytes"),
            "{text}"
        );
        Ok(())
    }
}
