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
//! **Fallback** ([`sim::supervisor`]): when no valid torque arrives within `plant.fallback_after` of
//! wall time (real time; `plant.lockstep_patience` in lockstep), or the controller's last
//! command says SHUTDOWN, the plant applies its fallback, a balance law that lands the free
//! foot and stands (`laws::Balance`, on the sensors only), until a controller answers again;
//! torques are handed over without a jump both ways (`plant.fallback_ramp`); flagged in the state (`FALLBACK_ACTIVE`), counted,
//! logged. In lockstep it then paces itself by `plant.fallback_pace`. A torque with NaN/Inf, or
//! a non-zero τ1, is rejected and counted (`TORQUE_REJECTED` on the next state), never
//! integrated; torques beyond a joint's limit are clamped and counted (`TORQUE_CLAMPED`).

mod lockstep;
mod realtime;
pub mod replay;
mod sensors;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use camera::{CameraConfig, CourseConfig};
use common::msg::{state_flags, torque_flags, HeadPose, PlantState, TorqueCmd, TorqueError};
use ipc::config::{ConfigFile, RunSection};
use ipc::node::Node;
use ipc::service::{Domain, Topic};
use ipc::{monotonic_ns, Publisher, Subscriber, WaitStrategy};
use serde::Serialize;

use crate::eval::Truth;
use crate::record::{LogProbe, Recorder};
use logbook::Level;
use model::Humanoid;
use sensors::{SensorCounts, Sensors};
use sim::{Answer, Cause, Change, Drive, End, Limits, Plant, PlantConfig, Supervisor, Tally};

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
    /// Lockstep, for experiments: cut the controller's link from START for LENGTH s of
    /// simulated time (`START,LENGTH`): its answers are not taken and the fallback holds the
    /// robot at once, without waiting; from START + LENGTH on the plant waits for the answer to
    /// each state again (a deterministic controller gap, `biped gap-twin`).
    #[arg(long, value_delimiter = ',', value_name = "START,LENGTH")]
    pub cut_link: Option<Vec<f64>>,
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
    /// Where the loop's wall time went: physics; the peers (publishing the state and its
    /// frame, waiting for the controller's answer: IPC, the controller and, in lockstep,
    /// vision; the fallback's decision); logging; the other probes.
    pub budget: measure::budget::Budget,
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
    /// Times a controller took the robot back at `plant.settle_limit`, the fallback's balance
    /// law still settling.
    pub settle_limit_handbacks: u64,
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
    /// `run.mcap` stopped at this simulated time (s), a write having failed (a full disk);
    /// the file keeps what was logged up to `log_kept_to_s`.
    pub log_stopped_at_s: Option<f64>,
    /// See `log_stopped_at_s`, s.
    pub log_kept_to_s: Option<f64>,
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

/// Everything one run of the plant process carries from period to period (the plant and its
/// log are the simulation loop's, beside it).
struct Session {
    args: RunArgs,
    cfg: PlantConfig,
    run: RunSection,
    // Fields drop in this order: the ports (and the camera thread's channel) before the node,
    // so that the node, dropped last, finds no port of its own and can release the domain.
    ports: Ports,
    sensors: Sensors,
    node: Node,
    /// One camera frame (or mocap ψ) every this many states.
    every: u64,
    summary: Summary,
    fallback: Supervisor,
    silence: Duration,
    run_id: u64,
    /// Flags the driver adds to the next state (`TORQUE_REJECTED`).
    step_flags: u32,
    /// The newest valid torque and when it arrived (real time keeps it in force).
    last: Option<Received>,
    started: Option<Instant>,
    /// This period's command was rejected.
    rejected_now: bool,
    /// `--cut-link`: the periods [from, to) whose answers are not taken.
    cut: Option<(u64, u64)>,
    /// The link is back after `--cut-link`: wait for every answer until a controller has the
    /// robot again.
    rejoin: bool,
    /// The controller's command applied in the step that produces the next state, and when
    /// it was taken (`CLOCK_MONOTONIC` ns); `None` when the fallback drove the step.
    applied: Option<(u64, u64)>,
}

