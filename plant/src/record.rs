//! The plant's run log, `run.mcap` ([`logbook`]): what the plant published and received and what
//! only the simulator knows, every period, for export (`biped export`), replay (`biped
//! replay`), Foxglove and PlotJuggler. The plant process and the in-process runner write the
//! same channels through [`Recorder`].
//!
//! | topic | content | rate |
//! |---|---|---|
//! | `/plant/state` | `PlantState`, as published | every period |
//! | `/controller/torque` | `TorqueCmd`, each command received | every period |
//! | `/plant/sim` | [`SimRecord`]: what only the simulator knows (base, applied torque, head, contact forces); with the state of the same seq, a [`LogRecord`] (→ `log.csv`, [`log_records`]) | every `run.log_every` periods |
//! | `/vision/psi` | `HeadPose`, each ψ (camera or motion capture) | the camera rate |
//! | `/eval/truth` | [`Truth`] at each frame's state (replay re-renders frames from it) | the camera rate |
//! | `/events` | `foxglove.Log`: support switches, fallbacks, rejections, the end | as they happen |
//! | `/tf` | `foxglove.FrameTransforms`, world → every link (the URDF's names) | `run.frame_rate` |

use std::path::Path;

use common::msg::{HeadPose, PlantState, TorqueCmd};
use common::Side;
use logbook::{Level, LogError, Logbook, LogbookSpec, RawTopic};
use model::{Data, Humanoid};
use nalgebra::{Rotation3, UnitQuaternion};

use crate::eval::Truth;
use crate::wire::{LogRecord, SimRecord};
use sim::Plant;

/// The metadata key of the run's whole config, as TOML (what `biped replay` rebuilds the
/// sensors from).
pub const CONFIG_KEY: &str = "config.toml";

/// Raw topic indices of `run.mcap`.
pub mod topic {
    /// `/plant/state`.
    pub const STATE: usize = 0;
    /// `/controller/torque`.
    pub const TORQUE: usize = 1;
    /// `/plant/sim`.
    pub const SIM: usize = 2;
    /// `/vision/psi`.
    pub const PSI: usize = 3;
    /// `/eval/truth`.
    pub const TRUTH: usize = 4;
    /// The names, by index.
    pub const NAMES: [&str; 5] = [
        "/plant/state",
        "/controller/torque",
        "/plant/sim",
        "/vision/psi",
        "/eval/truth",
    ];
}

/// The plant's per-period records of a `run.mcap`, in order: each `/plant/sim` record joined
/// with the `/plant/state` of its `seq` ([`LogRecord::join`]); a record whose state is not in
/// the file (cut short by a kill between the two) is left out.
pub fn log_records(rec: &logbook::Recording) -> Vec<LogRecord> {
    let states: std::collections::HashMap<u64, PlantState> = rec
        .messages::<PlantState>(topic::NAMES[topic::STATE])
        .map(|s| (s.seq, s))
        .collect();
    rec.messages::<SimRecord>(topic::NAMES[topic::SIM])
        .filter_map(|r| states.get(&r.seq).map(|s| LogRecord::join(s, &r)))
        .collect()
}

/// For each rooting, the floating model's link indices in the model file's link order (the
/// right-rooted tree's, whose names the URDF and `/tf` use).
pub fn link_orders(humanoid: &Humanoid) -> [Vec<usize>; 2] {
    let names = link_names(humanoid);
    [Side::Right, Side::Left].map(|s| {
        let m = humanoid.floating(s);
        names.iter().map(|n| m.link_index(n).unwrap_or(0)).collect()
    })
}

/// The model file's link names, in its order.
pub fn link_names(humanoid: &Humanoid) -> Vec<String> {
    humanoid
        .fixed(Side::Right)
        .links
        .iter()
        .map(|l| l.name.clone())
        .collect()
}

/// The world pose `[x, y, z, qw, qx, qy, qz]` (m; unit quaternion, link frame → world) of
/// every link of `data` (kinematics filled in), in `order` (one of [`link_orders`]): what
/// `/tf` carries, link by link.
pub fn world_poses(data: &Data, order: &[usize]) -> Vec<[f64; 7]> {
    order
        .iter()
        .map(|&i| {
            let p = data.world_pos[i];
            let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                data.world_rot[i],
            ));
            [p.x, p.y, p.z, q.w, q.i, q.j, q.k]
        })
        .collect()
}

