//! The plant process: the simulated robot behind iceoryx2. Every control period it publishes
//! what the robot senses (`{domain}/plant/state`), the ground truth for evaluation
//! (`{domain}/eval/truth`) and, at the camera rate, a camera frame (`{domain}/camera/image`,
//! rendered on a thread of its own) or the motion capture's ψ (`{domain}/vision/psi`); it
//! applies the torque that answers the state and measures every hop.
//!
//! - **Lockstep** (`--mode lockstep`, [`lockstep`]): publish state k, wait for the torque whose
//!   `state_seq` is k, step. Deterministic and as fast as the peers allow; produces the same
//!   `log.csv` as the in-process runner for the same config. Before the first torque the plant
//!   waits as long as it takes (saying what for).
//! - **Real time** (`--mode realtime`, [`realtime`]): periods on an absolute schedule, period k
//!   due at t0 + k·dt; the plant applies the newest torque received and catches up after a
//!   stall (see [`realtime`] for the policy).
//!
//! **Fallback** ([`fallback`]): when no valid torque arrives within `plant.fallback_after` of
//! wall time (real time; `plant.lockstep_patience` in lockstep), or the controller's last
//! command says SHUTDOWN, the plant applies its fallback, a balance law that lands the free
//! foot and stands (`laws::Balance`, on the sensors only), until a controller answers again;
//! torques are handed over without a jump both ways (`plant.fallback_ramp`); flagged in the state (`FALLBACK_ACTIVE`), counted,
//! logged. In lockstep it then paces itself by `plant.fallback_pace`. A torque with NaN/Inf, or
//! a non-zero τ1, is rejected and counted (`TORQUE_REJECTED` on the next state), never
//! integrated; torques beyond a joint's limit are clamped and counted (`TORQUE_CLAMPED`).

mod fallback;
mod lockstep;
mod realtime;
pub mod replay;
mod sensors;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use camera::VisionConfig;
use common::msg::{state_flags, torque_flags, HeadPose, PlantState, TorqueCmd, TorqueError};
use common::N_JOINTS;
use ipc::config::{ConfigFile, RunSection};
use ipc::node::Node;
use ipc::service::{Domain, Topic};
use ipc::{monotonic_ns, Publisher, Subscriber, WaitStrategy};
use serde::Serialize;

use crate::eval::Truth;
use crate::record::Recorder;
use crate::wire::{state_message, SimRecord};
use crate::{Plant, PlantConfig};
use fallback::{Cause, Fallback};
use logbook::Level;
use model::Humanoid;
use sensors::{SensorCounts, Sensors};

/// How the plant paces itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Wait for the torque answering each state.
    Lockstep,
    /// Pace to the wall clock, apply the latest torque.
    Realtime,
}

impl Mode {
    /// Lower-case name, as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }
}

/// `plant run`.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// The config and the domain.
    #[command(flatten)]
    pub peer: ipc::cli::PeerArgs,
    /// Lockstep or real time.
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: Mode,
    /// Where to write run.mcap (unless `--no-log` or `run.log = false`), summary.json and
    /// timing_plant.json.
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
    /// The camera thread asks for 10 less.
    #[arg(long, default_value_t = 50)]
    pub rt_priority: i32,
    /// Real time: spin (instead of sleeping) for this many µs before each deadline: the sleep
    /// frees the core for the peers, the spin absorbs the wake-up latency of the sleep.
    #[arg(long, default_value_t = 400)]
    pub spin_us: u64,
}

