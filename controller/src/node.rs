//! The controller process: answers every state of the plant with the torque of a control law,
//! using the newest ψ, and measures the hops it sees (state → controller, ψ → controller, ψ
//! age when used, the law's compute time).
//!
//! Waiting: inputs spin 20 µs, then sleep on their iceoryx2 event, so an idle controller frees
//! the core (three processes share 2 cores here) while a lockstep answer still goes out within
//! microseconds. With `--psi-wait-ms N`, a state for which a ψ is due (flagged `PSI_DUE` by
//! the plant) waits up to N ms for the ψ of that very
//! state (lockstep: deterministic); the first ψ is waited for without limit. Otherwise the
//! newest ψ received is used.
//!
//! The controller outlives plant runs: a state of a new run (`run_id`) starts a fresh law; the
//! run's last state (SHUTDOWN) ends the process with `--once`, else it waits for the next run.
//! A state flagged `FALLBACK_ACTIVE` (the plant's fallback, not this controller, drove the
//! robot in the period before it) also starts a fresh law for that state: the law's own clock
//! (its restart ramp, ψd) must start where its torques are applied, not at states whose answers
//! the plant did not take (a new controller in lockstep answers a few states the fallback,
//! running at free pace, has already passed; one that stalled in real time answers late).
//! On SIGINT/SIGTERM it sends a last command flagged SHUTDOWN, so the plant's fallback takes
//! over at once instead of after the silence.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use common::msg::{state_flags, torque_flags, HeadPose, PlantState, TorqueCmd};
use ipc::config::ConfigFile;
use ipc::monotonic_ns;
use ipc::node::{Next, Node};
use ipc::service::{Domain, Topic};
use laws::wire::terms_record;
use laws::ControlLaw;

use crate::config::ControllerConfig;
use crate::host::Host;
use serde::Serialize;

/// `controller run`: the host's arguments, the law and its D.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// What the host needs, whatever the law.
    #[command(flatten)]
    pub host: HostArgs,
    /// The control law by name, overriding `[controller] law` (laws: vla, stand, posture;
    /// see `controller::registry`).
    #[arg(long)]
    pub law: Option<String>,
    /// Override `controller.vla.d`, N·m.
    #[arg(long)]
    pub d: Option<f64>,
}

/// The controller host's arguments, whatever the law ([`serve`]): the config and domain, ψ
/// intake, logging, runs, scheduling.
#[derive(Debug, Clone, clap::Args)]
pub struct HostArgs {
    /// The config and the domain.
    #[command(flatten)]
    pub peer: ipc::cli::PeerArgs,
    /// Wait up to this many ms for the ψ of each state it is due for (0: use the newest ψ).
    #[arg(long, default_value_t = 0)]
    pub psi_wait_ms: u64,
    /// Where to write controller.mcap (unless `--no-log` or `run.log = false`),
    /// timing_controller.json and psi_controller.json (nothing written if absent).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Exit when the plant ends its run (else wait for the next run on the domain).
    #[arg(long)]
    pub once: bool,
    /// Hand the joints to the balance law when the newest valid ψ is older than this, s of
    /// simulated time (0: never). Default: for the walk (`--law vla`) its
    /// `controller.vla.psi_max_age`, where its ψ gate stops bridging (at least one control
    /// period); for any other law never. A fresh law takes over once ψ has been fresh for
    /// `--walk-after` s (see [`crate::standby`]).
    #[arg(long)]
    pub stand_after: Option<f64>,
    /// See `--stand-after`, s of simulated time.
    #[arg(long, default_value_t = crate::standby::WALK_AFTER)]
    pub walk_after: f64,
    /// Ask for SCHED_FIFO at this priority (1..99; 0 = stay SCHED_OTHER), for real-time
    /// runs on a loaded machine. Needs root or CAP_SYS_NICE; without it the process says so.
    #[arg(long, default_value_t = 0)]
    pub rt_priority: i32,
}