/// The links' world poses of a published state, for a process that sees only the wire: the
/// joint angles of a [`PlantState`] and the floating base of its [`Truth`] through the same
/// forward kinematics the plant runs.
#[derive(Debug, Clone)]
pub struct StatePoses {
    humanoid: Humanoid,
    orders: [Vec<usize>; 2],
    data: [Data; 2],
    q: Vec<f64>,
}

impl StatePoses {
    /// For `humanoid` (the plant's model).
    pub fn new(humanoid: Humanoid) -> Self {
        let data = [Side::Right, Side::Left].map(|s| Data::new(humanoid.floating(s)));
        Self {
            orders: link_orders(&humanoid),
            q: vec![0.0; 2 + common::N_JOINTS],
            humanoid,
            data,
        }
    }

    /// The world poses ([`world_poses`], model file order) with `support` the supporting foot,
    /// `base` the world `[x, z]` of joint 1's origin (m, [`Truth::base`]) and `q` the joint
    /// angles q1..q17 (rad, [`PlantState::q`]).
    pub fn poses(
        &mut self,
        support: Side,
        base: [f64; 2],
        q: &[f64; common::N_JOINTS],
    ) -> Result<Vec<[f64; 7]>, model::DynamicsError> {
        self.q[..2].copy_from_slice(&base);
        self.q[2..].copy_from_slice(q);
        let s = support.index();
        model::forward_kinematics(self.humanoid.floating(support), &mut self.data[s], &self.q)?;
        Ok(world_poses(&self.data[s], &self.orders[s]))
    }
}

/// The most messages a period logs: its state, the torque received, its `/plant/sim`, and at
/// a frame the truth and a ψ.
const MESSAGES_PER_PERIOD: usize = 5;

/// How many periods of logging the writer may fall behind by ([`logbook::LogbookSpec::queue`]):
/// 1 s at `plant.dt` = 1 ms, 3.4 MB queued.
const QUEUE_PERIODS: usize = 1000;

/// Writes `run.mcap`.
#[derive(Debug)]
pub struct Recorder {
    book: Logbook,
    orders: [Vec<usize>; 2],
    frame_every: f64,
    next_frame: std::cell::Cell<f64>,
}

impl Recorder {
    /// Creates `path` for `plant`, with poses `frame_rate` times per simulated second and the
    /// run's `metadata`; `name` is the process writing it (as its stderr lines begin).
    pub fn create(
        name: &str,
        path: &Path,
        plant: &Plant,
        frame_rate: f64,
        metadata: std::collections::BTreeMap<String, String>,
    ) -> Result<Self, LogError> {
        let h = plant.humanoid();
        let spec = LogbookSpec {
            raw: vec![
                RawTopic::of::<PlantState>(topic::NAMES[topic::STATE]),
                RawTopic::of::<TorqueCmd>(topic::NAMES[topic::TORQUE]),
                RawTopic::of::<SimRecord>(topic::NAMES[topic::SIM]),
                RawTopic::of::<HeadPose>(topic::NAMES[topic::PSI]),
                RawTopic::of::<Truth>(topic::NAMES[topic::TRUTH]),
            ],
            links: link_names(h),
            urdf: Some(model::DEFAULT_URDF.to_owned()),
            metadata,
            queue: QUEUE_PERIODS * MESSAGES_PER_PERIOD,
            name: name.to_owned(),
        };
        Ok(Self {
            book: Logbook::create(path, spec)?,
            orders: link_orders(h),
            frame_every: 1.0 / frame_rate.max(1e-3),
            next_frame: std::cell::Cell::new(0.0),
        })
    }

    /// A recorder that writes nothing (`run.log = false`, `plant run --no-log`).
    pub fn off(plant: &Plant) -> Self {
        Self {
            book: Logbook::off(),
            orders: link_orders(plant.humanoid()),
            frame_every: f64::INFINITY,
            next_frame: std::cell::Cell::new(f64::INFINITY),
        }
    }

    /// Whether it writes a file (not [`off`](Self::off)).
    pub fn is_on(&self) -> bool {
        self.book.is_on()
    }

