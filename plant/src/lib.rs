//! The plant: the simulated robot and its world. The time stepper with contact, slipping and
//! support switching ([`sim`], [`contact`]) on top of the [`model`] crate's dynamics, and the
//! plant process ([`node`]) that publishes the robot's sensors and applies the torques it
//! receives.
//!
//! Frames: x forward, y left, z up; pitch joints turn about −y (see `model/humanoid.urdf`).

pub mod cli;
pub mod config;
pub mod contact;
pub mod error;
pub mod eval;
pub mod node;
pub mod record;
pub mod sim;
pub mod wire;

pub use config::{FallbackPace, PlantConfig, Push};
pub use error::{Fall, SimError};
pub use sim::{FootContact, Plant, SimState, StepInfo};
