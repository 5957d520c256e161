//! The plant process: the simulated robot behind iceoryx2. It publishes its state every
//! control period, applies the torque that answers it, and measures every hop.
//!
//! - **Lockstep** (`--mode lockstep`): publish state k, wait for the torque whose `state_seq`
//!   is k, step. Deterministic and as fast as the peers allow; produces the same `log.csv` as
//!   the in-process runner for the same config. Before the first torque the plant waits as
//!   long as it takes (saying what for); afterwards a controller silent for
//!   `plant.fallback_after` seconds of wall time gets the fallback applied for that period, so
//!   a dead controller slows the simulation down but never freezes it.
//! - **Real time** (`--mode realtime`): the plant paces itself to the wall clock at the control
//!   period. It sleeps until 400 µs (`--spin-us`) before each deadline, then spins (hybrid wait: the sleep
//!   frees the core for the controller and vision on this 2-core machine, the spin keeps the
//!   period error small). It applies the newest torque received, counts deadline misses (a
//!   period that starts more than one period late) and falls back when the newest torque is
//!   older than `plant.fallback_after`.
//!
//! Fallback: a PD holding the posture the robot had when the controller went silent
//! ([`Plant::fallback_torque`]); flagged in the state (`FALLBACK_ACTIVE`), counted, logged.
//! A torque with NaN/Inf, or a non-zero τ1, is rejected and counted (the fallback is applied
//! instead), never integrated; torques beyond a joint's limit are clamped and counted.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use common::config::{ConfigFile, RunSection};
use common::csvlog::CsvLog;
use common::ipc::{monotonic_ns, Participant, WaitStrategy};
use common::msg::{state_flags, PlantState as StateMsg, TorqueCmd};
use common::service::{Domain, Topic};
use common::timing::{table, Timings};
use common::{Side, N_JOINTS};
use serde::Serialize;

use crate::wire::{state_message, LogRecord};
use crate::{Humanoid, Plant, PlantConfig};

/// How the plant paces itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Wait for the torque answering each state.
    Lockstep,
    /// Pace to the wall clock, apply the latest torque.
    Realtime,
}

/// `plant run`.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// The config and the domain.
    #[command(flatten)]
    pub peer: common::cli::PeerArgs,
    /// Lockstep or real time.
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: Mode,
    /// Where to write log.csv, summary.json and timing_plant.json.
    #[arg(long, default_value = "out/plant")]
    pub out: PathBuf,
    /// Override `plant.dt` = the control period, s.
    #[arg(long)]
    pub dt: Option<f64>,
    /// Override `run.max_time`, s.
    #[arg(long)]
    pub max_time: Option<f64>,
    /// Override `run.steps`.
    #[arg(long)]
    pub steps: Option<u32>,
    /// Real time: ask for SCHED_FIFO at this priority (1..99; 0 = stay SCHED_OTHER) and lock
    /// memory. Needs root or CAP_SYS_NICE; without it the plant says so and runs unprivileged.
    #[arg(long, default_value_t = 50)]
    pub rt_priority: i32,
    /// Real time: spin (instead of sleeping) for this many µs before each deadline: the sleep
    /// frees the core for the peers, the spin absorbs the wake-up latency of the sleep.
    #[arg(long, default_value_t = 400)]
    pub spin_us: u64,
}

/// Ask the kernel for real-time scheduling (SCHED_FIFO at `prio`) and lock all memory.
/// Returns a description of what was obtained.
pub fn realtime_scheduling(prio: i32) -> String {
    if prio <= 0 {
        return "SCHED_OTHER (not requested)".into();
    }
    let param = libc::sched_param {
        sched_priority: prio.min(99),
    };
    // SAFETY: plain syscalls on the calling process with valid arguments.
    let fifo = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0;
    // SAFETY: as above.
    let locked = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0;
    match (fifo, locked) {
        (true, true) => format!("SCHED_FIFO {prio}, memory locked"),
        (true, false) => format!("SCHED_FIFO {prio}, memory not locked"),
        (false, _) => format!(
            "SCHED_OTHER (SCHED_FIFO {prio} refused: {})",
            std::io::Error::last_os_error()
        ),
    }
}

