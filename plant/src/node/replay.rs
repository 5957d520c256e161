//! Replay: a recorded run (`run.mcap`) played back onto a domain in place of the plant, so
//! that a controller or an estimator can be tested against it.
//!
//! The replay publishes the recorded states (`{domain}/plant/state`) in their order, under a
//! fresh `run_id` (peers that outlive runs start afresh), and the recorded truth at each
//! camera frame's state; from that truth the plant's own sensors make the frame again — the
//! camera renders it (`camera.source = "vision"`) or the motion capture publishes ψ
//! (`"truth"`) — exactly as in the recorded run. It compares every torque a controller sends
//! back with the recorded one for the same state, bit for bit, and every ψ an estimator sends
//! with the recorded ψ of the same frame.
//!
//! - **Lockstep** (`--pace lockstep`): publish state k, wait for the torque answering it (the
//!   first one as long as it takes, later ones `--patience-ms`). A deterministic controller
//!   fed a lockstep recording answers with the recorded torques bit for bit.
//! - **Recorded** (`--pace recorded`): states at their recorded simulated times, scaled by
//!   `--speed` (1 = real time), whatever the peers do; answers are compared as they come.
//!
//! The physics does not run: the states are the recording's, whatever the torques are.

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use camera::{CameraConfig, CourseConfig};
use common::msg::{state_flags, torque_flags, HeadPose, PlantState, TorqueCmd};
use ipc::config::ConfigFile;
use ipc::node::Node;
use ipc::service::{Domain, Topic};
use ipc::{monotonic_ns, Publisher, Subscriber, WaitStrategy};
use logbook::Recording;
use serde::Serialize;

use super::sensors::Sensors;
use crate::eval::Truth;
use crate::record::{topic, CONFIG_KEY};
use sim::PlantConfig;

/// How the replay paces the states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Pace {
    /// Wait for the torque answering each state.
    Lockstep,
    /// At the recorded simulated times (× `--speed`), whatever the peers do.
    Recorded,
}

/// `biped replay`.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// The recorded run (`run.mcap` of `plant run`, `biped run` or the in-process runner).
    pub file: PathBuf,
    /// Run prefix of the iceoryx2 services (letters, digits, `-`).
    #[arg(long, default_value = ipc::service::DEFAULT_DOMAIN)]
    pub domain: String,
    /// A preset or TOML config for the sensors (default: the config recorded in the file).
    #[arg(long)]
    pub config: Option<String>,
    /// Lockstep or at the recorded times.
    #[arg(long, value_enum, default_value = "lockstep")]
    pub pace: Pace,
    /// `--pace recorded`: simulated seconds per wall second (1 = real time).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Lockstep: how long to wait for the answer to a state once a controller has answered
    /// (the first answer is waited for without limit), ms.
    #[arg(long, default_value_t = 2000)]
    pub patience_ms: u64,
    /// Where to write replay.json and timing_replay.json (nothing written if absent).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// A torque that differs from the recorded one.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Difference {
    /// The state it answers.
    pub state_seq: u64,
    /// Joint number, 1-based.
    pub joint: usize,
    /// Recorded torque, N·m.
    pub recorded: f64,
    /// Replayed torque, N·m.
    pub replayed: f64,
}

/// What the replay saw (`replay.json`).
#[derive(Debug, Clone, Default, Serialize)]
pub struct ReplaySummary {
    /// The recording.
    pub file: String,
    /// Lockstep or recorded.
    pub pace: Option<Pace>,
    /// States published.
    pub states: u64,
    /// Camera frames rendered, or motion-capture ψ published, from the recorded truth.
    pub captures: u64,
    /// Torques received that answer a published state.
    pub answered: u64,
    /// … of which equal to the recorded torque in every bit.
    pub identical: u64,
    /// … of which differ from it.
    pub differing: u64,
    /// … answering a state the recording has no torque for (its fallback held the robot).
    pub not_recorded: u64,
    /// States no torque answered (lockstep: patience ran out; recorded: none came).
    pub unanswered: u64,
    /// Largest |replayed − recorded| over all joints and answers, N·m.
    pub max_abs_difference: f64,
    /// The first difference.
    pub first_difference: Option<Difference>,
    /// ψ received (an estimator's, or the motion capture's own).
    pub psi_received: u64,
    /// … of which equal to the recorded ψ of the same frame in validity and every pose bit.
    pub psi_identical: u64,
    /// Largest distance between a received valid ψ and the recorded one, m.
    pub psi_max_position_difference_m: f64,
    /// Stopped by SIGINT/SIGTERM.
    pub interrupted: bool,
}

/// What a recording holds for a replay.
struct Recorded {
    states: Vec<PlantState>,
    torques: HashMap<u64, TorqueCmd>,
    truth: HashMap<u64, Truth>,
    psi: HashMap<u64, HeadPose>,
    config: ConfigFile,
}