/// What the plant process did (`summary.json`).
#[derive(Debug, Clone, Serialize, Default)]
pub struct Summary {
    /// Lockstep or real time.
    pub mode: Option<Mode>,
    /// This run's id (`PlantState::run_id`).
    pub run_id: u64,
    /// Where ψ came from: `vision` (camera frames) or `truth` (motion capture).
    pub psi_source: String,
    /// Control periods simulated.
    pub periods: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time from the first controller answer to the end, s.
    pub wall_time_s: f64,
    /// Real time: wall time minus simulated time since the first period, s, at the end of
    /// the run (positive: the simulation fell behind the wall clock).
    pub drift_s: f64,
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
    /// Times the fallback took over (silence or a controller's SHUTDOWN).
    pub fallback_entries: u64,
    /// Torque messages rejected, all reasons.
    pub rejected_torques: u64,
    /// Rejected: an entry NaN or ±Inf.
    pub rejected_non_finite: u64,
    /// Rejected: τ1 ≠ 0 (joint 1 is unactuated).
    pub rejected_passive_joint: u64,
    /// Torque messages of another run (stale `run_id`), ignored.
    pub foreign_torques: u64,
    /// Joint torques clamped at their limits.
    pub clamped_torques: u64,
    /// Real time: periods that started more than one period late.
    pub deadline_misses: u64,
    /// Real time: stalls longer than `plant.max_catch_up`, after which the schedule was
    /// re-anchored instead of caught up (each adds its length to `drift_s`).
    pub overruns: u64,
    /// Real time: wall time given up at overruns, s (part of `drift_s`).
    pub overrun_lost_s: f64,
    /// Distinct controller ids seen.
    pub controllers: Vec<u32>,
    /// Dead nodes of a previous run cleaned up at start.
    pub dead_nodes_cleaned: u64,
    /// Stopped by SIGINT/SIGTERM.
    pub interrupted: bool,
    /// Scheduling the plant got (real time).
    pub scheduling: String,
    /// The sensors' counts (camera frames published and dropped, motion-capture poses).
    #[serde(flatten)]
    pub sensors: SensorCounts,
}

/// The ports of the plant's node.
struct Ports {
    state: Publisher<PlantState>,
    truth: Publisher<Truth>,
    torque: Subscriber<TorqueCmd>,
    /// ψ, read only to record it (camera runs; the motion capture's are recorded as sent).
    psi: Option<Subscriber<HeadPose>>,
}

/// A torque received for a period, with when it arrived.
#[derive(Debug, Clone, Copy)]
struct Received {
    cmd: TorqueCmd,
    at: Instant,
}

/// Everything one run of the plant process carries from period to period.
struct Session {
    args: RunArgs,
    cfg: PlantConfig,
    run: RunSection,
    plant: Plant,
    // Fields drop in this order: the ports (and the camera thread's channel) before the node,
    // so that the node, dropped last, finds no port of its own and can release the domain.
    ports: Ports,
    sensors: Sensors,
    node: Node,
    /// One camera frame (or mocap ψ) every this many states.
    every: u64,
    log: Recorder,
    summary: Summary,
    fallback: Fallback,
    silence: Duration,
    run_id: u64,
    /// Flags describing the step that produced the next state.
    step_flags: u32,
    /// The newest valid torque and when it arrived (real time keeps it in force).
    last: Option<Received>,
    started: Option<Instant>,
    stop_reason: Option<String>,
    last_note: Instant,
    /// This period's command was rejected.
    rejected_now: bool,
    /// The controller's command applied in the step that produces the next state, and when
    /// it was taken (`CLOCK_MONOTONIC` ns); `None` when the fallback drove the step.
    applied: Option<(u64, u64)>,
}