/// What the controller process did (`summary_controller.json`).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Summary {
    /// States answered.
    pub answered: u64,
    /// States answered without the ψ they waited for (`--psi-wait-ms` timed out).
    pub without_fresh_psi: u64,
    /// States out of contract (non-finite values, bad codes): not answered.
    pub bad_states: u64,
    /// ψ messages marked valid but out of contract (non-finite, not a unit quaternion): not
    /// used.
    pub bad_psi: u64,
    /// Torques the law computed with a non-finite entry (published, so that the plant
    /// rejects and counts them and applies its fallback).
    pub non_finite_torques: u64,
    /// Plant runs served.
    pub runs: u64,
    /// Times the walk handed the joints to the balance law for want of ψ (`--stand-after`).
    pub stood_for_psi: u64,
    /// Periods, while the balance law stood for want of ψ, whose fresh ψ was not trusted: it
    /// came back farther than `standby::STAND_REACH` from where it was lost, or
    /// `standby::STAND_RISE` higher or lower.
    pub untrusted_psi: u64,
    /// Times a fresh law took over because the plant's fallback had driven the robot in the
    /// period before a state (its `FALLBACK_ACTIVE` flag): the law's torques had not been
    /// applied, so its clock restarts where they are.
    pub fresh_after_fallback: u64,
    /// Stopped by SIGINT/SIGTERM.
    pub interrupted: bool,
}

/// `controller run`: the law of `[controller] law` (or `--law`) from the registry, under
/// [`serve`], until SIGINT/SIGTERM (or, with `--once`, the end of the plant's run).
pub fn run(args: &RunArgs) -> Result<Summary> {
    let file = ConfigFile::load(&args.host.peer.config)?;
    let mut cfg = ControllerConfig::from_table(&file.controller)
        .with_context(|| format!("config {}", file.origin))?;
    if let Some(law) = &args.law {
        cfg.law.clone_from(law);
    }
    if let Some(d) = args.d {
        cfg.vla.d = d;
    }
    cfg.validate(None)
        .with_context(|| format!("config {}", file.origin))?;
    let humanoid = model::Humanoid::default_model()?;
    let built = crate::registry::build(&cfg, &humanoid, &file.scene)?;
    serve(
        &args.host,
        &file,
        &humanoid,
        &cfg.law,
        &built.make,
        built.stand_after,
        built.psi_max_age,
    )
}