fn load(args: &ReplayArgs) -> Result<Recorded> {
    let rec = Recording::read(&args.file)
        .with_context(|| format!("cannot read {}", args.file.display()))?;
    if rec.truncated {
        eprintln!(
            "replay: {} was cut short (its writer was killed); replaying what it holds",
            args.file.display()
        );
    }
    let states: Vec<PlantState> = rec
        .messages::<PlantState>(topic::NAMES[topic::STATE])
        .filter(|s| s.flags & state_flags::SHUTDOWN == 0)
        .collect();
    if states.is_empty() {
        bail!("{} holds no plant states", args.file.display());
    }
    let mut torques = HashMap::new();
    for c in rec.messages::<TorqueCmd>(topic::NAMES[topic::TORQUE]) {
        if c.flags & torque_flags::SHUTDOWN == 0 && c.validate().is_ok() {
            torques.entry(c.state_seq).or_insert(c);
        }
    }
    let truth = rec
        .messages::<Truth>(topic::NAMES[topic::TRUTH])
        .map(|t| (t.seq, t))
        .collect();
    let mut psi = HashMap::new();
    for p in rec.messages::<HeadPose>(topic::NAMES[topic::PSI]) {
        psi.entry(p.state_seq).or_insert(p);
    }
    let config = match &args.config {
        Some(c) => ConfigFile::load(c)?,
        None => {
            let text = rec.metadata.get(CONFIG_KEY).with_context(|| {
                format!("{} records no config: pass --config", args.file.display())
            })?;
            ConfigFile::parse(
                text,
                &format!("the config recorded in {}", args.file.display()),
            )?
        }
    };
    Ok(Recorded {
        states,
        torques,
        truth,
        psi,
        config,
    })
}

struct Ports {
    state: Publisher<PlantState>,
    truth: Publisher<Truth>,
    torque: Subscriber<TorqueCmd>,
    psi: Subscriber<HeadPose>,
}

/// Replays `args.file` onto `args.domain` until its end or a signal.
pub fn run(args: &ReplayArgs) -> Result<ReplaySummary> {
    if !(args.speed.is_finite() && args.speed > 0.0) {
        bail!("--speed {}: must be a finite factor > 0", args.speed);
    }
    let rec = load(args)?;
    let cfg: PlantConfig = rec.config.section("plant")?;
    let mut cam: CameraConfig = rec.config.section("camera")?;
    let course: CourseConfig = rec.config.section("course")?;
    cam.fill_camera_rate();
    cam.validate().map_err(anyhow::Error::msg)?;
    course.validate().map_err(anyhow::Error::msg)?;
    cam.check_course(&course).map_err(anyhow::Error::msg)?;
    let domain = Domain::new(&args.domain).with_context(|| format!("--domain {}", args.domain))?;
    if let Some(d) = &args.out {
        std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
    }
    let mut node = Node::join(&domain, "replay")?.with_strategy(WaitStrategy::Hybrid {
        spin: Duration::from_micros(50),
    });
    let ports = Ports {
        state: node.output::<PlantState>()?,
        truth: node.output::<Truth>()?,
        torque: node.input::<TorqueCmd>()?,
        psi: node.input::<HeadPose>()?,
    };
    let lockstep = args.pace == Pace::Lockstep;
    let mut sensors = Sensors::start(
        &cam,
        &course,
        &rec.config.scene,
        &domain,
        &node,
        lockstep,
        0,
    )?;
    let every = common::config::frame_every(cam.rate_hz, cfg.dt);
    let run_id = monotonic_ns();
    let mut s = ReplaySummary {
        file: args.file.display().to_string(),
        pace: Some(args.pace),
        ..ReplaySummary::default()
    };
    eprintln!(
        "replay: {} states of {} ({} pace) on {}; waiting for a controller on {}",
        rec.states.len(),
        args.file.display(),
        match args.pace {
            Pace::Lockstep => "lockstep",
            Pace::Recorded => "recorded",
        },
        domain.service_name(Topic::PlantState),
        domain.service_name(Topic::Torque),
    );
    let patience = Duration::from_millis(args.patience_ms);
    let t_first = rec.states[0].t_sim;
    let mut answered_once = false;
    let mut start: Option<Instant> = None;
    let mut last = rec.states[0];
    let outcome = (|| -> Result<()> {
        for recorded in &rec.states {
            let mut st = PlantState {
                run_id,
                ..*recorded
            };
            if let (Pace::Recorded, Some(t0)) = (args.pace, start) {
                let due = t0 + Duration::from_secs_f64((st.t_sim - t_first) / args.speed);
                while Instant::now() < due && !node.stop_requested() {
                    std::thread::sleep((due - Instant::now()).min(Node::SLICE));
                }
            }
            if node.stop_requested() {
                s.interrupted = true;
                return Ok(());
            }
            ports.state.publish_stamped(&mut st)?;
            s.states += 1;
            last = st;
            if let Some(t) = rec.truth.get(&st.seq) {
                ports.truth.publish(&Truth { run_id, ..*t })?;
                if st.seq.is_multiple_of(every) {
                    let head = t.head();
                    sensors.capture(run_id, st.seq, st.t_sim, st.stamp_publish_ns, &head)?;
                    s.captures += 1;
                }
            }
            compare_psi(&ports.psi, run_id, &rec.psi, &mut s)?;
            let answer = match args.pace {
                Pace::Lockstep => loop {
                    let wait = if answered_once {
                        patience
                    } else {
                        Node::SLICE * 5
                    };
                    let got = ports
                        .torque
                        .wait_for(wait, |c| c.run_id == run_id && c.state_seq == st.seq)?;
                    if got.is_some() || answered_once || node.stop_requested() {
                        break got;
                    }
                    // Before the first answer: wait as long as it takes, re-publishing the state
                    // for a late joiner.
                    ports.state.publish(&st)?;
                    node.refresh_outputs()?;
                    let service = domain.service_name(Topic::Torque);
                    node.note_waiting(&service, Topic::Torque);
                },
                Pace::Recorded => None,
            };
            if let Some(c) = answer {
                node.hop_to_now("round_trip", st.stamp_publish_ns);
                answered_once = true;
                compare_torque(&c, &rec.torques, &mut s);
            } else if lockstep && !node.stop_requested() {
                s.unanswered += 1;
            }
            if start.is_none() && (answered_once || !lockstep) {
                start = Some(Instant::now());
                eprintln!("replay: running");
            }
            if !lockstep {
                while let Some(c) = ports.torque.try_receive()? {
                    if c.run_id == run_id {
                        compare_torque(&c, &rec.torques, &mut s);
                    }
                }
            }
        }
        if !lockstep {
            // The last answers still on their way.
            std::thread::sleep(Duration::from_millis(200));
            while let Some(c) = ports.torque.try_receive()? {
                if c.run_id == run_id {
                    compare_torque(&c, &rec.torques, &mut s);
                }
            }
            s.unanswered = s.states.saturating_sub(s.answered);
        }
        compare_psi(&ports.psi, run_id, &rec.psi, &mut s)?;
        Ok(())
    })();
    // The end of the run, as the plant would say it.
    let bye = PlantState {
        seq: last.seq + 1,
        flags: last.flags | state_flags::SHUTDOWN,
        ..last
    };
    let _ = ports.state.publish(&bye);
    let sensor_end = sensors.finish();
    if let Some(d) = &args.out {
        std::fs::write(
            d.join("replay.json"),
            serde_json::to_string_pretty(&s)? + "\n",
        )?;
        node.write_timings(Some(&d.join("timing_replay.json")))?;
    }
    eprintln!(
        "replay: {} states, {} answered: {} identical to the recording, {} differing (max |Δτ| \
         {:.3e} N·m), {} unanswered; ψ {} received, {} identical",
        s.states,
        s.answered,
        s.identical,
        s.differing,
        s.max_abs_difference,
        s.unanswered,
        s.psi_received,
        s.psi_identical
    );
    outcome?;
    sensor_end?;
    Ok(s)
}