/// Run the plant process until the run's end, a fall, an error or a signal.
pub fn run(args: &RunArgs) -> Result<Summary> {
    let file = ConfigFile::load(&args.peer.config)?;
    let mut cfg: PlantConfig = file.section("plant")?;
    let mut run: RunSection = file.run.clone();
    let mut vision: VisionConfig = file.section("vision")?;
    if let Some(dt) = args.dt {
        cfg.dt = dt;
    }
    if let Some(t) = args.max_time {
        run.max_time = t;
    }
    if let Some(s) = args.steps {
        run.steps = s;
    }
    vision.fill_camera_rate();
    cfg.validate()?;
    run.validate().map_err(anyhow::Error::msg)?;
    vision.validate().map_err(anyhow::Error::msg)?;
    let domain =
        Domain::new(&args.peer.domain).with_context(|| format!("--domain {}", args.peer.domain))?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let plant = Plant::new(Humanoid::default_model()?, cfg.clone())?;
    let metadata = [
        ("config".to_owned(), file.name.clone()),
        (crate::record::CONFIG_KEY.to_owned(), file.to_toml()),
        ("mode".to_owned(), args.mode.name().to_owned()),
        (
            "psi_source".to_owned(),
            format!("{:?}", vision.source).to_lowercase(),
        ),
        (
            "controller.d".to_owned(),
            file.controller
                .get("d")
                .map(|v| v.to_string())
                .unwrap_or_default(),
        ),
    ]
    .into_iter()
    .collect();
    let log = if args.peer.logs(&file) {
        Recorder::create(&args.out.join("run.mcap"), &plant, run.frame_rate, metadata)
            .context("cannot create run.mcap")?
    } else {
        Recorder::off(&plant)
    };
    let strategy = match args.mode {
        Mode::Lockstep => WaitStrategy::Hybrid {
            spin: Duration::from_micros(50),
        },
        Mode::Realtime => WaitStrategy::BusyPoll, // polled without waiting between deadlines
    };
    let node = Node::join(&domain, "plant")?.with_strategy(strategy);
    let ports = Ports {
        state: node.output::<PlantState>()?,
        truth: node.output::<Truth>()?,
        torque: node.input::<TorqueCmd>()?,
        psi: match vision.source {
            camera::Source::Vision => Some(node.input::<HeadPose>()?),
            camera::Source::Truth => None,
        },
    };
    let sensors = Sensors::start(
        &vision,
        &file.scene,
        &domain,
        &node,
        args.mode == Mode::Lockstep,
        match args.mode {
            Mode::Realtime => (args.rt_priority - 10).max(0),
            Mode::Lockstep => 0,
        },
    )?;
    let psi_source = match vision.source {
        camera::Source::Vision => "vision",
        camera::Source::Truth => "truth",
    };
    let every = common::config::frame_every(vision.rate_hz, cfg.dt);
    let mut session = Session {
        args: args.clone(),
        silence: Duration::from_secs_f64(match args.mode {
            Mode::Lockstep => cfg.lockstep_patience,
            Mode::Realtime => cfg.fallback_after,
        }),
        fallback: Fallback::new(Humanoid::default_model()?, cfg.fallback_ramp)?,
        summary: Summary {
            mode: Some(args.mode),
            dead_nodes_cleaned: node.participant().dead_nodes_cleaned(),
            psi_source: psi_source.into(),
            ..Summary::default()
        },
        cfg,
        run,
        plant,
        node,
        ports,
        sensors,
        every,
        log,
        run_id: monotonic_ns(),
        step_flags: 0,
        last: None,
        started: None,
        stop_reason: None,
        last_note: Instant::now(),
        rejected_now: false,
        applied: None,
    };
    session.summary.run_id = session.run_id;
    eprintln!(
        "plant: {} mode, dt = {} s, publishing {} and ψ from {psi_source} every {every} state(s); \
         waiting for a controller on {}",
        args.mode.name(),
        session.cfg.dt,
        domain.service_name(Topic::PlantState),
        domain.service_name(Topic::Torque)
    );
    if args.mode == Mode::Realtime {
        session.summary.scheduling = ipc::node::realtime_scheduling(args.rt_priority);
        eprintln!(
            "plant: real-time scheduling: {}; log {}",
            session.summary.scheduling,
            session.log.realtime()
        );
    }
    let outcome = session.periods();
    session.finish(outcome)
}

