//! `biped-view`: the live run over the Foxglove WebSocket protocol on 127.0.0.1.
//!
//! One more subscriber process on a domain, joined through the node runtime like every peer.
//! It only reads: its subscribers are polled at the view's own rate and open no event
//! listener, so the plant's `publish` notifies nobody more than without it, and the
//! services' safe overflow drops the oldest sample of a view that falls behind instead of
//! blocking the publisher; it runs at nice 10, below the loop's processes (which run
//! SCHED_FIFO in real time). It outlives plant runs like the controller and the vision
//! process: a new run id starts the picture again.
//!
//! | channel | schema | content |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransforms` | `world` → every link (the URDF's names), from the state's joint angles and the truth's floating base through the plant's forward kinematics |
//! | `/robot_description` | JSON `{"urdf"}` | the robot model, to each client that subscribes and once a second |
//! | `/joints` | JSON | q1..q17 and q̇1..q̇17 (rad, rad/s, paper numbering), support foot, steps, simulated time |
//! | `/psi` | JSON | each ψ: head position (m) and orientation in Σ_R, quality, validity, source, its age |
//! | `/hops` | JSON | once a second, since the run started: the hops the wire stamps tell (state → controller, state → torque, the law's compute time, ψ capture → publish) and the age of what the view shows (µs percentiles) |
//! | `/events` | `foxglove.Log` | a new plant run, a run that ended |
//!
//! Message times are the wall clock (`CLOCK_REALTIME`), as a live source's should be; the
//! simulated time is in the payloads.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use common::msg::{state_flags, HeadPose, PlantState, TorqueCmd};
use common::Side;
use foxglove::messages::log::Level;
use foxglove::messages::{FrameTransforms, Log};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Context, PartialMetadata, Schema, WebSocketServer};
use ipc::node::Node;
use ipc::service::Domain;
use ipc::{monotonic_ns, Subscriber, WaitStrategy};
use model::Humanoid;
use plant::eval::Truth;
use plant::record::{link_names, StatePoses};

/// `biped-view`'s arguments.
#[derive(Debug, clap::Args)]
pub struct ViewArgs {
    /// The domain of the run to show (`biped run` prints it; the processes' `--domain`).
    #[arg(long)]
    pub domain: String,
    /// The TCP port on 127.0.0.1 (0: a free one; the port is printed either way).
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// Pictures (transforms, joint angles) sent per second of wall clock.
    #[arg(long, default_value_t = 30.0)]
    pub rate: f64,
}

/// The view's nice value: it yields the CPU to the loop's processes.
const VIEW_NICE: i32 = 10;

/// States kept to pair with the truth of the same step (a subscriber's buffer holds 4).
const KEEP: usize = 8;

/// The view's channels.
struct Channels {
    tf: foxglove::Channel<FrameTransforms>,
    description: Arc<foxglove::RawChannel>,
    joints: Arc<foxglove::RawChannel>,
    psi: Arc<foxglove::RawChannel>,
    hops: Arc<foxglove::RawChannel>,
    events: foxglove::Channel<Log>,
}

fn json_channel(
    ctx: &Arc<Context>,
    topic: &str,
    schema: serde_json::Value,
) -> Result<Arc<foxglove::RawChannel>> {
    ctx.channel_builder(topic)
        .message_encoding("json")
        .schema(Schema::new(
            topic.trim_start_matches('/'),
            "jsonschema",
            schema.to_string().into_bytes(),
        ))
        .build_raw()
        .with_context(|| format!("cannot make the channel {topic}"))
}

fn number_array(description: &str) -> serde_json::Value {
    serde_json::json!({"type": "array", "items": {"type": "number"}, "description": description})
}

