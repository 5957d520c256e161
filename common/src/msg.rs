//! The wire contract: the only types that cross a process boundary (DESIGN.md §6).
//!
//! Every type here is `#[repr(C)]`, holds only fixed arrays, integers and floats (no
//! pointers, no `bool`, no Rust enums: a byte read from shared memory written by another
//! program must never be undefined behaviour), and derives iceoryx2's `ZeroCopySend`
//! with a stable `#[type_name]`. iceoryx2 refuses to connect two ports whose type name,
//! size or alignment differ (`IncompatibleTypes`), so the type name **and** the field
//! order below are the contract: a peer in another language declares the same fields
//! in the same order (as a C struct / `ctypes.Structure`) and the same type name.
//! Padding is explicit (`_reserved` fields, always zero) so that the layout has no
//! implicit holes and a size assertion per type catches any accidental change.
//!
//! # Conventions
//!
//! - Joint arrays are `[f64; 17]` in the paper's numbering: joint `i` at index `i - 1`
//!   (see [`crate::joints`]); angles in rad, rates in rad/s, torques in N·m, pitch
//!   positive counter-clockwise seen with the robot walking to the right (about −y).
//! - World frame: x forward, y left, z up, origin on the floor at the start position.
//! - Quaternions are unit, ordered `[w, x, y, z]`.
//! - `stamp_*_ns` fields are `CLOCK_MONOTONIC` in ns ([`crate::ipc::monotonic_ns`]): one
//!   clock for the whole machine, so stamps from different processes are comparable.
//! - `seq` fields count from 0 per publisher run; `u64::MAX` means "none".
//! - Simulation time `t_sim` is seconds since the plant started (simulated, not wall).

use iceoryx2::prelude::ZeroCopySend;

use crate::joints::{joint_name, Side, N_JOINTS, SUPPORT_PIVOT};

/// `seq` value meaning "no message" (e.g. no torque was applied: fallback).
pub const NO_SEQ: u64 = u64::MAX;

pub use crate::contact::ContactPhase;

/// A byte that is not a valid enum code on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("invalid {what} code {value} on the wire")]
pub struct InvalidCode {
    /// Which field was being decoded.
    pub what: &'static str,
    /// The rejected byte.
    pub value: u8,
}

/// Bits of [`PlantState::flags`].
pub mod state_flags {
    /// The robot has fallen (trunk or head below the plant's threshold); the run is over.
    pub const FALLEN: u32 = 1 << 0;
    /// The integrator diverged (non-finite state or excessive penetration); state unusable.
    pub const DIVERGED: u32 = 1 << 1;
    /// No valid torque arrived in time: the plant applied its safe fallback this step.
    pub const FALLBACK_ACTIVE: u32 = 1 << 2;
    /// The last received torque was rejected (non-finite or `tau[0] != 0`) and not applied.
    pub const TORQUE_REJECTED: u32 = 1 << 3;
    /// The applied torque was clamped to the joint torque limits.
    pub const TORQUE_CLAMPED: u32 = 1 << 4;
    /// The plant runs in lockstep mode (waits for the torque answering each state).
    pub const LOCKSTEP: u32 = 1 << 5;
    /// The plant is shutting down; this is its last state.
    pub const SHUTDOWN: u32 = 1 << 31;
}

/// Bits of [`TorqueCmd::flags`].
pub mod torque_flags {
    /// The torque comes from a posture-holding fallback controller, not the walking law.
    pub const POSTURE_HOLD: u32 = 1 << 0;
    /// Some entries were saturated by the controller itself.
    pub const SATURATED: u32 = 1 << 1;
    /// The controller is shutting down; this is its last command.
    pub const SHUTDOWN: u32 = 1 << 31;
}

