//! The controller process: subscribes to the plant's state and vision's ψ, answers every state
//! with a torque, and measures the hops it sees (state → controller, compute, capture → ψ
//! published, ψ age when used).
//!
//! Waiting: the state subscriber spins 20 µs, then blocks on its iceoryx2 event, so an idle
//! controller frees the core (three processes share 2 cores here) while a lockstep answer
//! still goes out within microseconds. With `--psi-wait-ms N`, a state for which a ψ is due
//! (every state with `vision.rate_hz = 0`, else every 1/(rate·dt)-th) waits up to N ms for the
//! ψ of that very state (lockstep: deterministic); the first ψ is waited for without limit.
//! Otherwise the newest ψ received is used.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use common::config::ConfigFile;
use common::csvlog::CsvLog;
use common::ipc::{monotonic_ns, Participant, WaitStrategy};
use common::msg::{state_flags, HeadPoseMsg, PlantState as StateMsg, TorqueCmd};
use common::service::{Domain, Topic};
use common::timing::{table, Timings};

use crate::posture::PostureHold;
use crate::wire::{observation, TermsRecord};
use crate::{ControlLaw, Vla, VlaConfig};

/// Which control law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Law {
    /// The paper's Visual Lifting Approach (config `[controller]`).
    Vla,
    /// Hold the first observed posture with a PD.
    Posture,
}

/// `controller run`.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// The config and the domain.
    #[command(flatten)]
    pub peer: common::cli::PeerArgs,
    /// The control law.
    #[arg(long, value_enum, default_value = "vla")]
    pub law: Law,
    /// Wait up to this many ms for the ψ of each state it is due for (0: use the newest ψ).
    #[arg(long, default_value_t = 0)]
    pub psi_wait_ms: u64,
    /// Override `controller.d`, N·m.
    #[arg(long)]
    pub d: Option<f64>,
    /// Where to write controller.csv and timing_controller.json (nothing written if absent).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Run until the plant says the run is over, or SIGINT/SIGTERM.
pub fn run(args: &RunArgs) -> Result<()> {
    let file = ConfigFile::load(&args.peer.config)?;
    let mut cfg: VlaConfig = file.section("controller")?;
    if let Some(d) = args.d {
        cfg.d = d;
    }
    let plant_cfg: plant::PlantConfig = file.section("plant")?;
    let rate: f64 = file
        .vision
        .get("rate_hz")
        .and_then(|v| v.as_float())
        .unwrap_or(0.0);
    let every = if rate > 0.0 {
        (1.0 / (rate * plant_cfg.dt)).round().max(1.0) as u64
    } else {
        1
    };
    let domain =
        Domain::new(&args.peer.domain).with_context(|| format!("--domain {}", args.peer.domain))?;
    let mut law: Box<dyn ControlLaw> = match args.law {
        Law::Vla => Box::new(Vla::new(
            plant::Humanoid::default_model()?,
            cfg,
            &file.scene,
        )?),
        Law::Posture => Box::new(PostureHold::new()),
    };
    let log = match &args.out {
        Some(d) => {
            std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
            Some(
                CsvLog::<TermsRecord>::create(&d.join("controller.csv"))
                    .context("cannot create controller.csv")?,
            )
        }
        None => None,
    };
    let part = Participant::new(&domain, "controller")?;
    let spin = WaitStrategy::Hybrid {
        spin: Duration::from_micros(20),
    };
    let state_sub = part.subscriber::<StateMsg>(spin)?;
    let psi_sub = part.subscriber::<HeadPoseMsg>(spin)?;
    let torque_pub = part.publisher::<TorqueCmd>()?;
    let id = std::process::id();
    eprintln!(
        "controller {id}: {:?} law; waiting for the plant on {}",
        args.law,
        domain.service_name(Topic::PlantState)
    );
    let mut timings = Timings::new();
    let mut newest_psi: Option<HeadPoseMsg> = None;
    let mut seq = 0u64;
    let mut stale = 0u64;
    let mut last_note = Instant::now();
    let mut answered = 0u64;
    let who = format!("controller {id}");
    // Answer the newest state only.
    while let Some(state) = state_sub.wait_newest(&part, &who, &mut last_note)? {
        let received = monotonic_ns();
        if state.flags & state_flags::SHUTDOWN != 0 {
            eprintln!("controller {id}: the plant ended the run");
            break;
        }
        timings.record(
            "state_to_controller",
            received as i64 - state.stamp_publish_ns as i64,
        );
        while let Some(p) = psi_sub.try_receive()? {
            newest_psi = Some(p);
        }
        if args.psi_wait_ms > 0
            && state.seq % every == 0
            && newest_psi.is_none_or(|p| p.state_seq < state.seq)
        {
            let first = newest_psi.is_none();
            let timeout = Duration::from_millis(args.psi_wait_ms);
            loop {
                match psi_sub.wait_for(timeout, |p| p.state_seq >= state.seq)? {
                    Some(p) => {
                        newest_psi = Some(p);
                        break;
                    }
                    None if first && !part.termination_requested() => {
                        if last_note.elapsed() > Duration::from_secs(2) {
                            eprintln!(
                                "controller {id}: waiting for ψ on {}",
                                domain.service_name(Topic::HeadPose)
                            );
                            last_note = Instant::now();
                        }
                    }
                    None => {
                        stale += 1;
                        break;
                    }
                }
            }
        }
        let psi_ok = newest_psi.filter(|p| p.valid != 0);
        if let Some(p) = &newest_psi {
            timings.record(
                "psi_age_when_used",
                monotonic_ns() as i64 - p.stamp_capture_ns as i64,
            );
            if p.state_seq == state.seq {
                timings.record(
                    "capture_to_psi_published",
                    p.stamp_publish_ns as i64 - p.stamp_capture_ns as i64,
                );
            }
        }
        let obs =
            observation(&state, psi_ok.as_ref()).with_context(|| format!("state {}", state.seq))?;
        let t0 = Instant::now();
        let tau = law.torque(&obs);
        let compute = t0.elapsed().as_nanos() as u64;
        timings.record("controller_compute", compute as i64);
        let cmd = TorqueCmd {
            seq,
            state_seq: state.seq,
            stamp_state_received_ns: received,
            compute_ns: compute,
            tau,
            controller_id: id,
            ..TorqueCmd::default()
        };
        torque_pub.publish(&cmd)?;
        seq += 1;
        answered += 1;
        if let Some(l) = &log {
            l.send(TermsRecord {
                t: obs.t,
                terms: law.terms().unwrap_or_default(),
                psi_stale: psi_ok.is_none_or(|p| p.state_seq != state.seq),
            });
        }
    }
    if let Some(l) = log {
        l.finish().context("cannot write controller.csv")?;
    }
    let sums = timings.summaries();
    if let Some(d) = &args.out {
        std::fs::write(
            d.join("timing_controller.json"),
            serde_json::to_string_pretty(&sums)? + "\n",
        )?;
    }
    eprintln!("controller {id}: answered {answered} states ({stale} without a fresh ψ)");
    if let Some(u) = law.psi_stats() {
        eprintln!("controller {id}: ψ used (simulated time): {}", u.line());
        if let Some(d) = &args.out {
            std::fs::write(
                d.join("psi_controller.json"),
                serde_json::to_string_pretty(&u)? + "\n",
            )?;
        }
    }
    eprint!("{}", table(&sums));
    Ok(())
}
