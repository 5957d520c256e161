//! Control laws for the humanoid: the paper's Visual Lifting Approach (Eqs. (6)–(18)),
//! τ = τh + τt + τw, the gait terms added to it, and the posture hold — each a pure law from
//! what the robot senses ([`Observation`]) to joint torques (no IPC, no clock, no simulator),
//! behind the interface ([`ControlLaw`]) that the controller process, the in-process runner
//! and the plant's fallback share.

pub mod balance;
pub mod gait;
pub mod handover;
pub mod posture;
pub mod psi_gate;
pub mod vla;
pub mod wire;

use common::{ContactPhase, Scene, Side, N_JOINTS};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

pub use balance::{Balance, BalanceConfig};
pub use gait::{Gait, GaitConfig};
pub use handover::Handover;
pub use psi_gate::{PsiGate, PsiStats};
pub use vla::{Terms, Vla, VlaConfig};

/// ψ(t): the pose of the target frame Σ_R seen from the head frame Σ_H (the head frame: x
/// forward, y left, z up, at the head reference point).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Psi {
    /// Target origin in the head frame, m.
    pub position: [f64; 3],
    /// Target orientation in the head frame, unit quaternion (w, x, y, z).
    pub orientation: [f64; 4],
}

impl Psi {
    /// ψ from a true head pose in the world (what a perfect camera would measure).
    pub fn from_head_pose(
        head_position: &Vector3<f64>,
        head_rotation: &Matrix3<f64>,
        scene: &Scene,
    ) -> Self {
        let head = pose(head_position, head_rotation);
        Self::from_isometry(&(head.inverse() * scene.target_pose()))
    }

    /// As an isometry H_T_R.
    pub fn to_isometry(&self) -> Isometry3<f64> {
        common::msg::pose_from_wire(self.position, self.orientation)
    }

    /// From an isometry H_T_R.
    pub fn from_isometry(t: &Isometry3<f64>) -> Self {
        let (position, orientation) = common::msg::pose_to_wire(t);
        Self {
            position,
            orientation,
        }
    }
}

fn pose(p: &Vector3<f64>, r: &Matrix3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(*p),
        UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(*r)),
    )
}

/// What a controller sees each control period. Angles in rad, rates in rad/s, time in s
/// since the start of the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Simulation time t, s.
    pub t: f64,
    /// Time of the last support switch t2 of Eqs. (8)–(16), s.
    pub t_switch: f64,
    /// Which foot supports (is link 1).
    pub support: Side,
    /// Support switches so far (0 during the first step).
    pub switches: u32,
    /// Joint angles q1..q17 (paper numbering, index 0 = joint 1), rad.
    pub q: [f64; N_JOINTS],
    /// Joint rates, rad/s.
    pub qd: [f64; N_JOINTS],
    /// Contact phase of the free foot (link 7).
    pub free_foot: ContactPhase,
    /// Contact phase of the support foot (link 1): `Swing` when the foot the plant roots the
    /// body at is off the floor (it may land on its toe and rebound while the other foot
    /// carries the robot).
    pub support_foot: ContactPhase,
    /// ψ(t) from the newest ψ message if that is valid; `None` when the newest is invalid
    /// or none has arrived (the law then falls back, see [`psi_gate`]).
    pub psi: Option<Psi>,
    /// Simulation time at which `psi` was captured, s (meaningless when `psi` is `None`).
    pub psi_captured: f64,
}

/// What a law tells its host about itself, for the host's logs and reports. Every part is
/// optional: a law that tells nothing keeps the default, and the host logs what it is told.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Telemetry {
    /// The last torque split into its terms, N·m (logged every period as
    /// `/controller/terms`, a [`common::terms::TermsRecord`]).
    pub terms: Option<Terms>,
    /// How ψ was used so far (the host reports it at the end of a run).
    pub psi_stats: Option<PsiStats>,
    /// ψ (H_T_R, m) as the law used it in the last period, after its gate (carried forward,
    /// blended); `None` when the head term did not use one. The evaluation side compares it
    /// with the truth.
    pub psi_used: Option<Isometry3<f64>>,
}

/// A control law: an observation in, 17 joint torques (N·m, τ1 = 0) out. Pure: no IPC, no clock.
pub trait ControlLaw {
    /// Torques for this period.
    fn torque(&mut self, obs: &Observation) -> [f64; N_JOINTS];

    /// What the law tells its host about the last period (default: nothing).
    fn telemetry(&self) -> Telemetry {
        Telemetry::default()
    }
}