/// The plant's state after one integration step: plant → controller, vision.
///
/// Service `{domain}/plant/state`, type name `biped::PlantState`, 424 bytes.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("biped::PlantState")]
pub struct PlantState {
    /// Sequence number of this state, counting from 0 at plant start (one per step).
    pub seq: u64,
    /// Simulation time of this state, s since the plant started.
    pub t_sim: f64,
    /// When this sample was published, `CLOCK_MONOTONIC` ns.
    pub stamp_publish_ns: u64,
    /// Joint angles q1..q17, rad, paper numbering (index `i - 1`), support chain from
    /// the supporting foot (q1 = support foot pitch about its contact edge).
    pub q: [f64; N_JOINTS],
    /// Joint rates q̇1..q̇17, rad/s, same order as [`PlantState::q`].
    pub qd: [f64; N_JOINTS],
    /// World position `[x, z]` of joint 1's origin (the supporting foot's contact
    /// point), m. Joint 1 slides along x while the support foot slips.
    pub base: [f64; 2],
    /// World velocity `[ẋ, ż]` of joint 1's origin, m/s.
    pub base_vel: [f64; 2],
    /// Simulation time of the last support switch (t2 of Eqs. (8)–(16)), s.
    pub t_switch: f64,
    /// True head position in the world frame, m (link 17's frame origin).
    pub head_position: [f64; 3],
    /// True head orientation in the world frame, unit quaternion `[w, x, y, z]`
    /// rotating head-frame vectors into world-frame vectors.
    pub head_orientation: [f64; 4],
    /// [`TorqueCmd::seq`] of the command applied during the step that
    /// produced this state, or [`NO_SEQ`] if the fallback was applied.
    pub torque_seq_applied: u64,
    /// When that torque was taken for integration, `CLOCK_MONOTONIC` ns (0 if none).
    pub stamp_torque_applied_ns: u64,
    /// Completed steps (support switches) since start.
    pub steps: u32,
    /// Status bits, see [`state_flags`].
    pub flags: u32,
    /// Which physical foot supports: 0 right, 1 left. Decode with
    /// [`PlantState::support_side`].
    pub support: u8,
    /// Contact phase of the physical feet `[right, left]`, [`ContactPhase`] codes.
    pub contact_phase: [u8; 2],
    /// Always zero; keeps the layout free of implicit padding.
    pub _reserved: [u8; 5],
}

/// Why a [`TorqueCmd`] must not be integrated.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum TorqueError {
    /// An entry is NaN or ±Inf.
    #[error("non-finite torque {value} N·m on joint{joint}")]
    NonFinite {
        /// 1-based paper joint number.
        joint: usize,
        /// The offending value.
        value: f64,
    },
    /// `tau[0]` (joint 1, the unactuated support-foot pivot) is not exactly 0.
    #[error("joint1 is unactuated but the command asks for {value} N·m")]
    PassiveJointActuated {
        /// The offending value.
        value: f64,
    },
}

/// Joint torques answering one [`PlantState`]: controller → plant.
///
/// Service `{domain}/controller/torque`, type name `biped::TorqueCmd`, 184 bytes.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("biped::TorqueCmd")]
pub struct TorqueCmd {
    /// Sequence number of this command, counting from 0 at controller start.
    pub seq: u64,
    /// [`PlantState::seq`] of the state this command answers (lockstep matches on it).
    pub state_seq: u64,
    /// When the controller received that state, `CLOCK_MONOTONIC` ns.
    pub stamp_state_received_ns: u64,
    /// When this command was published, `CLOCK_MONOTONIC` ns.
    pub stamp_publish_ns: u64,
    /// Time the control law took for this command, ns (wall, monotonic clock).
    pub compute_ns: u64,
    /// Joint torques τ1..τ17, N·m, paper numbering; `tau[0]` must be exactly 0 (joint 1
    /// is unactuated). Sign: positive drives the joint angle positive.
    pub tau: [f64; N_JOINTS],
    /// Identifies the controller instance (e.g. its pid), so the plant can tell a
    /// replacement controller from the previous one.
    pub controller_id: u32,
    /// Status bits, see [`torque_flags`].
    pub flags: u32,
}

impl TorqueCmd {
    /// Checks that every entry is finite and `tau[0] == 0`. Torque *limits* are the
    /// plant's business (they live in the model), not the wire's.
    pub fn validate(&self) -> Result<(), TorqueError> {
        if let Some((i, &value)) = self.tau.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(TorqueError::NonFinite {
                joint: i + 1,
                value,
            });
        }
        let pivot = self.tau[SUPPORT_PIVOT];
        if pivot != 0.0 {
            return Err(TorqueError::PassiveJointActuated { value: pivot });
        }
        Ok(())
    }
}

impl TorqueError {
    /// The paper joint name (`joint1` .. `joint17`) the error is about.
    pub fn joint_name(&self) -> String {
        match self {
            TorqueError::NonFinite { joint, .. } => joint_name(joint - 1),
            TorqueError::PassiveJointActuated { .. } => joint_name(SUPPORT_PIVOT),
        }
    }
}