/// The controller host: runs a control law on a domain, whatever the law, and fills the wire
/// contract for it; what it decides is [`Host`]'s, the code the in-process runner runs too. It answers every state with the law's torque (`run_id`, `state_seq`, an
/// increasing `seq`, `controller_id` = the PID, the stamps, `compute_ns`, the notify); gives
/// the law the newest ψ (waiting for the ψ of each state it is due for with
/// `--psi-wait-ms`); makes a fresh law (`make_law`) for every plant run (a new `run_id`) and
/// after every period the plant's fallback drove; stands on the balance law while ψ is lost
/// for longer than `--stand-after` (default `stand_after`, s; 0: never); skips states out of
/// contract; logs the law's terms (controller.mcap), its ψ use and the hops; leaves at the
/// plant's SHUTDOWN with `--once`; and on SIGINT/SIGTERM sends a last command flagged
/// SHUTDOWN so that the plant's fallback takes over at once. `humanoid` is the robot's model
/// (the standby's balance law stands it); `name` names the law in its messages;
/// `psi_max_age` (s) is how old a ψ the standby still counts as fresh.
pub fn serve(
    args: &HostArgs,
    file: &ConfigFile,
    humanoid: &model::Humanoid,
    name: &str,
    make_law: &dyn Fn() -> Result<Box<dyn ControlLaw>>,
    stand_after: f64,
    psi_max_age: f64,
) -> Result<Summary> {
    let domain =
        Domain::new(&args.peer.domain).with_context(|| format!("--domain {}", args.peer.domain))?;
    let mut host = Host::new(
        make_law,
        humanoid,
        args.stand_after.unwrap_or(stand_after),
        args.walk_after,
        psi_max_age,
    )?;
    let log = match &args.out {
        Some(d) => {
            std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
            // The end-of-run files take their space now (a full disk does not take them).
            for (f, bytes) in [
                ("summary_controller.json", common::outfile::SUMMARY_BYTES),
                ("psi_controller.json", common::outfile::TIMING_BYTES),
                ("timing_controller.json", common::outfile::TIMING_BYTES),
            ] {
                common::outfile::reserve(&d.join(f), bytes)
                    .with_context(|| format!("cannot reserve {}", d.join(f).display()))?;
            }
            args.peer
                .logs(file)
                .then(|| {
                    crate::log::create("controller", &d.join("controller.mcap"))
                        .context("cannot create controller.mcap")
                })
                .transpose()?
        }
        None => None,
    };
    let id = std::process::id();
    if args.rt_priority > 0 {
        let got = ipc::node::realtime_scheduling(args.rt_priority);
        let writer = log.as_ref().map_or("no log".into(), |l| l.realtime());
        eprintln!("controller: real-time scheduling: {got}; log {writer}");
    }
    let mut node = Node::join(&domain, "controller")?;
    let states = node.input::<PlantState>()?;
    let psis = node.input::<HeadPose>()?;
    let torques = node.output::<TorqueCmd>()?;
    eprintln!(
        "controller {id}: {name} law; waiting for the plant on {}",
        domain.service_name(Topic::PlantState)
    );
    let mut summary = Summary::default();
    let mut run: Option<u64> = None;
    let mut newest_psi: Option<HeadPose> = None;
    let mut last_state: Option<PlantState> = None;
    let mut seq = 0u64;
    loop {
        let state = match node.next(&states)? {
            Next::Stop => {
                summary.interrupted = true;
                break;
            }
            Next::Input(s) => s,
        };
        let received = monotonic_ns();
        let admitted = host.admit(&state)?;
        if run != Some(state.run_id) {
            if admitted.new_run {
                eprintln!("controller {id}: a new plant run: the law starts again");
            }
            run = Some(state.run_id);
            newest_psi = None;
        }
        if admitted.shutdown {
            eprintln!("controller {id}: the plant ended its run");
            last_state = None;
            if args.once {
                break;
            }
            eprintln!("controller {id}: waiting for the next plant run");
            continue;
        }
        node.hop("state_to_controller", state.stamp_publish_ns, received);
        while let Some(p) = psis.try_receive()? {
            if p.valid != 0 && !laws::wire::psi_in_contract(&p) {
                summary.bad_psi += 1;
            }
            if p.run_id == state.run_id {
                node.hop_to_now("psi_to_controller", p.stamp_publish_ns);
                newest_psi = Some(p);
            }
        }
        if args.psi_wait_ms > 0
            && state.flags & state_flags::PSI_DUE != 0
            && newest_psi.is_none_or(|p| p.state_seq < state.seq)
        {
            let first = newest_psi.is_none();
            let timeout = Duration::from_millis(args.psi_wait_ms);
            loop {
                let got = psis.wait_for(timeout, |p| {
                    p.run_id == state.run_id && p.state_seq >= state.seq
                })?;
                match got {
                    Some(p) => {
                        node.hop_to_now("psi_to_controller", p.stamp_publish_ns);
                        newest_psi = Some(p);
                        break;
                    }
                    None if first && !node.stop_requested() => {
                        let service = domain.service_name(Topic::HeadPose);
                        node.note_waiting(&service, Topic::HeadPose);
                    }
                    None => {
                        summary.without_fresh_psi += 1;
                        break;
                    }
                }
            }
        }
        let psi_ok = newest_psi.filter(|p| p.valid != 0);
        if let Some(p) = &newest_psi {
            node.hop_to_now("psi_age_when_used", p.stamp_capture_ns);
        }
        let t0 = monotonic_ns();
        let (obs, tau) = match host.answer(&state, psi_ok.as_ref())? {
            Ok(answer) => answer,
            Err(e) => {
                if host.counts().bad_states <= 5 {
                    eprintln!("controller {id}: state {} not answered: {e}", state.seq);
                }
                continue;
            }
        };
        let compute = monotonic_ns() - t0;
        node.record("controller_compute", compute as i64);
        if !tau.iter().all(|v| v.is_finite()) && host.counts().non_finite_torques <= 5 {
            eprintln!(
                "controller {id}: the law gave a non-finite torque for state {}",
                state.seq
            );
        }
        let mut cmd = TorqueCmd {
            run_id: state.run_id,
            seq,
            state_seq: state.seq,
            stamp_state_received_ns: received,
            compute_ns: compute,
            tau,
            controller_id: id,
            ..TorqueCmd::default()
        };
        torques.publish_stamped(&mut cmd)?;
        seq += 1;
        summary.answered += 1;
        last_state = Some(state);
        if let Some(l) = &log {
            let stale = psi_ok.is_none_or(|p| p.state_seq != state.seq);
            if let Some(r) = terms_record(obs.t, &host.law().telemetry(), stale) {
                crate::log::record(l, &r)?;
            }
        }
    }
    if let Some(s) = last_state {
        // Goodbye: the plant's fallback takes over at once.
        let _ = torques.publish(&TorqueCmd {
            run_id: s.run_id,
            seq,
            state_seq: s.seq,
            controller_id: id,
            flags: torque_flags::SHUTDOWN,
            ..TorqueCmd::default()
        });
    }
    if let Some(l) = log {
        let w = l.finish().context("cannot write controller.mcap")?;
        eprintln!(
            "controller {id}: {} records logged (the writer at most {} behind; {} waits for it, \
             {} dropped)",
            w.messages, w.max_backlog, w.waits, w.dropped
        );
    }
    let counts = host.counts();
    summary.bad_states = counts.bad_states;
    summary.non_finite_torques = counts.non_finite_torques;
    summary.runs = counts.runs;
    summary.fresh_after_fallback = counts.fresh_after_fallback;
    (summary.stood_for_psi, summary.untrusted_psi) = host.standby_counts();
    eprintln!(
        "controller {id}: answered {} states ({} without a fresh ψ)",
        summary.answered, summary.without_fresh_psi
    );
    if let Some(d) = &args.out {
        common::outfile::write(
            &d.join("summary_controller.json"),
            serde_json::to_string_pretty(&summary)? + "\n",
        )?;
    }
    let psi = host.law().telemetry().psi_stats;
    if let (None, Some(d)) = (&psi, &args.out) {
        // Its space was reserved at the start; nothing to write.
        let _ = std::fs::remove_file(d.join("psi_controller.json"));
    }
    if let Some(u) = psi {
        eprintln!("controller {id}: ψ used (simulated time): {}", u.line());
        if let Some(d) = &args.out {
            common::outfile::write(
                &d.join("psi_controller.json"),
                serde_json::to_string_pretty(&u)? + "\n",
            )?;
        }
    }
    node.write_timings(
        args.out
            .as_ref()
            .map(|d| d.join("timing_controller.json"))
            .as_deref(),
    )?;
    Ok(summary)
}