fn compare_torque(c: &TorqueCmd, recorded: &HashMap<u64, TorqueCmd>, s: &mut ReplaySummary) {
    if c.flags & torque_flags::SHUTDOWN != 0 {
        return;
    }
    s.answered += 1;
    let Some(r) = recorded.get(&c.state_seq) else {
        s.not_recorded += 1;
        return;
    };
    let mut same = true;
    for (j, (a, b)) in c.tau.iter().zip(r.tau.iter()).enumerate() {
        if a.to_bits() != b.to_bits() {
            same = false;
            let d = (a - b).abs();
            if d.is_nan() || d > s.max_abs_difference {
                s.max_abs_difference = if d.is_nan() { f64::INFINITY } else { d };
            }
            if s.first_difference.is_none() {
                s.first_difference = Some(Difference {
                    state_seq: c.state_seq,
                    joint: j + 1,
                    recorded: *b,
                    replayed: *a,
                });
            }
        }
    }
    if same {
        s.identical += 1;
    } else {
        s.differing += 1;
    }
}

fn compare_psi(
    psi: &Subscriber<HeadPose>,
    run_id: u64,
    recorded: &HashMap<u64, HeadPose>,
    s: &mut ReplaySummary,
) -> Result<()> {
    while let Some(p) = psi.try_receive()? {
        if p.run_id != run_id {
            continue;
        }
        s.psi_received += 1;
        let Some(r) = recorded.get(&p.state_seq) else {
            continue;
        };
        let same = p.valid == r.valid
            && p.position
                .iter()
                .chain(&p.orientation)
                .zip(r.position.iter().chain(&r.orientation))
                .all(|(a, b)| a.to_bits() == b.to_bits());
        if same {
            s.psi_identical += 1;
        }
        if p.valid != 0 && r.valid != 0 {
            let d = p
                .position
                .iter()
                .zip(&r.position)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt();
            s.psi_max_position_difference_m = s.psi_max_position_difference_m.max(d);
        }
    }
    Ok(())
}