impl Channels {
    fn new(ctx: &Arc<Context>) -> Result<Self> {
        use serde_json::json;
        let num = |d: &str| json!({"type": "number", "description": d});
        Ok(Self {
            tf: ctx.channel_builder("/tf").build::<FrameTransforms>(),
            description: logbook::robot_description_channel(ctx)
                .context("cannot make the channel /robot_description")?,
            joints: json_channel(
                ctx,
                "/joints",
                json!({"type": "object", "properties": {
                    "run_id": {"type": "integer"},
                    "seq": {"type": "integer"},
                    "t_sim": num("simulated time, s"),
                    "support": {"type": "string", "description": "supporting foot, right or left"},
                    "steps": {"type": "integer"},
                    "fallback": {"type": "boolean", "description": "the plant applied its fallback torque"},
                    "names": {"type": "array", "items": {"type": "string"}},
                    "q": number_array("q1..q17, rad, paper numbering"),
                    "qd": number_array("q̇1..q̇17, rad/s"),
                }}),
            )?,
            psi: json_channel(
                ctx,
                "/psi",
                json!({"type": "object", "properties": {
                    "run_id": {"type": "integer"},
                    "seq": {"type": "integer"},
                    "state_seq": {"type": "integer"},
                    "t_sim_capture": num("simulated time of the captured state, s"),
                    "position": number_array("head position in Σ_R, m"),
                    "orientation": number_array("head orientation in Σ_R, unit quaternion [w, x, y, z]"),
                    "quality": num("estimator confidence, 0..1"),
                    "valid": {"type": "boolean"},
                    "source": {"type": "string", "description": "vision or truth (motion capture)"},
                    "capture_to_publish_us": num("capture (state published) to ψ published, µs"),
                    "capture_to_view_us": num("capture to received here, µs"),
                }}),
            )?,
            hops: json_channel(
                ctx,
                "/hops",
                json!({"type": "object", "description": "hop name → {count, p50_us, p90_us, p99_us, p999_us, max_us}"}),
            )?,
            events: ctx.channel_builder("/events").build::<Log>(),
        })
    }
}

/// Says who watches, and asks for the robot model at once for a client that subscribes to it.
struct Watchers {
    description_wanted: Arc<AtomicBool>,
}

impl ServerListener for Watchers {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        match channel.topic() {
            "/tf" => eprintln!("view: client {:?} subscribed to /tf", client.id()),
            "/robot_description" => self.description_wanted.store(true, Ordering::Relaxed),
            _ => {}
        }
    }

    fn on_unsubscribe(&self, client: Client, channel: ChannelView) {
        if channel.topic() == "/tf" {
            eprintln!("view: client {:?} left /tf", client.id());
        }
    }
}

fn realtime_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

fn log_json(ch: &foxglove::RawChannel, v: &serde_json::Value, now: u64) {
    ch.log_with_meta(
        v.to_string().as_bytes(),
        PartialMetadata::with_log_time(now),
    );
}

/// Drains `sub` (oldest first).
fn drain<M: ipc::Message>(sub: &Subscriber<M>, mut each: impl FnMut(M)) -> Result<()> {
    while let Some(m) = sub.try_receive()? {
        each(m);
    }
    Ok(())
}

/// What the view knows of the run it shows.
struct Live {
    run_id: Option<u64>,
    states: VecDeque<PlantState>,
    last_state: Option<PlantState>,
    truths: VecDeque<Truth>,
    last_truth_seq: Option<u64>,
    pictures: u64,
    last_joints_seq: Option<u64>,
    ended: bool,
}