/// Run the plant process until the run's end, a fall, an error or a signal.
pub fn run(args: &RunArgs) -> Result<Summary> {
    let file = ConfigFile::load(&args.peer.config)?;
    let mut cfg: PlantConfig = file.section("plant")?;
    let mut run: RunSection = file.run.clone();
    let mut cam: CameraConfig = file.section("camera")?;
    let course: CourseConfig = file.section("course")?;
    if let Some(dt) = args.dt {
        cfg.dt = dt;
    }
    if let Some(t) = args.max_time {
        run.max_time = t;
    }
    if let Some(s) = args.steps {
        run.steps = s;
    }
    cam.fill_camera_rate();
    cfg.validate()?;
    run.validate().map_err(anyhow::Error::msg)?;
    cam.validate().map_err(anyhow::Error::msg)?;
    course.validate().map_err(anyhow::Error::msg)?;
    cam.check_course(&course).map_err(anyhow::Error::msg)?;
    let domain =
        Domain::new(&args.peer.domain).with_context(|| format!("--domain {}", args.peer.domain))?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    // The end-of-run files take their space now: a log that fills the disk does not take it.
    for (f, bytes) in [
        ("summary.json", common::outfile::SUMMARY_BYTES),
        ("timing_plant.json", common::outfile::TIMING_BYTES),
    ] {
        let p = args.out.join(f);
        common::outfile::reserve(&p, bytes)
            .with_context(|| format!("cannot reserve {}", p.display()))?;
    }
    let plant = Plant::new(Humanoid::default_model()?, cfg.clone())?;
    let metadata = [
        ("config".to_owned(), file.name.clone()),
        (crate::record::CONFIG_KEY.to_owned(), file.to_toml()),
        ("mode".to_owned(), args.mode.name().to_owned()),
        (
            "psi_source".to_owned(),
            format!("{:?}", cam.source).to_lowercase(),
        ),
        (
            "controller.vla.d".to_owned(),
            file.controller
                .get("vla")
                .and_then(|v| v.get("d"))
                .map(|v| v.to_string())
                .unwrap_or_default(),
        ),
    ]
    .into_iter()
    .collect();
    let log = if args.peer.logs(&file) {
        Recorder::create(
            "plant",
            &args.out.join("run.mcap"),
            &plant,
            run.frame_rate,
            metadata,
        )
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
        psi: match cam.source {
            camera::Source::Vision => Some(node.input::<HeadPose>()?),
            camera::Source::Truth => None,
        },
    };
    let sensors = Sensors::start(
        &cam,
        &course,
        &file.scene,
        &domain,
        &node,
        args.mode == Mode::Lockstep,
        match args.mode {
            Mode::Realtime => (args.rt_priority - 10).max(0),
            Mode::Lockstep => 0,
        },
    )?;
    let psi_source = match cam.source {
        camera::Source::Vision => "vision",
        camera::Source::Truth => "truth",
    };
    let every = common::config::frame_every(cam.rate_hz, cfg.dt);
    let periods = |t: f64| (t / cfg.dt).round() as u64;
    let cut = match args.cut_link.as_deref() {
        None => None,
        Some(&[start, length]) if args.mode == Mode::Lockstep && start >= 0.0 && length >= 0.0 => {
            Some((periods(start), periods(start + length)))
        }
        Some(v) => {
            bail!("--cut-link {v:?}: needs START,LENGTH >= 0 s of simulated time, in lockstep")
        }
    };
    let mut session = Session {
        args: args.clone(),
        silence: Duration::from_secs_f64(match args.mode {
            Mode::Lockstep => cfg.lockstep_patience,
            Mode::Realtime => cfg.fallback_after,
        }),
        fallback: Supervisor::new(
            Humanoid::default_model()?,
            cfg.fallback.clone(),
            cfg.fallback_ramp,
            cfg.settle_limit,
        )?,
        summary: Summary {
            mode: Some(args.mode),
            dead_nodes_cleaned: node.participant().dead_nodes_cleaned(),
            psi_source: psi_source.into(),
            ..Summary::default()
        },
        cfg,
        run,
        node,
        ports,
        sensors,
        every,
        run_id: monotonic_ns(),
        step_flags: 0,
        last: None,
        started: None,
        rejected_now: false,
        cut,
        rejoin: false,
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
            log.realtime()
        );
    }
    let mut plant = plant;
    let mut tally = Tally::default();
    let outcome = session.periods(&mut plant, &log, &mut tally);
    session.finish(&plant, log, &tally, outcome)
}