/// What the plant process did (`summary.json`).
#[derive(Debug, Clone, Serialize, Default)]
pub struct Summary {
    /// Lockstep or real time.
    pub mode: Option<Mode>,
    /// Control periods simulated.
    pub periods: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time from the first controller answer to the end, s.
    pub wall_time_s: f64,
    /// Forward steps.
    pub steps: u32,
    /// Support switches.
    pub switches: u32,
    /// Step length of every switch, m.
    pub step_lengths: Vec<f64>,
    /// Times of the switches, s.
    pub switch_times: Vec<f64>,
    /// How the robot fell, if it did.
    pub fall: Option<String>,
    /// The error that stopped the simulation, if any.
    pub error: Option<String>,
    /// Periods in which the fallback was applied.
    pub fallback_periods: u64,
    /// Times the fallback was entered (controller went silent).
    pub fallback_entries: u64,
    /// Torque messages rejected (NaN/Inf, τ1 ≠ 0).
    pub rejected_torques: u64,
    /// Joint torques clamped at their limits.
    pub clamped_torques: u64,
    /// Real time: periods that started more than one period late.
    pub deadline_misses: u64,
    /// Distinct controller ids seen.
    pub controllers: Vec<u32>,
    /// Dead nodes of a previous run cleaned up at start.
    pub dead_nodes_cleaned: u64,
    /// Stopped by SIGINT/SIGTERM.
    pub interrupted: bool,
    /// Scheduling the plant got (real time).
    pub scheduling: String,
}