/// Why a [`HeadPoseMsg`] is not valid ([`HeadPoseMsg::invalid_reason`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum InvalidReason {
    /// The message is valid.
    #[default]
    None = 0,
    /// No frame has been captured yet (vision still starting).
    NotYetCaptured = 1,
    /// The target is not (sufficiently) in the camera's field of view.
    TargetNotVisible = 2,
    /// The estimator did not converge (fitness below its acceptance threshold).
    NotConverged = 3,
    /// The estimate jumped implausibly far from the previous one.
    Implausible = 4,
    /// The target is in the field of view, but too little of it can be seen (something
    /// stands in front of it).
    Occluded = 5,
}

impl TryFrom<u8> for InvalidReason {
    type Error = InvalidCode;
    fn try_from(value: u8) -> Result<Self, Self::Error> {
        Ok(match value {
            0 => Self::None,
            1 => Self::NotYetCaptured,
            2 => Self::TargetNotVisible,
            3 => Self::NotConverged,
            4 => Self::Implausible,
            5 => Self::Occluded,
            _ => {
                return Err(InvalidCode {
                    what: "invalid reason",
                    value,
                })
            }
        })
    }
}

/// Where a ψ comes from ([`HeadPoseMsg::source`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum PoseSource {
    /// Copied from the plant's true head pose (no rendering): `--source truth`.
    #[default]
    Truth = 0,
    /// Estimated from the rendered image by model-based matching.
    Vision = 1,
}

impl TryFrom<u8> for PoseSource {
    type Error = InvalidCode;
    fn try_from(value: u8) -> Result<Self, Self::Error> {
        match value {
            0 => Ok(Self::Truth),
            1 => Ok(Self::Vision),
            _ => Err(InvalidCode {
                what: "pose source",
                value,
            }),
        }
    }
}

/// The head pose ψ with respect to the target: vision → controller.
///
/// Frames: the *target frame* is the static target object's body frame (fixed in the
/// world; its placement is part of the vision config). The *head frame* is link 17's
/// frame. ψ is the head's pose expressed in the target frame.
///
/// Service `{domain}/vision/psi`, type name `biped::HeadPoseMsg`, 160 bytes.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("biped::HeadPoseMsg")]
pub struct HeadPoseMsg {
    /// Sequence number of this estimate, counting from 0 at vision start.
    pub seq: u64,
    /// [`PlantState::seq`] of the state whose true head pose was rendered (captured).
    pub state_seq: u64,
    /// When the frame was captured (the state received), `CLOCK_MONOTONIC` ns.
    pub stamp_capture_ns: u64,
    /// When this estimate was published, `CLOCK_MONOTONIC` ns.
    pub stamp_publish_ns: u64,
    /// Simulation time of the captured state, s since plant start.
    pub t_sim_capture: f64,
    /// Estimated head position in the target frame, m.
    pub position: [f64; 3],
    /// Estimated head orientation, unit quaternion `[w, x, y, z]` rotating head-frame
    /// vectors into target-frame vectors.
    pub orientation: [f64; 4],
    /// Ground truth of [`HeadPoseMsg::position`] at capture, same frame, m.
    /// **Evaluation only: the controller must never read it** (it would bypass vision).
    pub truth_position: [f64; 3],
    /// Ground truth of [`HeadPoseMsg::orientation`] at capture, `[w, x, y, z]`.
    /// **Evaluation only: the controller must never read it.**
    pub truth_orientation: [f64; 4],
    /// Estimator confidence in `[0, 1]` (best fitness, normalised); 1 for the truth source.
    pub quality: f32,
    /// 1 if the estimate may be used, 0 if not (then see `invalid_reason`).
    pub valid: u8,
    /// [`InvalidReason`] code; 0 when valid.
    pub invalid_reason: u8,
    /// [`PoseSource`] code: 0 truth, 1 vision.
    pub source: u8,
    /// Always zero; keeps the layout free of implicit padding.
    pub _reserved: [u8; 1],
}

impl PlantState {
    /// The supporting foot, decoded from [`PlantState::support`].
    pub fn support_side(&self) -> Result<Side, InvalidCode> {
        match self.support {
            0 => Ok(Side::Right),
            1 => Ok(Side::Left),
            value => Err(InvalidCode {
                what: "support side",
                value,
            }),
        }
    }

    /// Contact phases `[right, left]`, decoded.
    pub fn contact_phases(&self) -> Result<[ContactPhase; 2], InvalidCode> {
        Ok([
            ContactPhase::try_from(self.contact_phase[0])?,
            ContactPhase::try_from(self.contact_phase[1])?,
        ])
    }