/// A progress line every 1000 periods, at most one per 2 s of wall time:
/// `plant: t = 12.3 s, 15 steps, support left`.
struct Progress {
    /// Forward steps so far.
    steps: u32,
    last_note: Instant,
}

impl sim::Probe for Progress {
    fn stepped(&mut self, plant: &Plant, k: u64, _: &sim::StepInfo) -> Result<()> {
        if (k + 1).is_multiple_of(1000) && self.last_note.elapsed() > Duration::from_secs(2) {
            eprintln!(
                "plant: t = {:.1} s, {} steps, support {}",
                plant.state.t,
                self.steps,
                plant.state.support.name()
            );
            self.last_note = Instant::now();
        }
        Ok(())
    }

    fn switched(&mut self, _: &Plant, _: u64, info: &sim::StepInfo) -> Result<()> {
        self.steps += u32::from(info.forward_step());
        Ok(())
    }
}

/// The plant process as the simulation loop's driver: publishes each state, waits for (or
/// collects) the controller's answer, and lets the supervisor decide.
struct Process<'a> {
    s: &'a mut Session,
    log: &'a Recorder,
    pace: realtime::Schedule,
}

impl sim::Driver for Process<'_> {
    fn drive(&mut self, plant: &Plant, k: u64, state: &mut PlantState) -> Result<Option<Drive>> {
        let s = &mut *self.s;
        s.publish(plant, k, state, self.log)?;
        let cmd = if s.started.is_none() {
            match lockstep::first_answer(s, state, self.log)? {
                Some(c) => {
                    s.started = Some(Instant::now());
                    self.pace.anchor(Instant::now());
                    eprintln!("plant: controller answered, running");
                    Some(c)
                }
                None => {
                    s.summary.interrupted = true;
                    return Ok(None);
                }
            }
        } else {
            match s.args.mode {
                Mode::Lockstep => lockstep::answer(s, state, &mut self.pace, self.log)?,
                Mode::Realtime => realtime::answer(s, state, &mut self.pace, self.log)?,
            }
        };
        if s.node.stop_requested() {
            s.summary.interrupted = true;
            return Ok(None);
        }
        Ok(Some(s.decide(cmd, state, self.log)))
    }
}

impl Session {
    /// The period loop; `Ok` however the run ends (steps, time, fall, signal), `Err` on an IPC
    /// or sensor failure (the logs are still written by [`Session::finish`]).
    fn periods(&mut self, plant: &mut Plant, log: &Recorder, tally: &mut Tally) -> Result<()> {
        let limits = Limits {
            periods: (self.run.max_time / self.cfg.dt).ceil() as u64,
            steps: self.run.steps,
        };
        let pace = realtime::Schedule::new(self.cfg.dt, &self.args, self.cfg.max_catch_up);
        let (run_id, log_every) = (self.run_id, self.run.log_every);
        let mut driver = Process { s: self, log, pace };
        let mut log_probe = sim::Timed::new(LogProbe::new(log, log_every));
        let mut progress = Progress {
            steps: 0,
            last_note: Instant::now(),
        };
        let ended = sim::run(
            plant,
            run_id,
            0,
            limits,
            &mut driver,
            &mut [&mut log_probe, tally, &mut progress],
        );
        let pace = driver.pace;
        let ended = ended?;
        let t = ended.time;
        self.summary.budget = measure::budget::Budget::new(
            t.wall_s,
            &[
                ("physics", t.physics_s),
                ("peers", t.drive_s),
                ("logging", log_probe.seconds),
                ("other probes", (t.probes_s - log_probe.seconds).max(0.0)),
            ],
        );
        self.step_flags |= ended.flags;
        self.summary.periods = ended.periods;
        match &ended.end {
            End::Fell(f) => self.summary.fall = Some(f.to_string()),
            End::Failed(e) => self.summary.error = Some(e.to_string()),
            End::Steps | End::Periods | End::Stopped => {}
        }
        if let Some(t0) = self.started {
            self.summary.wall_time_s = t0.elapsed().as_secs_f64();
        }
        if self.args.mode == Mode::Realtime {
            self.summary.drift_s = pace.drift(plant.state.t);
            self.summary.deadline_misses = pace.misses;
            self.summary.overruns = pace.overruns;
            self.summary.overrun_lost_s = pace.lost();
        }
        Ok(())
    }

