//! The wire contract: the only types that cross a process boundary, in one place.
//!
//! Every type here is `#[repr(C)]`, holds only fixed arrays, integers and floats (no
//! pointers, no `bool`, no Rust enums: a byte read from shared memory written by another
//! program must never be undefined behaviour), and, with this crate's feature `iceoryx2`,
//! implements iceoryx2's `ZeroCopySend` under its versioned type name
//! `biped::v{WIRE_VERSION}::{Name}` ([`crate::contract::Described::TYPE_NAME`], with or
//! without the feature, the name the logs record). iceoryx2 refuses to connect two ports
//! whose type name, size or alignment differ (`IncompatibleTypes`), so the type name
//! **and** the field order below are the contract. Each type is declared
//! with [`wire_message!`](crate::wire_message), which also records its layout for
//! [`crate::contract`] (the machine-readable description other languages' mirrors are
//! made from) and puts it on its topic of the table [`crate::contract::Topic`]. Padding is explicit (`_reserved` fields, always zero).
//!
//! # What a robot senses, and what only the simulator knows
//!
//! [`PlantState`] carries only what a real robot's own sensors give: joint encoders
//! (q2..q17 and their rates), the support foot's pitch q1 and its rate (an IMU on the
//! foot), the contact phase of each foot (foot switches) and what follows from them (which
//! foot supports, when it last switched, how many steps). The camera image travels on its
//! own stream ([`FrameHeader`] + pixels). The true head pose, the floating base and the
//! like travel on the evaluation service only (`plant::eval::Truth`, a type of the plant
//! crate, which the controller and vision crates do not depend on).
//!
//! # Conventions
//!
//! - Joint arrays are `[f64; 17]` in the paper's numbering: joint `i` at index `i - 1`
//!   (see [`crate::joints`]); angles in rad, rates in rad/s, torques in N·m, pitch
//!   positive counter-clockwise seen with the robot walking to the right (about −y).
//! - World frame: x forward, y left, z up, origin on the floor at the start position.
//! - Quaternions are unit, ordered `[w, x, y, z]`.
//! - `stamp_*_ns` fields are `CLOCK_MONOTONIC` in ns (`ipc::monotonic_ns`): one
//!   clock for the whole machine, so stamps from different processes are comparable. The
//!   publish stamp is the sender's to fill, just before sending (`ipc::Publisher`
//!   does it).
//! - `seq` fields count from 0 per publisher run; `u64::MAX` ([`NO_SEQ`]) means "none".
//! - Simulation time `t_sim` is seconds since the plant started (simulated, not wall).

pub use crate::contract::WIRE_VERSION;
use crate::contract::{clean_doc, spec, Constant, MessageSpec};
use crate::joints::{joint_name, Side, N_JOINTS, SUPPORT_PIVOT};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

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

