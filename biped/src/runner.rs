//! The in-process runner: plant and control law in one loop, ψ from the plant's motion capture
//! or from the head camera (`camera.source`: the same [`plant::eval::Mocap`] as the plant
//! process, or the same renderer and [`vision::Tracker`] as the plant's camera thread and the
//! vision process), one ψ every `1/(camera.rate_hz · dt)` states, the newest valid one handed
//! to the law. The three-process version runs the same state message → ψ → observation → law
//! → [`Plant::step`] sequence, so both write the same per-period records in `run.mcap`.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use common::{Scene, Side};
use laws::Observation;
use model::Humanoid;
use sim::{Plant, SimState, StepInfo};

use crate::config::RunConfig;
use controller::host::Host;
use controller::registry::MakeLaw;
use laws::wire::terms_record;
use plant::eval::{Mocap, Truth};
use plant::record::{LogProbe, Recorder};

/// What the controller sees of the plant this period, through the same conversions the three
/// processes use: the plant's state message, ψ from the motion capture (`--source truth`), and
/// the controller's observation of both.
pub fn observe(plant: &Plant, scene: &Scene, seq: u64) -> Observation {
    let state = plant.state_message(0, seq);
    let head = Truth::of(plant, 0, seq).head();
    let psi = Mocap::new(&vision::CameraConfig::default(), scene).psi(&head, seq, state.t_sim);
    // The messages come from our own plant: their codes are always valid.
    laws::wire::observation(&state, Some(&psi)).unwrap_or_else(|_| unreachable_observation(&state))
}

fn unreachable_observation(state: &common::msg::PlantState) -> Observation {
    Observation {
        t: state.t_sim,
        t_switch: state.t_switch,
        support: Side::Right,
        switches: state.steps,
        q: state.q,
        qd: state.qd,
        free_foot: common::ContactPhase::Swing,
        support_foot: common::ContactPhase::Flat,
        psi: None,
        psi_captured: f64::NAN,
    }
}

/// One recorded instant for the pictures: each link's segment in the sagittal plane (x, z of
/// both ends of its visual box's long axis, m, for the stick figure), its visual box's world
/// pose (for the 3-D view) and which foot supports.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Time, s.
    pub t: f64,
    /// (x0, z0, x1, z1) per link, in the order of the right-rooted model's links.
    pub segments: Vec<[f64; 4]>,
    /// World pose `[x, y, z, qw, qx, qy, qz]` (m; unit quaternion, box frame → world) of
    /// each link's visual box, same order; the boxes' sizes are [`box_sizes`].
    pub boxes: Vec<[f64; 7]>,
    /// Which foot supports.
    pub support: Side,
}

/// A time series of one joint for the phase portraits.
#[derive(Debug, Clone, Default)]
pub struct Series {
    /// Time, s.
    pub t: Vec<f64>,
    /// Angle, rad.
    pub q: Vec<f64>,
    /// Rate, rad/s.
    pub qd: Vec<f64>,
}

impl Series {
    /// The phase portrait's points (angle rad, rate rad/s) of the samples with `lo <= t < hi`.
    pub fn portrait(&self, lo: f64, hi: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.t
            .iter()
            .zip(self.q.iter().zip(&self.qd))
            .filter(move |(t, _)| **t >= lo && **t < hi)
            .map(|(_, (q, v))| (*q, *v))
    }
}

/// The smallest box around `points`: ((angle min, max), (rate min, max)); `None` if there are
/// none.
pub fn bounds(points: impl IntoIterator<Item = (f64, f64)>) -> Option<((f64, f64), (f64, f64))> {
    points.into_iter().fold(None, |b, (q, v)| {
        let ((qlo, qhi), (vlo, vhi)) = b.unwrap_or((
            (f64::INFINITY, f64::NEG_INFINITY),
            (f64::INFINITY, f64::NEG_INFINITY),
        ));
        Some(((qlo.min(q), qhi.max(q)), (vlo.min(v), vhi.max(v))))
    })
}