    /// Publishes state `k` (what the sensors read), its truth, and the camera frame or ψ due.
    fn publish(
        &mut self,
        plant: &Plant,
        k: u64,
        msg: &mut PlantState,
        log: &Recorder,
    ) -> Result<()> {
        msg.flags |= std::mem::take(&mut self.step_flags);
        if self.args.mode == Mode::Lockstep {
            msg.flags |= state_flags::LOCKSTEP;
        }
        if k.is_multiple_of(self.every) {
            msg.flags |= state_flags::PSI_DUE;
        }
        if let Some((seq, at)) = self.applied.take() {
            msg.torque_seq_applied = seq;
            msg.stamp_torque_applied_ns = at;
        }
        self.ports.state.publish_stamped(msg)?;
        log.state(msg)?;
        let truth = Truth::of(plant, self.run_id, k);
        self.ports.truth.publish(&truth)?;
        if k.is_multiple_of(self.every) {
            log.truth(&truth)?;
            let mocap = self.sensors.capture(
                self.run_id,
                k,
                msg.t_sim,
                msg.stamp_publish_ns,
                &truth.head(),
            )?;
            if let Some(m) = mocap {
                log.psi(&m)?;
            }
        }
        if let Some(psi) = &self.ports.psi {
            while let Some(m) = psi.try_receive()? {
                if m.run_id == self.run_id {
                    log.psi(&m)?;
                }
            }
        }
        Ok(())
    }

    /// Whether period `seq`'s answers are not taken (`--cut-link`); at the cut's end the plant
    /// waits for the answers again.
    fn cut_now(&mut self, seq: u64) -> bool {
        match self.cut {
            Some((from, to)) if (from..to).contains(&seq) => true,
            Some((_, to)) if seq == to => {
                self.rejoin = true;
                false
            }
            _ => false,
        }
    }