    /// Wire code of a support side (0 right, 1 left).
    pub fn support_code(side: Side) -> u8 {
        match side {
            Side::Right => 0,
            Side::Left => 1,
        }
    }
}

impl HeadPoseMsg {
    /// The reason the estimate is invalid, or `None` if it is valid.
    pub fn invalid(&self) -> Result<Option<InvalidReason>, InvalidCode> {
        if self.valid != 0 {
            return Ok(None);
        }
        InvalidReason::try_from(self.invalid_reason).map(Some)
    }
}

// The layout is the contract: a change here must be deliberate (and the Python peer updated).
const _: () = assert!(core::mem::size_of::<PlantState>() == 424);
const _: () = assert!(core::mem::align_of::<PlantState>() == 8);
const _: () = assert!(core::mem::size_of::<TorqueCmd>() == 184);
const _: () = assert!(core::mem::align_of::<TorqueCmd>() == 8);
const _: () = assert!(core::mem::size_of::<HeadPoseMsg>() == 160);
const _: () = assert!(core::mem::align_of::<HeadPoseMsg>() == 8);

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::offset_of;

    #[test]
    fn type_names_are_stable() {
        // SAFETY: `type_name` is unsafe only because implementors promise uniqueness.
        unsafe {
            assert_eq!(PlantState::type_name(), "biped::PlantState");
            assert_eq!(TorqueCmd::type_name(), "biped::TorqueCmd");
            assert_eq!(HeadPoseMsg::type_name(), "biped::HeadPoseMsg");
        }
    }

    #[test]
    fn layouts_have_no_implicit_padding() {
        // Sum of field sizes equals the struct size: no hidden holes for a C peer to miss.
        assert_eq!(offset_of!(PlantState, _reserved) + 5, 424);
        assert_eq!(offset_of!(PlantState, steps), 408);
        assert_eq!(offset_of!(TorqueCmd, controller_id), 176);
        assert_eq!(offset_of!(HeadPoseMsg, quality), 152);
        assert_eq!(offset_of!(HeadPoseMsg, _reserved) + 1, 160);
    }

    #[test]
    fn torque_validation_names_the_joint() {
        let mut cmd = TorqueCmd::default();
        assert_eq!(cmd.validate(), Ok(()));
        cmd.tau[4] = f64::NAN;
        let err = cmd.validate().expect_err("NaN");
        assert!(matches!(err, TorqueError::NonFinite { joint: 5, .. }));
        assert_eq!(err.joint_name(), "joint5");
        assert!(err.to_string().contains("joint5"), "{err}");
        cmd.tau[4] = 0.0;
        cmd.tau[16] = f64::NEG_INFINITY;
        assert!(matches!(
            cmd.validate(),
            Err(TorqueError::NonFinite { joint: 17, .. })
        ));
        cmd.tau[16] = 1.0;
        cmd.tau[0] = 0.5;
        let err = cmd.validate().expect_err("tau1");
        assert_eq!(err, TorqueError::PassiveJointActuated { value: 0.5 });
        assert!(err.to_string().contains("joint1"));
    }

    #[test]
    fn enum_codes_round_trip() {
        for p in [
            ContactPhase::Swing,
            ContactPhase::Flat,
            ContactPhase::Toe,
            ContactPhase::Heel,
            ContactPhase::Slipping,
        ] {
            assert_eq!(ContactPhase::try_from(p as u8), Ok(p));
        }
        assert!(ContactPhase::try_from(5).is_err());
        assert_eq!(InvalidReason::try_from(3), Ok(InvalidReason::NotConverged));
        assert!(InvalidReason::try_from(9).is_err());
        assert_eq!(PoseSource::try_from(1), Ok(PoseSource::Vision));
        assert!(PoseSource::try_from(2).is_err());

        let mut s = PlantState {
            support: 1,
            contact_phase: [2, 1],
            ..Default::default()
        };
        assert_eq!(s.support_side(), Ok(Side::Left));
        assert_eq!(
            s.contact_phases(),
            Ok([ContactPhase::Toe, ContactPhase::Flat])
        );
        s.support = 2;
        assert!(s.support_side().is_err());
        assert_eq!(PlantState::support_code(Side::Right), 0);

        let mut psi = HeadPoseMsg::default();
        assert_eq!(psi.invalid(), Ok(Some(InvalidReason::None)));
        psi.valid = 1;
        assert_eq!(psi.invalid(), Ok(None));
    }
}
