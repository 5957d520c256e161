//! Contact phases of a foot, as the plant reports them.

use serde::{Deserialize, Serialize};

/// What a foot is doing with the floor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
#[repr(u8)]
pub enum ContactPhase {
    /// Not touching the floor (swinging, or "floating" in the paper).
    #[default]
    Swing = 0,
    /// Heel and toe on the floor, not sliding.
    Flat = 1,
    /// Only the toe edge on the floor (toe-off, or a toe strike): pivoting on the toe.
    Toe = 2,
    /// Only the heel edge on the floor (heel strike): pivoting on the heel.
    Heel = 3,
    /// Touching the floor and sliding faster than the plant's `slip_speed`.
    Slipping = 4,
}

impl ContactPhase {
    /// Every phase, in code order.
    pub const ALL: [ContactPhase; 5] = [
        ContactPhase::Swing,
        ContactPhase::Flat,
        ContactPhase::Toe,
        ContactPhase::Heel,
        ContactPhase::Slipping,
    ];

    /// Whether the foot touches the floor at all.
    pub fn touching(self) -> bool {
        self != ContactPhase::Swing
    }

    /// Lower-case name, as in logs.
    pub fn name(self) -> &'static str {
        match self {
            ContactPhase::Swing => "swing",
            ContactPhase::Flat => "flat",
            ContactPhase::Toe => "toe",
            ContactPhase::Heel => "heel",
            ContactPhase::Slipping => "slipping",
        }
    }
}

impl TryFrom<u8> for ContactPhase {
    type Error = crate::msg::InvalidCode;
    fn try_from(v: u8) -> Result<Self, Self::Error> {
        Ok(match v {
            0 => ContactPhase::Swing,
            1 => ContactPhase::Flat,
            2 => ContactPhase::Toe,
            3 => ContactPhase::Heel,
            4 => ContactPhase::Slipping,
            value => {
                return Err(crate::msg::InvalidCode {
                    what: "contact phase",
                    value,
                })
            }
        })
    }
}