/// What a run produced.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Forward steps (support switches whose new support foot landed ahead of the old one).
    pub steps: u32,
    /// All support switches.
    pub switches: u32,
    /// Step length of every switch, m (new support pivot x − old).
    pub step_lengths: Vec<f64>,
    /// Times of the switches, s.
    pub switch_times: Vec<f64>,
    /// How it fell, if it did.
    pub fall: Option<String>,
    /// A simulation error that stopped the run, if any.
    pub error: Option<String>,
    /// Simulated time, s.
    pub sim_time: f64,
    /// Wall-clock time of the loop, s.
    pub wall_time: f64,
    /// Joint 8 (waist twist), 11 (right shoulder), 14 (left shoulder).
    pub waist: Series,
    /// Right shoulder (joint 11).
    pub shoulder_right: Series,
    /// Left shoulder (joint 14).
    pub shoulder_left: Series,
    /// Stick-figure frames.
    pub frames: Vec<Frame>,
    /// Torques clamped at their limits, count.
    pub clamped: u64,
    /// Largest penetration of a sole point into the floor seen, m.
    pub max_penetration: f64,
    /// Head height at the start, m.
    pub head_start: f64,
    /// Lowest head height during the run, m.
    pub head_min: f64,
    /// Errors of ψ against the truth, when ψ came from the camera (evaluation only).
    pub psi_errors: Option<vision::PsiErrorStats>,
    /// How the law used ψ: fresh, held and dropped (fallback) periods.
    pub psi_use: Option<laws::PsiStats>,
    /// With the camera, or true ψ at a frame rate (older than the period): error of the ψ the
    /// controller used (after its gate: carried forward, blended, held) against the true ψ,
    /// over the periods it used one (`frames` = periods).
    pub psi_used_errors: Option<vision::PsiErrorStats>,
    /// The true head pose in the world per control period (time s, pose), when
    /// [`Runner::record_head`] is set.
    pub head_track: Vec<(f64, nalgebra::Isometry3<f64>)>,
    /// Where the run's wall time went: physics, controller, the ψ source (render and
    /// estimate with the camera; the motion capture), logging, the other probes.
    pub budget: measure::budget::Budget,
}

impl Outcome {
    /// The step lengths as Fig. 7's points: (step number from 1, length m).
    pub fn step_points(&self) -> Vec<(f64, f64)> {
        self.step_lengths
            .iter()
            .enumerate()
            .map(|(i, l)| ((i + 1) as f64, *l))
            .collect()
    }

    /// The series of the paper's phase portraits, in the order of its Figs. 4–6: the waist
    /// (joint 8), the right shoulder (joint 11), the left shoulder (joint 14).
    pub fn portraits(&self) -> [&Series; 3] {
        [&self.waist, &self.shoulder_right, &self.shoulder_left]
    }
}

impl Outcome {
    /// Nothing yet: no steps, empty series, the lowest head height +∞.
    pub fn empty() -> Self {
        Outcome {
            steps: 0,
            switches: 0,
            step_lengths: vec![],
            switch_times: vec![],
            fall: None,
            error: None,
            sim_time: 0.0,
            wall_time: 0.0,
            waist: Series::default(),
            shoulder_right: Series::default(),
            shoulder_left: Series::default(),
            frames: vec![],
            clamped: 0,
            max_penetration: 0.0,
            head_start: 0.0,
            head_min: f64::INFINITY,
            psi_errors: None,
            psi_use: None,
            psi_used_errors: None,
            head_track: vec![],
            budget: measure::budget::Budget::default(),
        }
    }
}

/// Segments of every link for the stick figure, from a model's kinematics in `d`, in the
/// link order `order` (the right-rooted model's order, whichever foot supports).
pub fn segments(m: &model::Model, d: &model::Data, order: &[usize]) -> Vec<[f64; 4]> {
    order
        .iter()
        .map(|&i| {
            let l = &m.links[i];
            let b = l.visual[0];
            // Along the box's longest edge (the foot's is its length, the others' their height).
            let k = if b.size.x > b.size.z { 0 } else { 2 };
            let mut half = nalgebra::Vector3::zeros();
            half[k] = b.size[k] * 0.5;
            let axis = b.rot * half;
            let (a, c) = (b.pos - axis, b.pos + axis);
            let (pa, pc) = (
                d.world_pos[i] + d.world_rot[i] * a,
                d.world_pos[i] + d.world_rot[i] * c,
            );
            [pa.x, pa.z, pc.x, pc.z]
        })
        .collect()
}