impl Session {
    /// The period loop; `Ok` however the run ends (steps, time, fall, signal), `Err` on an IPC
    /// or sensor failure (the logs are still written by [`Session::finish`]).
    fn periods(&mut self) -> Result<()> {
        let max_periods = (self.run.max_time / self.cfg.dt).ceil() as u64;
        let mut pace = realtime::Schedule::new(self.cfg.dt, &self.args, self.cfg.max_catch_up);
        let mut k: u64 = 0;
        while k < max_periods {
            let state = self.publish(k)?;
            let cmd = if self.started.is_none() {
                match lockstep::first_answer(self, &state)? {
                    Some(c) => {
                        self.started = Some(Instant::now());
                        pace.anchor(Instant::now());
                        eprintln!("plant: controller answered, running");
                        Some(c)
                    }
                    None => {
                        self.summary.interrupted = true;
                        break;
                    }
                }
            } else {
                match self.args.mode {
                    Mode::Lockstep => lockstep::answer(self, &state, &mut pace)?,
                    Mode::Realtime => realtime::answer(self, &state, &mut pace)?,
                }
            };
            if self.node.stop_requested() {
                self.summary.interrupted = true;
                break;
            }
            let (tau, fallback) = self.decide(cmd, &state);
            if k.is_multiple_of(u64::from(self.run.log_every)) && self.log.is_on() {
                self.log
                    .period(&state, &SimRecord::capture(&self.plant, k, &tau, fallback))?;
            }
            k += 1;
            if !self.step(&tau, fallback) {
                break;
            }
            if k.is_multiple_of(1000) {
                self.progress();
            }
        }
        self.summary.periods = k;
        if let Some(t0) = self.started {
            self.summary.wall_time_s = t0.elapsed().as_secs_f64();
        }
        if self.args.mode == Mode::Realtime {
            self.summary.drift_s = pace.drift(self.plant.state.t);
            self.summary.deadline_misses = pace.misses;
            self.summary.overruns = pace.overruns;
            self.summary.overrun_lost_s = pace.lost();
        }
        Ok(())
    }

    /// Publishes state `k` (what the sensors read), its truth, and the camera frame or ψ due.
    fn publish(&mut self, k: u64) -> Result<PlantState> {
        let mut msg = state_message(&self.plant, self.run_id, k);
        msg.flags |= std::mem::take(&mut self.step_flags);
        if self.args.mode == Mode::Lockstep {
            msg.flags |= state_flags::LOCKSTEP;
        }
        if let Some((seq, at)) = self.applied.take() {
            msg.torque_seq_applied = seq;
            msg.stamp_torque_applied_ns = at;
        }
        self.ports.state.publish_stamped(&mut msg)?;
        self.log.state(&msg)?;
        let truth = Truth::of(&self.plant, self.run_id, k);
        self.ports.truth.publish(&truth)?;
        if k.is_multiple_of(self.every) {
            self.log.truth(&truth)?;
            let mocap = self.sensors.capture(
                self.run_id,
                k,
                msg.t_sim,
                msg.stamp_publish_ns,
                &truth.head(),
            )?;
            if let Some(m) = mocap {
                self.log.psi(&m)?;
            }
        }
        if let Some(psi) = &self.ports.psi {
            while let Some(m) = psi.try_receive()? {
                if m.run_id == self.run_id {
                    self.log.psi(&m)?;
                }
            }
        }
        Ok(msg)
    }