/// The command line of a controller process built on the host ([`main`]).
#[derive(Debug, clap::Parser)]
#[command(
    version,
    about = "A controller process: a control law served on a domain by the controller host"
)]
struct HostCli {
    #[command(flatten)]
    args: HostArgs,
}

/// A whole controller process around a law of your own: parses the host's command line
/// ([`HostArgs`]: `--domain`, `--config`, `--once`, `--out`, …), serves a law made by
/// `make_law` (a fresh one for every plant run and after every fallback) with [`serve`] until
/// SIGINT/SIGTERM, and maps an error to exit status 1 with its message. `name` names the law
/// in the process's messages.
pub fn main(
    name: &str,
    make_law: impl Fn(&model::Humanoid) -> Box<dyn ControlLaw>,
) -> std::process::ExitCode {
    use clap::Parser as _;
    let args = HostCli::parse().args;
    let served = (|| -> Result<Summary> {
        let file = ConfigFile::load(&args.peer.config)?;
        let cfg = ControllerConfig::from_table(&file.controller)
            .and_then(|c| c.validate(Some(name)).map(|()| c))
            .with_context(|| format!("config {}", file.origin))?;
        let humanoid = model::Humanoid::default_model()?;
        let make = || -> Result<Box<dyn ControlLaw>> { Ok(make_law(&humanoid)) };
        serve(
            &args,
            &file,
            &humanoid,
            name,
            &make,
            0.0,
            cfg.vla.psi_max_age,
        )
    })();
    match served {
        Ok(_) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("controller: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