/// World poses of every link's visual box (see [`Frame::boxes`]) from a model's kinematics in
/// `d`, in the link order `order`.
pub fn box_poses(m: &model::Model, d: &model::Data, order: &[usize]) -> Vec<[f64; 7]> {
    order
        .iter()
        .map(|&i| {
            let b = m.links[i].visual[0];
            let p = d.world_pos[i] + d.world_rot[i] * b.pos;
            let q = nalgebra::UnitQuaternion::from_rotation_matrix(
                &nalgebra::Rotation3::from_matrix_unchecked(d.world_rot[i] * b.rot),
            );
            [p.x, p.y, p.z, q.w, q.i, q.j, q.k]
        })
        .collect()
}

/// The sizes (m, along the box's own x, y, z) of every link's visual box, in the model file's
/// link order (that of [`Frame::boxes`]).
pub fn box_sizes(humanoid: &model::Humanoid) -> Vec<[f64; 3]> {
    let m = humanoid.floating(Side::Right);
    link_orders(humanoid)[Side::Right.index()]
        .iter()
        .map(|&i| {
            let b = m.links[i].visual[0].size;
            [b.x, b.y, b.z]
        })
        .collect()
}

pub use plant::record::link_orders;

/// The in-process experiment.
pub struct Runner {
    /// The plant.
    pub plant: Plant,
    /// The controller host and its law (from `[controller] law`), as the controller process
    /// runs them.
    pub host: Host<MakeLaw>,
    /// Where ψ comes from.
    pub psi_source: PsiFeed,
    /// Record the true head pose every period into [`Outcome::head_track`].
    pub record_head: bool,
    cfg: RunConfig,
    link_order: [Vec<usize>; 2],
}

impl Runner {
    /// Build plant and controller from a validated config, on the shipped model.
    pub fn new(cfg: &RunConfig) -> Result<Self> {
        Self::with_humanoid(cfg, Humanoid::default_model().context("model")?)
    }

    /// The same with a law of your own in place of `[controller] law`: `make` makes a fresh
    /// one for the run, as [`controller::node::main`] serves one in a process (no standby
    /// for want of ψ).
    pub fn with_law(cfg: &RunConfig, make: MakeLaw) -> Result<Self> {
        let mut r = Self::new(cfg)?;
        let humanoid = r.plant.humanoid().clone();
        r.host = Host::new(make, &humanoid, 0.0, controller::standby::WALK_AFTER, 0.0)
            .context("controller")?;
        Ok(r)
    }

    /// The same on another body (plant and controller alike; `biped identify` varies it).
    pub fn with_humanoid(cfg: &RunConfig, humanoid: Humanoid) -> Result<Self> {
        let plant = Plant::new(humanoid.clone(), cfg.plant.clone()).context("plant")?;
        let built = controller::registry::build(&cfg.controller, &humanoid, &cfg.scene)
            .context("controller")?;
        let host = Host::new(
            built.make,
            &humanoid,
            built.stand_after,
            controller::standby::WALK_AFTER,
            built.psi_max_age,
        )
        .context("controller")?;
        let link_order = link_orders(&humanoid);
        let psi_source = PsiFeed::new(&cfg.camera, &cfg.course, &cfg.estimator, &cfg.scene)?;
        Ok(Self {
            plant,
            host,
            psi_source,
            record_head: false,
            cfg: cfg.clone(),
            link_order,
        })
    }