    /// Validates and accounts a received command; returns it if it may be applied.
    fn accept(&mut self, cmd: TorqueCmd) -> Option<TorqueCmd> {
        if cmd.run_id != self.run_id {
            self.summary.foreign_torques += 1;
            return None;
        }
        let _ = self.log.torque(self.plant.state.t, &cmd);
        if !self.summary.controllers.contains(&cmd.controller_id) {
            self.summary.controllers.push(cmd.controller_id);
            if self.summary.controllers.len() > 1 {
                eprintln!(
                    "plant: controller {} took over at t = {:.3} s",
                    cmd.controller_id, self.plant.state.t
                );
            }
        }
        if cmd.flags & torque_flags::SHUTDOWN != 0 {
            return Some(cmd);
        }
        match cmd.validate() {
            Ok(()) => Some(cmd),
            Err(e) => {
                self.summary.rejected_torques += 1;
                match e {
                    TorqueError::NonFinite { .. } => self.summary.rejected_non_finite += 1,
                    TorqueError::PassiveJointActuated { .. } => {
                        self.summary.rejected_passive_joint += 1
                    }
                }
                self.step_flags |= state_flags::TORQUE_REJECTED;
                self.rejected_now = true;
                self.log.event(
                    self.plant.state.t,
                    Level::Warning,
                    format!(
                        "rejected torque {} from controller {}: {e}",
                        cmd.seq, cmd.controller_id
                    ),
                );
                if self.summary.rejected_torques <= 5 {
                    eprintln!(
                        "plant: rejected torque {} from controller {}: {e}",
                        cmd.seq, cmd.controller_id
                    );
                }
                None
            }
        }
    }

    /// The torque of this period: the controller's, or the fallback's.
    fn decide(&mut self, cmd: Option<TorqueCmd>, state: &PlantState) -> ([f64; N_JOINTS], bool) {
        let held = self.fallback.holds();
        let out = self.choose(cmd, state);
        let t = self.plant.state.t;
        match (held, self.fallback.holds()) {
            (false, true) => self
                .log
                .event(t, Level::Warning, "the fallback holds the robot"),
            (true, false) => {
                self.log
                    .event(t, Level::Info, "a controller answers again; fallback ends")
            }
            _ => {}
        }
        out
    }

    fn choose(&mut self, cmd: Option<TorqueCmd>, state: &PlantState) -> ([f64; N_JOINTS], bool) {
        let now = Instant::now();
        let mut tau = None;
        match cmd {
            Some(c) if c.flags & torque_flags::SHUTDOWN != 0 => {
                eprintln!("plant: controller {} shut down", c.controller_id);
                self.last = None;
                self.fallback.enter(Cause::Shutdown, state, self.silence);
            }
            Some(c) => {
                self.last = Some(Received { cmd: c, at: now });
                tau = Some(c);
            }
            None => {
                // Real time: the newest torque stays in force until it is older than
                // `fallback_after`.
                if let Some(r) = &self.last {
                    if self.args.mode == Mode::Realtime && r.at.elapsed() < self.silence {
                        tau = Some(r.cmd);
                    }
                }
            }
        }
        // A controller that answers while the fallback is still catching the robot waits.
        let t_sim = self.plant.state.t;
        let tau = tau.filter(|_| self.fallback.may_leave(t_sim));
        match tau {
            Some(c) => {
                self.rejected_now = false;
                self.applied = Some((c.seq, monotonic_ns()));
                self.fallback.leave(self.plant.state.t);
                (self.fallback.controller(state, &c.tau), false)
            }
            None => {
                self.applied = None;
                let cause = if std::mem::take(&mut self.rejected_now) {
                    Cause::Rejected
                } else {
                    Cause::Silence
                };
                self.fallback.enter(cause, state, self.silence);
                self.step_flags |= state_flags::FALLBACK_ACTIVE;
                (self.fallback.torque(state), true)
            }
        }
    }

