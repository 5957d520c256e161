//! Why a simulation step failed, and how the robot fell.

use serde::Serialize;
use thiserror::Error;

use common::config::BadValue;
use model::DynamicsError;

/// Why the simulation stopped.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SimError {
    /// A torque is NaN or infinite: it is never integrated.
    #[error("torque for joint {joint} is not finite ({value}); not applied")]
    NonFiniteTorque {
        /// 1-based joint number.
        joint: usize,
        /// The value.
        value: f64,
    },
    /// The state became NaN, infinite or absurdly fast.
    #[error("the simulation diverged at t = {t:.4} s: {what}")]
    Diverged {
        /// Simulation time, s.
        t: f64,
        /// What was found.
        what: String,
    },
    /// The dynamics could not be evaluated.
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    /// A configuration problem found at start.
    #[error(transparent)]
    Config(#[from] BadValue),
    /// The model file.
    #[error(transparent)]
    Model(#[from] model::ModelError),
}

/// How the robot fell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Fall {
    /// The head reference point went below `fall_head_height`.
    HeadLow {
        /// Head height, m.
        height: f64,
    },
    /// A link other than a foot touched the floor.
    LinkOnFloor {
        /// The link's name.
        link: String,
    },
}

impl std::fmt::Display for Fall {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fall::HeadLow { height } => write!(f, "head dropped to {height:.3} m"),
            Fall::LinkOnFloor { link } => write!(f, "link `{link}` touched the floor"),
        }
    }
}