    /// Run until the configured number of steps, the time limit, a fall or an error, through
    /// the one simulation loop ([`sim::run`]). With a `dir` (and `run.log`), writes the plant
    /// log `run.mcap` and the controller log `controller.mcap` there as it goes (by writer
    /// threads, finished on every exit path); `progress` is called about once per simulated
    /// second.
    pub fn run(
        &mut self,
        dir: Option<&Path>,
        mut progress: impl FnMut(&SimState, u32),
    ) -> Result<Outcome> {
        let (log, terms_log) = match dir.filter(|_| self.cfg.run.log) {
            Some(d) => (
                Recorder::create(
                    "runner",
                    &d.join("run.mcap"),
                    &self.plant,
                    self.cfg.run.frame_rate,
                    self.metadata(),
                )
                .context("cannot create run.mcap")?,
                Some(
                    controller::log::create("runner", &d.join("controller.mcap"))
                        .context("cannot create controller.mcap")?,
                ),
            ),
            None => (Recorder::off(&self.plant), None),
        };
        let dt = self.plant.config().dt;
        let run = self.cfg.run.clone();
        let mut out = Outcome::empty();
        let head_start = self.plant.head_pose().0.z;
        out.head_start = head_start;
        let every = common::config::frame_every(self.cfg.camera.rate_hz, dt);
        let start = Instant::now();
        let mut driver = InProcess {
            host: &mut self.host,
            psi_source: &mut self.psi_source,
            log: &log,
            terms_log: terms_log.as_ref(),
            log_every: u64::from(run.log_every),
            every,
            newest: None,
            errors: vision::PsiErrorStats::default(),
            track_used: false,
            used_errors: vision::PsiErrorStats::default(),
            target_inv: self.cfg.scene.target_pose().inverse(),
            record_head: self.record_head,
            out: &mut out,
            controller_s: 0.0,
            psi_s: 0.0,
            log_s: 0.0,
        };
        // The ψ the controller used (carried forward, blended) against the truth, per period,
        // when ψ can be older than the period (the camera, or true ψ at a frame rate).
        driver.track_used = driver.psi_source.is_camera() || every > 1;
        let mut watch = Watch {
            frames: Vec::new(),
            frame_every: ((1.0 / run.frame_rate) / dt).round().max(1.0) as u64,
            link_order: &self.link_order,
            head_min: head_start,
            max_penetration: 0.0,
            steps: 0,
            next_progress: 1.0,
            progress: &mut progress,
        };
        let mut tally = sim::Tally::default();
        let mut log_probe = sim::Timed::new(LogProbe::new(&log, run.log_every));
        let limits = sim::Limits {
            periods: (run.max_time / dt).ceil() as u64,
            steps: run.steps,
        };
        let ended = sim::run(
            &mut self.plant,
            0,
            0,
            limits,
            &mut driver,
            &mut [&mut log_probe, &mut tally, &mut watch],
        );
        let (errors, used_errors, track_used) =
            (driver.errors, driver.used_errors, driver.track_used);
        let (controller_s, psi_s, driver_log_s) = (driver.controller_s, driver.psi_s, driver.log_s);
        let log_probe_s = log_probe.seconds;
        let is_camera = self.psi_source.is_camera();
        let logs_done = || -> Result<()> {
            log.finish().context("cannot write run.mcap")?;
            if let Some(l) = terms_log {
                l.finish().context("cannot write controller.mcap")?;
            }
            Ok(())
        };
        let ended = match ended {
            Ok(e) => e,
            Err(e) => {
                logs_done()?;
                return Err(e);
            }
        };
        match ended.end {
            sim::End::Fell(f) => out.fall = Some(f.to_string()),
            sim::End::Failed(e) => out.error = Some(e.to_string()),
            sim::End::Steps | sim::End::Periods | sim::End::Stopped => {}
        }
        out.frames = watch.frames;
        out.head_min = watch.head_min;
        out.max_penetration = watch.max_penetration;
        out.steps = tally.steps;
        out.switches = tally.switches;
        out.step_lengths = tally.step_lengths;
        out.switch_times = tally.switch_times;
        out.clamped = tally.clamped;
        out.sim_time = self.plant.state.t;
        if is_camera {
            let mut errors = errors;
            errors.finish();
            out.psi_errors = Some(errors);
        }
        if track_used {
            let mut used = used_errors;
            used.finish();
            out.psi_used_errors = Some(used);
        }
        out.psi_use = self.host.law().telemetry().psi_stats;
        {
            let t = ended.time;
            let logging = driver_log_s + log_probe_s;
            let mut parts = vec![("physics", t.physics_s), ("controller", controller_s)];
            match &self.psi_source {
                PsiFeed::Camera(c) => {
                    parts.extend([("render", c.render_s), ("estimate", c.estimate_s)]);
                }
                PsiFeed::Mocap(_) => parts.push(("motion capture", psi_s)),
            }
            parts.extend([
                ("logging", logging),
                ("other probes", (t.probes_s - log_probe_s).max(0.0)),
            ]);
            out.budget = measure::budget::Budget::new(t.wall_s, &parts);
        }
        out.wall_time = start.elapsed().as_secs_f64();
        logs_done()?;
        Ok(out)
    }