/// Run the plant process until the run's end, a fall, an error or a signal.
pub fn run(args: &RunArgs) -> Result<Summary> {
    let file = ConfigFile::load(&args.peer.config)?;
    let mut cfg: PlantConfig = file.section("plant")?;
    let mut run: RunSection = file.run.clone();
    if let Some(dt) = args.dt {
        cfg.dt = dt;
    }
    if let Some(t) = args.max_time {
        run.max_time = t;
    }
    if let Some(s) = args.steps {
        run.steps = s;
    }
    cfg.validate()?;
    run.validate().map_err(anyhow::Error::msg)?;
    let domain =
        Domain::new(&args.peer.domain).with_context(|| format!("--domain {}", args.peer.domain))?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let mut plant = Plant::new(Humanoid::default_model()?, cfg.clone())?;
    let log =
        CsvLog::<LogRecord>::create(&args.out.join("log.csv")).context("cannot create log.csv")?;

    let part = Participant::new(&domain, "plant")?;
    let state_pub = part.publisher::<StateMsg>()?;
    let strategy = match args.mode {
        Mode::Lockstep => WaitStrategy::Hybrid {
            spin: Duration::from_micros(50),
        },
        Mode::Realtime => WaitStrategy::BusyPoll, // polled without waiting between deadlines
    };
    let torque_sub = part.subscriber::<TorqueCmd>(strategy)?;
    let mut summary = Summary {
        mode: Some(args.mode),
        dead_nodes_cleaned: part.dead_nodes_cleaned(),
        ..Summary::default()
    };
    if summary.dead_nodes_cleaned > 0 {
        eprintln!(
            "plant: cleaned up {} dead node(s) of an earlier run in domain `{domain}`",
            summary.dead_nodes_cleaned
        );
    }
    let mut timings = Timings::new();
    let dt = cfg.dt;
    let max_periods = (run.max_time / dt).ceil() as u64;
    let silence = Duration::from_secs_f64(cfg.fallback_after);
    let mut hold: Option<([f64; N_JOINTS], Side)> = None;
    let mut last_cmd: Option<(TorqueCmd, Instant)> = None;
    let mut started: Option<Instant> = None;
    let mut next_deadline = Instant::now();
    let mut last_progress = Instant::now();
    let mut stop_reason: Option<String> = None;

    eprintln!(
        "plant: {} mode, dt = {} s, publishing {}; waiting for a controller on {}",
        match args.mode {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "real-time",
        },
        dt,
        domain.service_name(Topic::PlantState),
        domain.service_name(Topic::Torque)
    );
    if args.mode == Mode::Realtime {
        summary.scheduling = realtime_scheduling(args.rt_priority);
        eprintln!("plant: real-time scheduling: {}", summary.scheduling);
    }
    let mut k: u64 = 0;
    'periods: while k < max_periods {
        let mut msg = state_message(&plant, k);
        if args.mode == Mode::Lockstep {
            msg.flags |= state_flags::LOCKSTEP;
        }
        if hold.is_some() {
            msg.flags |= state_flags::FALLBACK_ACTIVE;
        }
        if let Some((c, _)) = &last_cmd {
            msg.torque_seq_applied = c.seq;
        }
        state_pub.publish_stamped(&mut msg)?;
        let stamp_state = msg.stamp_publish_ns;

        // Get the torque for this period.
        let mut cmd: Option<TorqueCmd> = None;
        if started.is_none() {
            // Before the first answer the plant waits as long as it takes, keeping its state
            // visible to late joiners (iceoryx2 delivers history on publish/update).
            loop {
                if let Some(c) =
                    torque_sub.wait_for(Duration::from_millis(500), |c| c.state_seq == k)?
                {
                    cmd = Some(c);
                    break;
                }
                if part.termination_requested() {
                    summary.interrupted = true;
                    break 'periods;
                }
                state_pub.update_connections()?;
                state_pub.publish(&msg)?;
                if last_progress.elapsed() > Duration::from_secs(2) {
                    eprintln!(
                        "plant: still waiting for a controller on {}",
                        domain.service_name(Topic::Torque)
                    );
                    last_progress = Instant::now();
                }
            }
            next_deadline = Instant::now() + Duration::from_secs_f64(dt);
        } else {
            match args.mode {
                Mode::Lockstep => {
                    cmd = torque_sub.wait_for(silence, |c| c.state_seq == k)?;
                    if cmd.is_none() && part.termination_requested() {
                        summary.interrupted = true;
                        break 'periods;
                    }
                    // None: a silent controller; the fallback covers this period.
                }
                Mode::Realtime => {
                    // Collect answers until the deadline: sleep most of the period, then spin.
                    let spin_from = next_deadline
                        .checked_sub(Duration::from_micros(150))
                        .unwrap_or(next_deadline);
                    let now = Instant::now();
                    if now < spin_from {
                        std::thread::sleep(spin_from - now);
                    }
                    loop {
                        while let Some(c) = torque_sub.try_receive()? {
                            if c.state_seq == k {
                                // The answer to this period's state. The plant sleeps until
                                // just before the deadline, so it sees the torque late by
                                // design: the control latency is the controller's publish
                                // stamp minus the state's.
                                let now = monotonic_ns() as i64;
                                timings.record(
                                    "state_to_torque_published",
                                    c.stamp_publish_ns as i64 - stamp_state as i64,
                                );
                                timings.record(
                                    "state_to_controller",
                                    c.stamp_state_received_ns as i64 - stamp_state as i64,
                                );
                                timings.record(
                                    "torque_age_at_deadline",
                                    now - c.stamp_publish_ns as i64,
                                );
                                timings.record("controller_compute", c.compute_ns as i64);
                            }
                            if cmd.as_ref().is_none_or(|o| c.state_seq >= o.state_seq) {
                                cmd = Some(c);
                            }
                        }
                        if Instant::now() >= next_deadline {
                            break;
                        }
                        core::hint::spin_loop();
                    }
                    let late = Instant::now().duration_since(next_deadline);
                    timings.record("period_error", late.as_nanos() as i64);
                    if late > Duration::from_secs_f64(dt) {
                        summary.deadline_misses += 1;
                        next_deadline = Instant::now();
                    }
                    next_deadline += Duration::from_secs_f64(dt);
                }
            }
        }
        let now_ns = monotonic_ns();
        if started.is_none() {
            started = Some(Instant::now());
            eprintln!("plant: controller answered, running");
        }
        // Validate, account, decide.
        let mut tau: Option<[f64; N_JOINTS]> = None;
        if let Some(c) = cmd {
            if !summary.controllers.contains(&c.controller_id) {
                summary.controllers.push(c.controller_id);
                if summary.controllers.len() > 1 {
                    eprintln!(
                        "plant: controller {} took over at t = {:.3} s",
                        c.controller_id, plant.state.t
                    );
                }
            }
            match c.validate() {
                Ok(()) => {
                    // Lockstep: the answer just arrived. (Real time recorded it on arrival.)
                    if args.mode == Mode::Lockstep {
                        let since_state = c.stamp_state_received_ns as i64 - stamp_state as i64;
                        timings.record("state_to_controller", since_state);
                        timings.record("round_trip", now_ns as i64 - stamp_state as i64);
                        timings.record("controller_compute", c.compute_ns as i64);
                        timings
                            .record("torque_to_plant", now_ns as i64 - c.stamp_publish_ns as i64);
                    }
                    last_cmd = Some((c, Instant::now()));
                    tau = Some(c.tau);
                }
                Err(e) => {
                    summary.rejected_torques += 1;
                    if summary.rejected_torques <= 5 {
                        eprintln!(
                            "plant: rejected torque {} from controller {}: {e}",
                            c.seq, c.controller_id
                        );
                    }
                }
            }
        }
        if tau.is_none() && args.mode == Mode::Realtime {
            // Real time: the newest torque stays in force until it is older than `fallback_after`.
            if let Some((c, at)) = &last_cmd {
                if at.elapsed() < silence {
                    tau = Some(c.tau);
                }
            }
        }
        let (tau, fallback) = match tau {
            Some(t) => {
                if hold.take().is_some() {
                    eprintln!(
                        "plant: a controller answers again at t = {:.3} s; fallback ends",
                        plant.state.t
                    );
                }
                (t, false)
            }
            None => {
                if hold.is_none() {
                    summary.fallback_entries += 1;
                    eprintln!(
                        "plant: no controller answer for {:?} at t = {:.3} s: holding the posture",
                        silence, plant.state.t
                    );
                    hold = Some((plant.state.joints(), plant.state.support));
                }
                let (h, side) = hold
                    .as_mut()
                    .map(|(h, s)| (h, s))
                    .unwrap_or_else(|| unreachable!());
                if *side != plant.state.support {
                    common::joints::swap_leg_roles(h);
                    *side = plant.state.support;
                }
                summary.fallback_periods += 1;
                (plant.fallback_torque(h), true)
            }
        };
        if k.is_multiple_of(u64::from(run.log_every)) {
            log.send(LogRecord::capture(&plant, &tau, fallback));
        }
        match plant.step(&tau) {
            Ok(info) => {
                summary.clamped_torques += u64::from(info.clamped);
                if info.switched {
                    summary.switches += 1;
                    summary.step_lengths.push(info.step_length);
                    summary.switch_times.push(plant.state.t);
                    if info.step_length > 0.0 {
                        summary.steps += 1;
                    }
                }
            }
            Err(e) => {
                summary.error = Some(e.to_string());
                stop_reason = Some(format!("simulation stopped: {e}"));
                k += 1;
                break;
            }
        }
        k += 1;
        if let Some(f) = &plant.state.fall {
            summary.fall = Some(f.to_string());
            stop_reason = Some(format!("the robot fell: {f}"));
            break;
        }
        if summary.steps >= run.steps {
            break;
        }
        if k.is_multiple_of(1000) {
            if part.termination_requested() {
                summary.interrupted = true;
                break;
            }
            if last_progress.elapsed() > Duration::from_secs(2) {
                eprintln!(
                    "plant: t = {:.1} s, {} steps, support {}",
                    plant.state.t,
                    summary.steps,
                    plant.state.support.name()
                );
                last_progress = Instant::now();
            }
        }
    }
    summary.periods = k;
    summary.sim_time_s = plant.state.t;
    summary.wall_time_s = started.map_or(0.0, |s| s.elapsed().as_secs_f64());
    // Tell the peers the run is over.
    let mut last = state_message(&plant, k);
    last.flags |= state_flags::SHUTDOWN;
    let _ = state_pub.publish(&last);
    let rows = log.finish().context("cannot write log.csv")?;
    std::fs::write(
        args.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    let sums = timings.summaries();
    std::fs::write(
        args.out.join("timing_plant.json"),
        serde_json::to_string_pretty(&sums)? + "\n",
    )?;
    eprint!("{}", table(&sums));
    eprintln!(
        "plant: {} periods, {:.2} s simulated in {:.2} s, {} steps, {rows} log rows in {}",
        k,
        summary.sim_time_s,
        summary.wall_time_s,
        summary.steps,
        args.out.display()
    );
    if let Some(r) = &stop_reason {
        eprintln!("plant: {r}");
    }
    if summary.error.is_some() {
        bail!("{}", stop_reason.unwrap_or_default());
    }
    Ok(summary)
}