    /// Integrates one period; false when the run is over (fall, error, steps reached).
    fn step(&mut self, tau: &[f64; N_JOINTS], fallback: bool) -> bool {
        if fallback {
            self.step_flags |= state_flags::FALLBACK_ACTIVE;
        }
        match self.plant.step(tau) {
            Ok(info) => {
                self.summary.clamped_torques += u64::from(info.clamped);
                if info.clamped > 0 {
                    self.step_flags |= state_flags::TORQUE_CLAMPED;
                }
                if info.switched {
                    self.log.event(
                        self.plant.state.t,
                        Level::Info,
                        format!(
                            "support switch to the {} foot, step {:.3} m",
                            self.plant.state.support.name(),
                            info.step_length
                        ),
                    );
                    self.summary.switches += 1;
                    self.summary.step_lengths.push(info.step_length);
                    self.summary.switch_times.push(self.plant.state.t);
                    if info.step_length > 0.0 {
                        self.summary.steps += 1;
                    }
                }
            }
            Err(e) => {
                self.summary.error = Some(e.to_string());
                self.stop_reason = Some(format!("simulation stopped: {e}"));
                self.step_flags |= state_flags::DIVERGED;
                return false;
            }
        }
        self.log.poses(&self.plant);
        if let Some(f) = &self.plant.state.fall {
            self.log.event(
                self.plant.state.t,
                Level::Error,
                format!("the robot fell: {f}"),
            );
            self.summary.fall = Some(f.to_string());
            self.stop_reason = Some(format!("the robot fell: {f}"));
            return false;
        }
        self.summary.steps < self.run.steps
    }

    fn progress(&mut self) {
        if self.last_note.elapsed() > Duration::from_secs(2) {
            eprintln!(
                "plant: t = {:.1} s, {} steps, support {}",
                self.plant.state.t,
                self.summary.steps,
                self.plant.state.support.name()
            );
            self.last_note = Instant::now();
        }
    }

    /// Tells the peers the run is over, stops the sensors and writes every output; the
    /// period loop's error (if any) is returned after the logs are safe.
    fn finish(mut self, outcome: Result<()>) -> Result<Summary> {
        self.summary.sim_time_s = self.plant.state.t;
        self.summary.fallback_periods = self.fallback.periods;
        self.summary.fallback_entries = self.fallback.entries;
        let mut last = state_message(&self.plant, self.run_id, self.summary.periods);
        last.flags |= state_flags::SHUTDOWN | self.step_flags;
        if let Some((seq, at)) = self.applied.take() {
            last.torque_seq_applied = seq;
            last.stamp_torque_applied_ns = at;
        }
        if self.args.mode == Mode::Lockstep {
            last.flags |= state_flags::LOCKSTEP;
        }
        let _ = self.ports.state.publish(&last);
        let sensors = self.sensors.finish();
        if let Some(e) = &self.summary.error {
            self.log.event(
                self.plant.state.t,
                Level::Error,
                format!("simulation stopped: {e}"),
            );
        }
        let logged = self.log.is_on();
        let rows = self.log.finish().context("cannot write run.mcap");
        match &sensors {
            Ok((timings, counts)) => {
                self.node.timings_mut().merge(timings);
                self.summary.sensors = *counts;
            }
            Err(e) => eprintln!("plant: the camera failed: {e:#}"),
        }
        let out = &self.args.out;
        std::fs::write(
            out.join("summary.json"),
            serde_json::to_string_pretty(&self.summary)? + "\n",
        )?;
        self.node
            .write_timings(Some(&out.join("timing_plant.json")))?;
        let rows = rows?;
        eprintln!(
            "plant: {} periods, {:.2} s simulated in {:.2} s, {} steps, {}",
            self.summary.periods,
            self.summary.sim_time_s,
            self.summary.wall_time_s,
            self.summary.steps,
            if logged {
                format!(
                    "{} messages logged in {} (the writer at most {} messages behind; {} waits \
                     for it, {} dropped)",
                    rows.messages,
                    out.join("run.mcap").display(),
                    rows.max_backlog,
                    rows.waits,
                    rows.dropped
                )
            } else {
                "no log (--no-log or run.log = false)".to_owned()
            }
        );
        if let Some(r) = &self.stop_reason {
            eprintln!("plant: {r}");
        }
        outcome?;
        sensors?;
        if self.summary.error.is_some() {
            bail!("{}", self.stop_reason.unwrap_or_default());
        }
        Ok(self.summary)
    }
}