    /// The run's metadata for the logs.
    fn metadata(&self) -> std::collections::BTreeMap<String, String> {
        [
            ("config", self.cfg.name.clone()),
            (
                plant::record::CONFIG_KEY,
                self.cfg.to_toml().unwrap_or_default(),
            ),
            ("mode", "in-process".to_owned()),
            (
                "psi_source",
                format!("{:?}", self.cfg.camera.source).to_lowercase(),
            ),
            ("controller.vla.d", self.cfg.controller.vla.d.to_string()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_owned(), v))
        .collect()
    }
}

/// The in-process runner as the simulation loop's driver: ψ from its feed at the frame rate,
/// the law's torque for the state, and the messages logged as the plant process and the
/// controller log them.
struct InProcess<'a> {
    host: &'a mut Host<MakeLaw>,
    psi_source: &'a mut PsiFeed,
    log: &'a Recorder,
    terms_log: Option<&'a logbook::Logbook>,
    log_every: u64,
    every: u64,
    newest: Option<common::msg::HeadPose>,
    errors: vision::PsiErrorStats,
    track_used: bool,
    used_errors: vision::PsiErrorStats,
    target_inv: nalgebra::Isometry3<f64>,
    record_head: bool,
    out: &'a mut Outcome,
    /// Wall time in the controller host, in the ψ source and in logging calls, s.
    controller_s: f64,
    psi_s: f64,
    log_s: f64,
}

impl sim::Driver for InProcess<'_> {
    fn drive(
        &mut self,
        plant: &Plant,
        k: u64,
        state: &mut common::msg::PlantState,
    ) -> Result<Option<sim::Drive>> {
        let truth_msg = Truth::of(plant, 0, k);
        let truth = truth_msg.head();
        if k.is_multiple_of(self.every) {
            state.flags |= common::msg::state_flags::PSI_DUE;
        }
        let mut t = Instant::now();
        self.log.state(state)?;
        lap(&mut t, &mut self.log_s);
        if k.is_multiple_of(self.every) {
            let psi = self.psi_source.capture(&truth, k, state.t_sim);
            lap(&mut t, &mut self.psi_s);
            self.errors.add(&psi, &(self.target_inv * truth));
            t = Instant::now();
            self.log.truth(&truth_msg)?;
            self.log.psi(&psi)?;
            lap(&mut t, &mut self.log_s);
            self.newest = Some(psi);
        }
        if self.record_head {
            self.out.head_track.push((state.t_sim, truth));
        }
        let valid = self.newest.filter(|p| p.valid != 0);
        t = Instant::now();
        self.host.admit(state)?;
        let (obs, tau) = self
            .host
            .answer(state, valid.as_ref())?
            .map_err(|e| anyhow::anyhow!("the runner's own state is out of contract: {e}"))?;
        lap(&mut t, &mut self.controller_s);
        if let Some(used) = self
            .host
            .law()
            .telemetry()
            .psi_used
            .filter(|_| self.track_used)
        {
            let truth = self.target_inv * truth;
            let head = used.inverse(); // R_T_H
            self.used_errors.add_error(
                vision::estimate::position_error(&head, &truth),
                vision::estimate::rotation_error(&head.rotation, &truth.rotation),
            );
        }
        let cmd = common::msg::TorqueCmd {
            seq: k,
            state_seq: k,
            tau,
            ..Default::default()
        };
        t = Instant::now();
        self.log.torque(obs.t, &cmd)?;
        if k.is_multiple_of(self.log_every) {
            if let Some(l) = self.terms_log {
                let stale = valid.is_none_or(|p| p.state_seq != k);
                if let Some(r) = terms_record(obs.t, &self.host.law().telemetry(), stale) {
                    controller::log::record(l, &r)?;
                }
            }
        }
        lap(&mut t, &mut self.log_s);
        record(self.out, &obs);
        Ok(Some(sim::Drive::law(tau)))
    }
}