/// Declares a module of named `u32` contract constants and their table `ALL` (name, value,
/// meaning) from one declaration: the doc comment of each constant is its meaning in the
/// contract.
macro_rules! wire_constants {
    (
        $(#[doc = $mdoc:literal])*
        pub mod $module:ident: u32 {
            $( $(#[doc = $doc:literal])* $name:ident = $value:expr; )*
        }
    ) => {
        $(#[doc = $mdoc])*
        pub mod $module {
            $( $(#[doc = $doc])* pub const $name: u32 = $value; )*
            /// Every constant, by name, with its meaning (for the contract).
            pub const ALL: [(&str, u32, &str); [$(stringify!($name)),*].len()] =
                [$( (stringify!($name), $name, concat!($($doc, "\n"),*)) ),*];
        }
    };
}

wire_constants! {
    /// Bits of [`PlantState::flags`].
    pub mod state_flags: u32 {
        /// The robot has fallen (trunk or head below the plant's threshold); the run is over.
        FALLEN = 1 << 0;
        /// The integrator diverged (non-finite state or excessive penetration); state unusable.
        DIVERGED = 1 << 1;
        /// No valid torque arrived in time: the plant applied its fallback in the step that
        /// produced this state.
        FALLBACK_ACTIVE = 1 << 2;
        /// A torque received for the step that produced this state was rejected (non-finite or
        /// `tau[0] != 0`) and not integrated.
        TORQUE_REJECTED = 1 << 3;
        /// The torque applied in that step was clamped to the joint torque limits.
        TORQUE_CLAMPED = 1 << 4;
        /// The plant runs in lockstep mode (waits for the torque answering each state).
        LOCKSTEP = 1 << 5;
        /// A ψ of this state is coming: the plant captures a camera frame (or the motion
        /// capture's ψ) at it — every state at `camera.rate_hz = 0`, else every
        /// 1/(rate·dt)-th. A controller that waits for the ψ of the states it is due for
        /// waits at these.
        PSI_DUE = 1 << 6;
        /// The plant ends its run; this is the run's last state (published after the last
        /// period, not integrated further). Do not answer it: a peer that outlives the run
        /// waits for a state of a new `run_id`, where every `seq` starts again at 0.
        SHUTDOWN = 1 << 31;
    }
}

wire_constants! {
    /// Bits of [`TorqueCmd::flags`].
    pub mod torque_flags: u32 {
        /// The torque comes from a posture-holding or balancing law, not a walking law.
        POSTURE_HOLD = 1 << 0;
        /// Some entries were saturated by the controller itself.
        SATURATED = 1 << 1;
        /// The goodbye: the controller leaves and this is its last command. Send it with
        /// `run_id` and `state_seq` of the last state you answered (the plant takes it in
        /// place of an answer to that state or any later one), your next `seq`, your
        /// `controller_id`; its `tau` is ignored (neither validated nor integrated: send
        /// zeros). The plant applies its fallback from the period the goodbye arrives in,
        /// without waiting out the silence (`plant.fallback_after`), until a controller
        /// answers again.
        SHUTDOWN = 1 << 31;
    }
}

crate::wire_message! {
    /// The robot's sensors after one integration step: plant → controller.
    ///
    /// Service `{domain}/plant/state`. Only what a robot senses itself (module docs).
    #[topic(PlantState)]
    pub struct PlantState {
        /// Identifies the plant run: the plant's start time, `CLOCK_MONOTONIC` ns. A new value
        /// means a new run (the sequence numbers restart); peers that outlive a run reset on
        /// it.
        pub run_id: u64,
        /// Sequence number of this state, counting from 0 at plant start (one per step).
        pub seq: u64,
        /// Simulation time of this state, s since the plant started.
        pub t_sim: f64,
        /// When this sample was published, `CLOCK_MONOTONIC` ns.
        pub stamp_publish_ns: u64,
        /// The control period = integration step, s: the next state comes `dt` later in
        /// simulated time.
        pub dt: f64,
        /// Joint angles q1..q17, rad, paper numbering (index `i - 1`), support chain from the
        /// supporting foot. q1, the support foot's pitch about its contact edge, is the foot
        /// IMU's; q2..q17 are the joint encoders'.
        pub q: [f64; 17],
        /// Joint rates q̇1..q̇17, rad/s, same order and sensors as `q`.
        pub qd: [f64; 17],
        /// Simulation time of the last support switch (t2 of Eqs. (8)–(16)), s; from the
        /// foot switches.
        pub t_switch: f64,
        /// `TorqueCmd::seq` of the controller's command applied during the step that
        /// produced this state (in real time, the newest one received, kept in force for up
        /// to `plant.fallback_after`), or `NO_SEQ` if the plant's fallback drove that step
        /// (then `FALLBACK_ACTIVE` is set too): a controller reads here whether its torque,
        /// and which one, moved the robot. `NO_SEQ` on the first state of a run.
        pub torque_seq_applied: u64,
        /// When the plant took that command for integration, `CLOCK_MONOTONIC` ns; 0 with
        /// `NO_SEQ`.
        pub stamp_torque_applied_ns: u64,
        /// Completed steps (support switches) since start; from the foot switches.
        pub steps: u32,
        /// Status bits, see `state_flags`.
        pub flags: u32,
        /// Which physical foot supports: 0 right, 1 left; from the foot switches.
        pub support: u8,
        /// Contact phase of the physical feet `[right, left]` (foot switches), codes of
        /// `ContactPhase`: 0 swing, 1 flat, 2 toe, 3 heel, 4 slipping.
        pub contact_phase: [u8; 2],
        /// Always zero; keeps the layout free of implicit padding.
        pub _reserved: [u8; 5],
    }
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

crate::wire_message! {
    /// Joint torques answering one `PlantState`: controller → plant.
    ///
    /// Service `{domain}/controller/torque`. After each send, notify
    /// `{domain}/controller/torque/notify`: a lockstep plant sleeps on it.
    #[topic(Torque)]
    pub struct TorqueCmd {
        /// `PlantState::run_id` of the state this command answers.
        pub run_id: u64,
        /// Sequence number of this command, counting from 0 at controller start.
        pub seq: u64,
        /// `PlantState::seq` of the state this command answers (lockstep matches on it).
        pub state_seq: u64,
        /// When the controller received that state, `CLOCK_MONOTONIC` ns.
        pub stamp_state_received_ns: u64,
        /// When this command was published, `CLOCK_MONOTONIC` ns (the sender fills it).
        pub stamp_publish_ns: u64,
        /// Time the control law took for this command, ns (wall, monotonic clock).
        pub compute_ns: u64,
        /// Joint torques τ1..τ17, N·m, paper numbering; `tau[0]` must be exactly 0 (joint 1
        /// is unactuated) and every entry finite, or the command is rejected. Positive drives
        /// the joint angle positive.
        pub tau: [f64; 17],
        /// Identifies the controller instance (e.g. its pid), so the plant can tell a
        /// replacement controller from the previous one.
        pub controller_id: u32,
        /// Status bits, see `torque_flags`.
        pub flags: u32,
    }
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

/// Why a [`HeadPose`] is not valid ([`HeadPose::invalid_reason`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum PsiInvalid {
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

impl PsiInvalid {
    /// Every code, by name (for the contract).
    pub const ALL: [(&str, PsiInvalid); 6] = [
        ("none", PsiInvalid::None),
        ("not_yet_captured", PsiInvalid::NotYetCaptured),
        ("target_not_visible", PsiInvalid::TargetNotVisible),
        ("not_converged", PsiInvalid::NotConverged),
        ("implausible", PsiInvalid::Implausible),
        ("occluded", PsiInvalid::Occluded),
    ];
}

impl TryFrom<u8> for PsiInvalid {
    type Error = InvalidCode;
    fn try_from(value: u8) -> Result<Self, Self::Error> {
        Self::ALL
            .iter()
            .map(|(_, r)| *r)
            .find(|r| *r as u8 == value)
            .ok_or(InvalidCode {
                what: "invalid reason",
                value,
            })
    }
}

/// Where a ψ comes from ([`HeadPose::source`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum PoseSource {
    /// The simulator's motion capture: the true head pose, no camera (`--source truth`).
    #[default]
    Truth = 0,
    /// Estimated from the camera's image by model-based matching.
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

crate::wire_message! {
    /// The head pose ψ with respect to the reference target frame Σ_R: vision (or the
    /// simulator's motion capture) → controller.
    ///
    /// Service `{domain}/vision/psi`. Σ_R is fixed in the world (its placement is the
    /// `[scene]` config); the head frame Σ_H is link 17's. ψ is the head's pose in Σ_R.
    #[topic(HeadPose)]
    pub struct HeadPose {
        /// `PlantState::run_id` of the run whose frame this estimate comes from.
        pub run_id: u64,
        /// Sequence number of this estimate, counting from 0 at vision start.
        pub seq: u64,
        /// `FrameHeader::seq` of the camera frame it was estimated from (`NO_SEQ` for the
        /// motion capture).
        pub frame_seq: u64,
        /// `PlantState::seq` of the state the frame shows (captured).
        pub state_seq: u64,
        /// When that state was published (the exposure), `CLOCK_MONOTONIC` ns.
        pub stamp_capture_ns: u64,
        /// When this estimate was published, `CLOCK_MONOTONIC` ns (the sender fills it).
        pub stamp_publish_ns: u64,
        /// Simulation time of the captured state, s since plant start.
        pub t_sim_capture: f64,
        /// Estimated head position in Σ_R, m.
        pub position: [f64; 3],
        /// Estimated head orientation, unit quaternion `[w, x, y, z]` rotating head-frame
        /// vectors into Σ_R vectors.
        pub orientation: [f64; 4],
        /// Estimator confidence in `[0, 1]` (best fitness, normalised); 1 for the truth.
        pub quality: f32,
        /// 1 if the estimate may be used, 0 if not (then see `invalid_reason`).
        pub valid: u8,
        /// `PsiInvalid` code: 0 valid, 1 not yet captured, 2 target not visible, 3 not
        /// converged, 4 implausible, 5 occluded.
        pub invalid_reason: u8,
        /// `PoseSource` code: 0 truth (motion capture), 1 vision.
        pub source: u8,
        /// Always zero; keeps the layout free of implicit padding.
        pub _reserved: [u8; 1],
    }
}

wire_constants! {
    /// Bits of [`FrameHeader::flags`].
    pub mod frame_flags: u32 {
        /// The plant ends the run: this frame has no pixels and is the run's last.
        SHUTDOWN = 1 << 31;
    }
}

/// Pixel encodings of [`FrameHeader::encoding`].
pub mod encoding {
    /// 8-bit red, green, blue per pixel, rows top to bottom, `stride` bytes per row.
    pub const RGB8: u32 = 1;
    /// Every code, by name, with its meaning (for the contract).
    pub const ALL: [(&str, u32, &str); 1] = [(
        "RGB8",
        RGB8,
        "8-bit red, green, blue per pixel, rows top to bottom, `stride` bytes per row.",
    )];
    /// The name of a code, for messages.
    pub fn name(code: u32) -> String {
        ALL.iter().find(|(_, c, _)| *c == code).map_or_else(
            || format!("unknown encoding {code}"),
            |(n, _, _)| n.to_lowercase(),
        )
    }
}

crate::wire_message! {
    /// The header of one camera frame: plant (the simulated head camera) → vision.
    ///
    /// Service `{domain}/camera/image`: an iceoryx2 byte-slice payload (the pixels,
    /// `stride × height` bytes) with this as its user header. Subscribers read the pixels
    /// in place, zero-copy.
    #[topic(CameraImage)]
    pub struct FrameHeader {
        /// `PlantState::run_id` of the run this frame belongs to.
        pub run_id: u64,
        /// Sequence number of this frame, counting from 0 at plant start.
        pub seq: u64,
        /// `PlantState::seq` of the state the frame shows.
        pub state_seq: u64,
        /// Simulation time of that state (the exposure), s.
        pub t_sim: f64,
        /// When that state was published (the exposure), `CLOCK_MONOTONIC` ns.
        pub stamp_capture_ns: u64,
        /// When the frame was rendered (ready in shared memory), `CLOCK_MONOTONIC` ns.
        pub stamp_rendered_ns: u64,
        /// When the frame was published, `CLOCK_MONOTONIC` ns (the sender fills it).
        pub stamp_publish_ns: u64,
        /// Image width, pixels.
        pub width: u32,
        /// Image height, pixels.
        pub height: u32,
        /// Bytes per row.
        pub stride: u32,
        /// Pixel encoding, `encoding` codes (1 = RGB8).
        pub encoding: u32,
        /// Status bits, see `frame_flags`.
        pub flags: u32,
        /// Always zero; keeps the layout free of implicit padding.
        pub _reserved: [u8; 4],
        /// Pinhole intrinsics: focal lengths fx, fy and principal point cx, cy, pixels. The
        /// camera frame is OpenCV's optical frame (x right, y down, z along the view).
        pub intrinsics: [f64; 4],
        /// The camera's nominal mounting in the head frame Σ_H: the optical centre, m (the
        /// robot's calibration, which may be off by an unknown mount error).
        pub mount_position: [f64; 3],
        /// The nominal mounting's rotation, unit quaternion `[w, x, y, z]` rotating camera
        /// (optical) vectors into head-frame vectors.
        pub mount_orientation: [f64; 4],
    }
}

/// Why a [`PlantState`] must not be used.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum StateError {
    /// A time, angle or rate is NaN or ±Inf.
    #[error("state {seq}: {field} is not finite ({value})")]
    NonFinite {
        /// The state's sequence number.
        seq: u64,
        /// Which field (`q[3]`, `t_sim`, …).
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// The control period is not a positive time.
    #[error("state {seq}: dt = {dt} s is not a positive period")]
    BadPeriod {
        /// The state's sequence number.
        seq: u64,
        /// The value.
        dt: f64,
    },
    /// A code (support side, contact phase) is not one of the contract's.
    #[error("state {seq}: {code}")]
    Code {
        /// The state's sequence number.
        seq: u64,
        /// The bad code.
        code: InvalidCode,
    },
}

impl PlantState {
    /// Checks everything a controller reads: times and joint values finite, `dt` > 0, the
    /// support and contact codes valid. A controller uses no state that fails it.
    pub fn validate(&self) -> Result<(), StateError> {
        let seq = self.seq;
        let finite = |field: &'static str, value: f64| {
            if value.is_finite() {
                Ok(())
            } else {
                Err(StateError::NonFinite { seq, field, value })
            }
        };
        finite("t_sim", self.t_sim)?;
        finite("t_switch", self.t_switch)?;
        const Q: [&str; 17] = [
            "q[0]", "q[1]", "q[2]", "q[3]", "q[4]", "q[5]", "q[6]", "q[7]", "q[8]", "q[9]",
            "q[10]", "q[11]", "q[12]", "q[13]", "q[14]", "q[15]", "q[16]",
        ];
        const QD: [&str; 17] = [
            "qd[0]", "qd[1]", "qd[2]", "qd[3]", "qd[4]", "qd[5]", "qd[6]", "qd[7]", "qd[8]",
            "qd[9]", "qd[10]", "qd[11]", "qd[12]", "qd[13]", "qd[14]", "qd[15]", "qd[16]",
        ];
        for i in 0..N_JOINTS {
            finite(Q[i], self.q[i])?;
            finite(QD[i], self.qd[i])?;
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(StateError::BadPeriod { seq, dt: self.dt });
        }
        self.support_side()
            .and(self.contact_phases())
            .map_err(|code| StateError::Code { seq, code })?;
        Ok(())
    }

    /// The supporting foot, decoded from [`PlantState::support`].
    pub fn support_side(&self) -> Result<Side, InvalidCode> {
        Side::from_index(usize::from(self.support)).ok_or(InvalidCode {
            what: "support side",
            value: self.support,
        })
    }

    /// Contact phases `[right, left]`, decoded.
    pub fn contact_phases(&self) -> Result<[ContactPhase; 2], InvalidCode> {
        Ok([
            ContactPhase::try_from(self.contact_phase[0])?,
            ContactPhase::try_from(self.contact_phase[1])?,
        ])
    }
}

impl HeadPose {
    /// The reason the estimate is invalid, or `None` if it is valid.
    pub fn invalid(&self) -> Result<Option<PsiInvalid>, InvalidCode> {
        if self.valid != 0 {
            return Ok(None);
        }
        PsiInvalid::try_from(self.invalid_reason).map(Some)
    }
}

/// The layouts of this module's messages (the contract's other messages are declared in the
/// crates that own them and given to [`crate::contract::contract`]).
pub fn specs() -> Vec<MessageSpec> {
    vec![
        spec::<PlantState>(),
        spec::<TorqueCmd>(),
        spec::<HeadPose>(),
        spec::<FrameHeader>(),
    ]
}

/// Every flag bit and enum code of the wire, by group, with its meaning.
pub fn constants() -> std::collections::BTreeMap<&'static str, Vec<Constant>> {
    let table = |all: &[(&'static str, u32, &'static str)]| {
        all.iter()
            .map(|&(name, value, doc)| Constant {
                name: name.to_lowercase(),
                value: u64::from(value),
                doc: clean_doc(doc),
            })
            .collect::<Vec<_>>()
    };
    let codes = |all: Vec<(&'static str, u8)>| {
        all.into_iter()
            .map(|(name, value)| Constant {
                name: name.to_owned(),
                value: u64::from(value),
                doc: String::new(),
            })
            .collect::<Vec<_>>()
    };
    let mut c = std::collections::BTreeMap::new();
    c.insert("state_flags", table(&state_flags::ALL));
    c.insert("torque_flags", table(&torque_flags::ALL));
    c.insert("frame_flags", table(&frame_flags::ALL));
    c.insert("encoding", table(&encoding::ALL));
    c.insert(
        "psi_invalid",
        codes(PsiInvalid::ALL.iter().map(|&(n, r)| (n, r as u8)).collect()),
    );
    c.insert(
        "contact_phase",
        codes(
            ContactPhase::ALL
                .iter()
                .map(|&p| (p.name(), p as u8))
                .collect(),
        ),
    );
    c.insert(
        "pose_source",
        codes(vec![
            ("truth", PoseSource::Truth as u8),
            ("vision", PoseSource::Vision as u8),
        ]),
    );
    c.insert(
        "support",
        codes(
            [Side::Right, Side::Left]
                .iter()
                .map(|&s| (s.name(), s.index() as u8))
                .collect(),
        ),
    );
    c.insert(
        "seq",
        vec![Constant {
            name: "no_seq".to_owned(),
            value: NO_SEQ,
            doc: clean_doc(NO_SEQ_DOC),
        }],
    );
    c
}

/// The meaning of [`NO_SEQ`], for the contract.
const NO_SEQ_DOC: &str = "`seq` value meaning \"no message\": `PlantState::torque_seq_applied` \
    when the plant's fallback drove the step, `HeadPose::frame_seq` of the motion capture.";

/// A pose from a position (m) and a unit quaternion `[w, x, y, z]`, as the wire carries them
/// (a quaternion a little off unit length is normalised).
pub fn pose_from_wire(position: [f64; 3], orientation: [f64; 4]) -> Isometry3<f64> {
    let [w, x, y, z] = orientation;
    Isometry3::from_parts(
        Translation3::new(position[0], position[1], position[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
    )
}

/// A pose as the wire carries it: position (m) and unit quaternion `[w, x, y, z]`.
pub fn pose_to_wire(pose: &Isometry3<f64>) -> ([f64; 3], [f64; 4]) {
    let q = pose.rotation.quaternion();
    (pose.translation.vector.into(), [q.w, q.i, q.j, q.k])
}

impl HeadPose {
    /// ψ as a pose: the head frame Σ_H in the target frame Σ_R, R_T_H.
    pub fn pose(&self) -> Isometry3<f64> {
        pose_from_wire(self.position, self.orientation)
    }

    /// Sets `position` and `orientation` from the head's pose in Σ_R, R_T_H.
    pub fn set_pose(&mut self, r_t_h: &Isometry3<f64>) {
        (self.position, self.orientation) = pose_to_wire(r_t_h);
    }
}

// The layout is the contract: a change here must be deliberate (the wire version bumped,
// the generated mirrors regenerated).
const _: () = assert!(core::mem::size_of::<PlantState>() == 352);
const _: () = assert!(core::mem::align_of::<PlantState>() == 8);
const _: () = assert!(core::mem::size_of::<TorqueCmd>() == 192);
const _: () = assert!(core::mem::align_of::<TorqueCmd>() == 8);
const _: () = assert!(core::mem::size_of::<HeadPose>() == 120);
const _: () = assert!(core::mem::align_of::<HeadPose>() == 8);
const _: () = assert!(core::mem::size_of::<FrameHeader>() == 168);
const _: () = assert!(core::mem::align_of::<FrameHeader>() == 8);
const _: () = assert!(N_JOINTS == 17);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::{Described, Scalar};

    #[test]
    fn type_names_carry_the_wire_version() {
        let names = [
            PlantState::TYPE_NAME,
            TorqueCmd::TYPE_NAME,
            HeadPose::TYPE_NAME,
            FrameHeader::TYPE_NAME,
        ];
        for n in names {
            assert!(n.starts_with(&format!("biped::v{WIRE_VERSION}::")), "{n}");
        }
    }

    #[test]
    fn layouts_have_no_implicit_padding() {
        // The fields tile the struct exactly: no hidden holes for a C peer to miss.
        for m in [
            crate::contract::spec::<PlantState>(),
            crate::contract::spec::<TorqueCmd>(),
            crate::contract::spec::<HeadPose>(),
            crate::contract::spec::<FrameHeader>(),
        ] {
            let mut end = 0;
            for f in &m.fields {
                assert_eq!(
                    f.offset, end,
                    "{}.{} starts after a hole",
                    m.type_name, f.name
                );
                assert_eq!(f.offset % f.scalar.size(), 0, "{}.{}", m.type_name, f.name);
                assert!(!f.doc.is_empty(), "{}.{} has no doc", m.type_name, f.name);
                end = f.offset + f.count * f.scalar.size();
            }
            assert_eq!(end, m.size, "{} ends in padding", m.type_name);
        }
        let s = crate::contract::spec::<PlantState>();
        let q = s.fields.iter().find(|f| f.name == "q").expect("q");
        assert_eq!((q.scalar, q.count, q.offset), (Scalar::F64, 17, 40));
    }

    #[test]
    fn each_message_doc_names_its_topics_service() {
        use crate::contract::OnTopic;
        fn check<M: Described + OnTopic>() {
            let service = format!("`{{domain}}/{}`", M::TOPIC.spec().path);
            assert!(M::DOC.contains(&service), "{} doc: {service}", M::TYPE_NAME);
        }
        check::<PlantState>();
        check::<TorqueCmd>();
        check::<HeadPose>();
        check::<FrameHeader>();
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
    fn a_state_is_validated_field_by_field() {
        let good = PlantState {
            dt: 1e-3,
            ..Default::default()
        };
        assert_eq!(good.validate(), Ok(()));
        let mut s = good;
        s.qd[4] = f64::NAN;
        assert!(matches!(
            s.validate(),
            Err(StateError::NonFinite { field: "qd[4]", .. })
        ));
        let mut s = good;
        s.dt = 0.0;
        assert!(matches!(s.validate(), Err(StateError::BadPeriod { .. })));
        let mut s = good;
        s.contact_phase[1] = 9;
        let e = s.validate().expect_err("code");
        assert!(e.to_string().contains("contact phase code 9"), "{e}");
    }

    #[test]
    fn enum_codes_round_trip() {
        for p in ContactPhase::ALL {
            assert_eq!(ContactPhase::try_from(p as u8), Ok(p));
        }
        assert!(ContactPhase::try_from(5).is_err());
        for (_, r) in PsiInvalid::ALL {
            assert_eq!(PsiInvalid::try_from(r as u8), Ok(r));
        }
        assert_eq!(PsiInvalid::try_from(3), Ok(PsiInvalid::NotConverged));
        assert!(PsiInvalid::try_from(9).is_err());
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

        let mut psi = HeadPose::default();
        assert_eq!(psi.invalid(), Ok(Some(PsiInvalid::None)));
        psi.valid = 1;
        assert_eq!(psi.invalid(), Ok(None));
        assert_eq!(encoding::name(encoding::RGB8), "rgb8");
        assert!(encoding::name(7).contains('7'));
    }
}