    /// Validates and accounts a received command answering `state`; returns it if it may
    /// be applied.
    fn accept(&mut self, cmd: TorqueCmd, state: &PlantState, log: &Recorder) -> Option<TorqueCmd> {
        let t = state.t_sim;
        if cmd.run_id != self.run_id {
            self.summary.foreign_torques += 1;
            return None;
        }
        let _ = log.torque(t, &cmd);
        if !self.summary.controllers.contains(&cmd.controller_id) {
            self.summary.controllers.push(cmd.controller_id);
            if self.summary.controllers.len() > 1 {
                eprintln!(
                    "plant: controller {} took over at t = {:.3} s",
                    cmd.controller_id, t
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
                log.event(
                    t,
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

    /// The torque of this period, the controller's or the fallback's, as the supervisor
    /// decides from what arrived; its changes said and logged.
    fn decide(&mut self, cmd: Option<TorqueCmd>, state: &PlantState, log: &Recorder) -> Drive {
        let mut offered = None;
        let answer = match cmd {
            Some(c) if c.flags & torque_flags::SHUTDOWN != 0 => {
                eprintln!("plant: controller {} shut down", c.controller_id);
                self.last = None;
                Answer::Shutdown
            }
            Some(c) => {
                self.last = Some(Received {
                    cmd: c,
                    at: Instant::now(),
                });
                offered = Some(c.seq);
                Answer::Torque(c.tau)
            }
            // Real time: the newest torque stays in force until it is older than
            // `fallback_after`.
            None => match &self.last {
                Some(r) if self.args.mode == Mode::Realtime && r.at.elapsed() < self.silence => {
                    offered = Some(r.cmd.seq);
                    Answer::Torque(r.cmd.tau)
                }
                _ if self.rejected_now => Answer::Rejected,
                _ => Answer::Silent,
            },
        };
        self.rejected_now = false;
        let d = self.fallback.decide(answer, state);
        self.applied = offered
            .filter(|_| !d.fallback)
            .map(|seq| (seq, monotonic_ns()));
        let t = state.t_sim;
        match d.change {
            Some(Change::Entered(cause)) => {
                let cut = self.cut.is_some_and(|(from, to)| (from..to).contains(&state.seq));
                let wait = match cause {
                    Cause::Silence if cut => " (the link is cut: --cut-link)".to_owned(),
                    Cause::Silence => format!(" for {:?}", self.silence),
                    Cause::Shutdown | Cause::Rejected => String::new(),
                };
                eprintln!(
                    "plant: {}{wait} at t = {t:.3} s: the fallback holds the robot",
                    cause.describe()
                );
                log.event(t, Level::Warning, "the fallback holds the robot");
            }
            Some(Change::HeldBack) => eprintln!(
                "plant: a controller answers at t = {t:.3} s; the balance law hands it the robot once it stands at rest"
            ),
            Some(Change::Left) => {
                eprintln!("plant: a controller answers again at t = {t:.3} s; fallback ends");
                log.event(t, Level::Info, "a controller answers again; fallback ends");
                self.rejoin = false;
            }
            Some(Change::LeftAtSettleLimit) => {
                let limit = self.cfg.settle_limit;
                eprintln!(
                    "plant: the balance law still settles at t = {t:.3} s, {limit} s after it \
                     took over (plant.settle_limit): the controller takes the robot back anyway"
                );
                log.event(
                    t,
                    Level::Warning,
                    "settle limit: a controller takes the robot back from a settling balance law",
                );
                self.rejoin = false;
            }
            None => {}
        }
        Drive {
            tau: d.tau,
            fallback: d.fallback,
        }
    }

    /// Tells the peers the run is over, stops the sensors and writes every output; the
    /// period loop's error (if any) is returned after the logs are safe.
    fn finish(
        mut self,
        plant: &Plant,
        log: Recorder,
        tally: &Tally,
        outcome: Result<()>,
    ) -> Result<Summary> {
        self.summary.sim_time_s = plant.state.t;
        self.summary.fallback_periods = self.fallback.periods;
        self.summary.fallback_entries = self.fallback.entries;
        self.summary.settle_limit_handbacks = self.fallback.settle_limit_handbacks;
        self.summary.steps = tally.steps;
        self.summary.switches = tally.switches;
        self.summary.step_lengths.clone_from(&tally.step_lengths);
        self.summary.switch_times.clone_from(&tally.switch_times);
        self.summary.clamped_torques = tally.clamped;
        let stop_reason = match (&self.summary.fall, &self.summary.error) {
            (Some(f), _) => Some(format!("the robot fell: {f}")),
            (None, Some(e)) => Some(format!("simulation stopped: {e}")),
            (None, None) => None,
        };
        let mut last = plant.state_message(self.run_id, self.summary.periods);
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
        let logged = log.is_on();
        let rows = log.finish().context("cannot write run.mcap");
        match &sensors {
            Ok((timings, counts)) => {
                self.node.timings_mut().merge(timings);
                self.summary.sensors = *counts;
            }
            Err(e) => eprintln!("plant: the camera failed: {e:#}"),
        }
        if let Ok(Some(s)) = rows.as_ref().map(|r| r.stopped) {
            self.summary.log_stopped_at_s = Some(s.at_ns as f64 * 1e-9);
            self.summary.log_kept_to_s = Some(s.kept_ns as f64 * 1e-9);
        }
        let out = &self.args.out;
        common::outfile::write(
            &out.join("summary.json"),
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
        if let Some(r) = &stop_reason {
            eprintln!("plant: {r}");
        }
        outcome?;
        sensors?;
        if self.summary.error.is_some() {
            bail!("{}", stop_reason.unwrap_or_default());
        }
        Ok(self.summary)
    }
}