/// `biped-view`: serves until SIGINT or SIGTERM.
pub fn view(a: &ViewArgs) -> Result<()> {
    anyhow::ensure!(
        a.rate.is_finite() && a.rate > 0.0 && a.rate <= 1000.0,
        "--rate {}: pictures per second must be in (0, 1000]",
        a.rate
    );
    // Below the loop's processes on a shared machine; the server's threads, started below,
    // inherit it.
    // SAFETY: setpriority(2) on the calling thread, valid arguments.
    unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, VIEW_NICE) };
    let domain = Domain::new(&a.domain).with_context(|| format!("domain `{}`", a.domain))?;
    // Polled at the view's rate: no event listener, so publishers notify nobody more.
    let mut node = Node::join(&domain, "view")?.with_strategy(WaitStrategy::BusyPoll);
    let states = node.input::<PlantState>()?;
    let truths = node.input::<Truth>()?;
    let psis = node.input::<HeadPose>()?;
    let torques = node.input::<TorqueCmd>()?;

    let humanoid = Humanoid::default_model().context("the shipped model file is invalid")?;
    let links = link_names(&humanoid);
    let mut kin = StatePoses::new(humanoid);
    let names: Vec<String> = (0..common::N_JOINTS)
        .map(common::joints::joint_name)
        .collect();
    let description = logbook::robot_description(model::DEFAULT_URDF);

    let ctx = Context::new();
    let ch = Channels::new(&ctx)?;
    let description_wanted = Arc::new(AtomicBool::new(false));
    let server = WebSocketServer::new()
        .name(format!("biped-view {}", a.domain))
        .bind("127.0.0.1", a.port)
        .context(&ctx)
        .listener(Arc::new(Watchers {
            description_wanted: description_wanted.clone(),
        }))
        .start_blocking()
        .with_context(|| format!("cannot serve on 127.0.0.1:{}", a.port))?;
    eprintln!(
        "view: serving domain `{}` on ws://127.0.0.1:{} (Foxglove: Open connection → Foxglove WebSocket)",
        a.domain,
        server.port()
    );

    let period = Duration::from_secs_f64(1.0 / a.rate);
    let mut next = Instant::now();
    let mut last_second = Instant::now() - Duration::from_secs(2);
    let mut live = Live {
        run_id: None,
        states: VecDeque::with_capacity(KEEP),
        last_state: None,
        truths: VecDeque::with_capacity(KEEP),
        last_truth_seq: None,
        pictures: 0,
        last_joints_seq: None,
        ended: false,
    };
    while !node.stop_requested() {
        let now = realtime_ns();
        if last_second.elapsed() >= Duration::from_secs(1)
            || description_wanted.swap(false, Ordering::Relaxed)
        {
            last_second = Instant::now();
            ch.description
                .log_with_meta(description.as_bytes(), PartialMetadata::with_log_time(now));
            let hops = serde_json::to_value(node.timings().summaries())?;
            log_json(&ch.hops, &hops, now);
        }
        // States: pair with the truth of the same step, time the hops.
        let mut fresh = Vec::new();
        drain(&states, |s| fresh.push(s))?;
        for s in fresh {
            let arrived = monotonic_ns();
            if live.run_id != Some(s.run_id) {
                if live.run_id.is_some() {
                    *node.timings_mut() = ipc::timing::Timings::new();
                }
                live.run_id = Some(s.run_id);
                live.states.clear();
                live.truths.clear();
                live.last_state = None;
                live.ended = false;
                event(
                    &ch,
                    now,
                    Level::Info,
                    format!("plant run {} started", s.run_id),
                );
            }
            // Includes the wait for the view's next picture: the age of what is shown.
            node.hop("state_age_at_view", s.stamp_publish_ns, arrived);
            if s.flags & state_flags::SHUTDOWN != 0 && !live.ended {
                live.ended = true;
                event(
                    &ch,
                    now,
                    Level::Info,
                    format!("plant run {} ended", s.run_id),
                );
            }
            live.last_state = Some(s);
            if live.states.len() == KEEP {
                live.states.pop_front();
            }
            live.states.push_back(s);
        }
        if let Some(s) = live
            .last_state
            .filter(|s| live.last_joints_seq != Some(s.seq))
        {
            live.last_joints_seq = Some(s.seq);
            let j = serde_json::json!({
                "run_id": s.run_id, "seq": s.seq, "t_sim": s.t_sim,
                "support": Side::from_index(usize::from(s.support)).unwrap_or(Side::Right).name(),
                "steps": s.steps,
                "fallback": s.torque_seq_applied == common::msg::NO_SEQ,
                "names": names, "q": s.q, "qd": s.qd,
            });
            log_json(&ch.joints, &j, now);
        }
        // The newest step whose state and truth are both kept gives the link poses.
        drain(&truths, |t| {
            if Some(t.run_id) == live.run_id {
                if live.truths.len() == KEEP {
                    live.truths.pop_front();
                }
                live.truths.push_back(t);
            }
        })?;
        let pair = live.truths.iter().rev().find_map(|t| {
            live.states
                .iter()
                .rev()
                .find(|s| s.seq == t.seq)
                .map(|s| (*s, *t))
        });
        if let Some((s, t)) = pair.filter(|(s, _)| live.last_truth_seq != Some(s.seq)) {
            let side = Side::from_index(usize::from(s.support)).unwrap_or(Side::Right);
            match kin.poses(side, t.base, &s.q) {
                Ok(p) => {
                    ch.tf.log_with_meta(
                        &logbook::frame_transforms(now, &p, &links),
                        PartialMetadata::with_log_time(now),
                    );
                    live.pictures += 1;
                }
                Err(e) => event(&ch, now, Level::Warning, format!("state {}: {e}", s.seq)),
            }
            live.last_truth_seq = Some(s.seq);
        }
        // The controller's answers to the kept states: its hops as the wire stamps tell them.
        drain(&torques, |c| {
            if let Some(s) = live
                .states
                .iter()
                .find(|s| s.seq == c.state_seq && Some(c.run_id) == live.run_id)
            {
                node.hop(
                    "state_to_controller",
                    s.stamp_publish_ns,
                    c.stamp_state_received_ns,
                );
                node.hop("state_to_torque", s.stamp_publish_ns, c.stamp_publish_ns);
            }
            node.record("controller_compute", c.compute_ns as i64);
        })?;
        let mut fresh = Vec::new();
        drain(&psis, |m| fresh.push(m))?;
        for m in fresh {
            let arrived = monotonic_ns();
            node.hop(
                "psi_capture_to_publish",
                m.stamp_capture_ns,
                m.stamp_publish_ns,
            );
            node.hop("psi_capture_to_view", m.stamp_capture_ns, arrived);
            let j = serde_json::json!({
                "run_id": m.run_id, "seq": m.seq, "state_seq": m.state_seq,
                "t_sim_capture": m.t_sim_capture,
                "position": m.position, "orientation": m.orientation,
                "quality": m.quality, "valid": m.valid != 0,
                "source": if m.source == 0 { "truth" } else { "vision" },
                "capture_to_publish_us": (m.stamp_publish_ns as f64 - m.stamp_capture_ns as f64) * 1e-3,
                "capture_to_view_us": (arrived as f64 - m.stamp_capture_ns as f64) * 1e-3,
            });
            log_json(&ch.psi, &j, now);
        }
        next += period;
        if next < Instant::now() {
            next = Instant::now();
        }
        // Sleep to the next picture in slices, so that a signal ends the wait soon.
        loop {
            let wait = next.saturating_duration_since(Instant::now());
            if wait.is_zero() || node.stop_requested() {
                break;
            }
            std::thread::sleep(wait.min(Node::SLICE));
        }
    }
    eprintln!(
        "view: stopped after {} pictures of the robot",
        live.pictures
    );
    server.stop().wait_blocking();
    Ok(())
}

fn event(ch: &Channels, now: u64, level: Level, text: String) {
    ch.events.log_with_meta(
        &Log {
            timestamp: Some(logbook::stamp(now)),
            level: level as i32,
            message: text,
            name: "view".into(),
            ..Default::default()
        },
        PartialMetadata::with_log_time(now),
    );
}