/// Adds the wall time since `*t` to `slot` (s) and restarts `*t`.
fn lap(t: &mut Instant, slot: &mut f64) {
    let now = Instant::now();
    *slot += (now - *t).as_secs_f64();
    *t = now;
}

/// The runner's own probe: stick-figure frames, the lowest head, the deepest penetration and
/// the progress calls.
struct Watch<'a, P: FnMut(&SimState, u32)> {
    frames: Vec<Frame>,
    frame_every: u64,
    link_order: &'a [Vec<usize>; 2],
    head_min: f64,
    max_penetration: f64,
    steps: u32,
    next_progress: f64,
    progress: &'a mut P,
}

impl<P: FnMut(&SimState, u32)> sim::Probe for Watch<'_, P> {
    fn period(
        &mut self,
        plant: &Plant,
        k: u64,
        _: &common::msg::PlantState,
        _: &sim::Drive,
    ) -> Result<()> {
        if k.is_multiple_of(self.frame_every) {
            let order = &self.link_order[plant.state.support.index()];
            let m = plant.humanoid().floating(plant.state.support);
            self.frames.push(Frame {
                t: plant.state.t,
                segments: segments(m, plant.data(), order),
                boxes: box_poses(m, plant.data(), order),
                support: plant.state.support,
            });
        }
        Ok(())
    }

    fn stepped(&mut self, plant: &Plant, _: u64, _: &StepInfo) -> Result<()> {
        self.head_min = self.head_min.min(plant.head_pose().0.z);
        for c in &plant.state.contact {
            if c.phase.touching() {
                self.max_penetration = self.max_penetration.max(-c.lowest);
            }
        }
        if plant.state.t >= self.next_progress {
            self.next_progress += 1.0;
            (self.progress)(&plant.state, self.steps);
        }
        Ok(())
    }

    fn switched(&mut self, _: &Plant, _: u64, info: &StepInfo) -> Result<()> {
        self.steps += u32::from(info.forward_step());
        Ok(())
    }
}

fn record(out: &mut Outcome, obs: &Observation) {
    use common::joints::{LEFT_SHOULDER, RIGHT_SHOULDER, WAIST_TWIST};
    for (s, j) in [
        (&mut out.waist, WAIST_TWIST),
        (&mut out.shoulder_right, RIGHT_SHOULDER),
        (&mut out.shoulder_left, LEFT_SHOULDER),
    ] {
        s.t.push(obs.t);
        s.q.push(obs.q[j]);
        s.qd.push(obs.qd[j]);
    }
}

/// Where the in-process runner's ψ comes from: what the plant process's motion capture or its
/// camera thread and the vision process give, in one loop.
#[derive(Debug, Clone)]
pub enum PsiFeed {
    /// The motion capture (`camera.source = "truth"`).
    Mocap(Mocap),
    /// The head camera and the estimator (`camera.source = "vision"`).
    Camera(Box<vision::InProcessCamera>),
}

impl PsiFeed {
    /// The feed `cam` asks for (its source), in the world of `scene`: the motion capture, or
    /// the camera looking at `course` with the estimator of `estimator`.
    pub fn new(
        cam: &vision::CameraConfig,
        course: &vision::CourseConfig,
        estimator: &vision::EstimatorSection,
        scene: &Scene,
    ) -> Result<Self> {
        Ok(match cam.source {
            vision::Source::Truth => Self::Mocap(Mocap::new(cam, scene)),
            vision::Source::Vision => Self::Camera(Box::new(
                vision::InProcessCamera::new(estimator, cam, course, scene)
                    .map_err(anyhow::Error::msg)?,
            )),
        })
    }

    /// ψ of state `state_seq` at `t_sim` with the head truly at `head` (W_T_H).
    pub fn capture(
        &mut self,
        head: &nalgebra::Isometry3<f64>,
        state_seq: u64,
        t_sim: f64,
    ) -> common::msg::HeadPose {
        match self {
            Self::Mocap(m) => m.psi(head, state_seq, t_sim),
            Self::Camera(c) => c.capture(head, state_seq, t_sim),
        }
    }

    /// Whether ψ comes from images (its errors are worth reporting).
    pub fn is_camera(&self) -> bool {
        matches!(self, Self::Camera(_))
    }
}
