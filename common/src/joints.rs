//! The paper's numbering of the 17 joints (Fig. 1, as read in docs/decisions.md).
//!
//! Joint `i` (1-based, as in the paper) is stored at index `i - 1` of every `[f64; 17]`.
//! The numbering is by role, not by body side: q2..q7 always mean "support ankle, knee,
//! hip, free hip, knee, ankle", so when the support changes the legs swap numbers.

use serde::{Deserialize, Serialize};

/// Number of joints (and links) of the paper's humanoid.
pub const N_JOINTS: usize = 17;

/// 0-based index of joint 1: the supporting foot's pitch about its ground contact (unactuated).
pub const SUPPORT_PIVOT: usize = 0;
/// 0-based index of joint 2, the support ankle.
pub const SUPPORT_ANKLE: usize = 1;
/// 0-based index of joint 3, the support knee.
pub const SUPPORT_KNEE: usize = 2;
/// 0-based index of joint 4, the support hip.
pub const SUPPORT_HIP: usize = 3;
/// 0-based index of joint 5, the free hip.
pub const FREE_HIP: usize = 4;
/// 0-based index of joint 6, the free knee.
pub const FREE_KNEE: usize = 5;
/// 0-based index of joint 7, the free ankle.
pub const FREE_ANKLE: usize = 6;
/// 0-based index of joint 8, the trunk twist ("waist roll" in the paper).
pub const WAIST_TWIST: usize = 7;
/// 0-based index of joint 9, the lateral bend.
pub const LATERAL_BEND: usize = 8;
/// 0-based index of joint 10, the trunk pitch.
pub const TRUNK_PITCH: usize = 9;
/// 0-based index of joint 11, the right shoulder.
pub const RIGHT_SHOULDER: usize = 10;
/// 0-based index of joint 14, the left shoulder.
pub const LEFT_SHOULDER: usize = 13;
/// 0-based index of joint 17, the neck.
pub const NECK: usize = 16;

/// The role of each index in the support chain (the contract's joint map), 0-based: joint 1
/// is the supporting foot's pitch about its contact edge (unactuated, sensed by the foot's
/// IMU); joints 2..7 run from the support ankle to the free ankle.
pub const ROLES: [&str; N_JOINTS] = [
    "support_foot_pitch",
    "support_ankle",
    "support_knee",
    "support_hip",
    "free_hip",
    "free_knee",
    "free_ankle",
    "waist_twist",
    "lateral_bend",
    "trunk_pitch",
    "right_shoulder",
    "right_elbow",
    "right_wrist",
    "left_shoulder",
    "left_elbow",
    "left_wrist",
    "neck",
];

/// The joints of the head Jacobian J_h of Eq. (7): 1, 2, 3, 4, 8, 9, 10, 17 (0-based).
pub const HEAD_CHAIN: [usize; 8] = [0, 1, 2, 3, 7, 8, 9, 16];

/// The leg joints whose meaning swaps at a support switch, as (old index, new index):
/// support ankle/knee/hip become free ankle/knee/hip and back, with the angle's sign flipped.
pub const LEG_SWAP: [(usize, usize); 6] = [(1, 6), (2, 5), (3, 4), (4, 3), (5, 2), (6, 1)];

/// Re-express role-numbered joint values (angles, or anything signed like them) after a support
/// switch: the legs swap roles and the reversed joints' signs flip ([`LEG_SWAP`]).
pub fn swap_leg_roles(values: &mut [f64; N_JOINTS]) {
    let old = *values;
    for (from, to) in LEG_SWAP {
        values[to] = -old[from];
    }
}

/// Paper joint name of a 0-based index: `joint1` .. `joint17`.
pub fn joint_name(index: usize) -> String {
    format!("joint{}", index + 1)
}

/// A body side: which foot supports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The right foot (body side y < 0).
    Right,
    /// The left foot (body side y > 0).
    Left,
}

impl Side {
    /// The other foot.
    pub fn other(self) -> Side {
        match self {
            Side::Right => Side::Left,
            Side::Left => Side::Right,
        }
    }

    /// +1 for the right foot, −1 for the left: the sign of Eq. (9).
    pub fn sign(self) -> f64 {
        match self {
            Side::Right => 1.0,
            Side::Left => -1.0,
        }
    }

    /// 0 for the right foot, 1 for the left: the index of per-foot arrays (`[right, left]`)
    /// everywhere, and the wire code of [`crate::msg::PlantState::support`].
    pub fn index(self) -> usize {
        match self {
            Side::Right => 0,
            Side::Left => 1,
        }
    }

    /// The side of a per-foot index or wire code (0 right, 1 left), `None` otherwise.
    pub fn from_index(i: usize) -> Option<Side> {
        match i {
            0 => Some(Side::Right),
            1 => Some(Side::Left),
            _ => None,
        }
    }

    /// Lower-case name, as used in link names (`r_foot`, `l_foot`) and logs.
    pub fn name(self) -> &'static str {
        match self {
            Side::Right => "right",
            Side::Left => "left",
        }
    }
}