    /// The plant runs in real time from now on ([`logbook::Logbook::realtime`]); what the
    /// writer got.
    pub fn realtime(&self) -> String {
        self.book.realtime()
    }

    /// A published state.
    pub fn state(&self, m: &PlantState) -> Result<(), LogError> {
        self.book
            .message(topic::STATE, logbook::time_ns(m.t_sim), m)
    }

    /// A received command, logged at the time of the state it answers (`t` s).
    pub fn torque(&self, t: f64, m: &TorqueCmd) -> Result<(), LogError> {
        self.book.message(topic::TORQUE, logbook::time_ns(t), m)
    }

    /// The simulator's part of the period that starts at state `state` (whose time it is
    /// logged at).
    pub fn period(&self, state: &PlantState, r: &SimRecord) -> Result<(), LogError> {
        self.book
            .message(topic::SIM, logbook::time_ns(state.t_sim), r)
    }

    /// A ψ, at its capture time.
    pub fn psi(&self, m: &HeadPose) -> Result<(), LogError> {
        self.book
            .message(topic::PSI, logbook::time_ns(m.t_sim_capture), m)
    }

    /// The truth at a frame's state.
    pub fn truth(&self, m: &Truth) -> Result<(), LogError> {
        self.book
            .message(topic::TRUTH, logbook::time_ns(m.t_sim), m)
    }

    /// An event at `t` s.
    pub fn event(&self, t: f64, level: Level, text: impl Into<String>) {
        self.book.event(logbook::time_ns(t), level, text);
    }

    /// The links' world poses of `plant`, if a frame is due.
    pub fn poses(&self, plant: &Plant) {
        let t = plant.state.t;
        if !self.book.is_on() || t + 1e-9 < self.next_frame.get() {
            return;
        }
        self.next_frame
            .set(self.next_frame.get() + self.frame_every);
        let order = &self.orders[plant.state.support.index()];
        self.book
            .poses(logbook::time_ns(t), world_poses(plant.data(), order));
    }

    /// Closes the file.
    pub fn finish(self) -> Result<logbook::LogStats, LogError> {
        self.book.finish()
    }
}

/// The log as a probe of the simulation loop ([`sim::Probe`]): each `every`-th period's
/// [`SimRecord`], the links' poses at the frame rate, and an event at every support switch, fall
/// and failure. The messages a run sends (states, torques, ψ, truth) are logged by whoever
/// sends them, on the same [`Recorder`].
pub struct LogProbe<'a> {
    log: &'a Recorder,
    every: u64,
}

impl<'a> LogProbe<'a> {
    /// Logs into `log`, a period record every `every` periods (`run.log_every`).
    pub fn new(log: &'a Recorder, every: u32) -> Self {
        Self {
            log,
            every: u64::from(every.max(1)),
        }
    }
}

impl sim::Probe for LogProbe<'_> {
    fn period(
        &mut self,
        plant: &Plant,
        k: u64,
        state: &PlantState,
        drive: &sim::Drive,
    ) -> anyhow::Result<()> {
        if self.log.is_on() && k.is_multiple_of(self.every) {
            let r = SimRecord::capture(plant, k, &drive.tau, drive.fallback);
            self.log.period(state, &r)?;
        }
        Ok(())
    }

    fn stepped(&mut self, plant: &Plant, _: u64, _: &sim::StepInfo) -> anyhow::Result<()> {
        self.log.poses(plant);
        Ok(())
    }

    fn switched(&mut self, plant: &Plant, _: u64, info: &sim::StepInfo) -> anyhow::Result<()> {
        self.log.event(
            plant.state.t,
            Level::Info,
            format!(
                "support switch to the {} foot, step {:.3} m",
                plant.state.support.name(),
                info.step_length
            ),
        );
        Ok(())
    }

    fn fell(&mut self, plant: &Plant, _: u64, fall: &sim::Fall) -> anyhow::Result<()> {
        self.log.event(
            plant.state.t,
            Level::Error,
            format!("the robot fell: {fall}"),
        );
        Ok(())
    }

    fn failed(&mut self, plant: &Plant, _: u64, e: &sim::SimError) -> anyhow::Result<()> {
        self.log.event(
            plant.state.t,
            Level::Error,
            format!("simulation stopped: {e}"),
        );
        Ok(())
    }
}
