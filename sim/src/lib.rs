//! The simulated robot and its world, with no I/O: the time stepper with contact, slipping,
//! support switching and falls ([`plant`], [`contact`]) on top of the [`model`] crate's
//! dynamics; the plant's fallback supervisor ([`supervisor`]); and the one simulation loop
//! with its probes ([`run`]), which the plant process, the in-process runner and every
//! experiment step the robot with.
//!
//! Frames: x forward, y left, z up; pitch joints turn about −y (see `model/humanoid.urdf`).

pub mod config;
pub mod contact;
pub mod error;
pub mod plant;
pub mod run;
pub mod supervisor;

pub use config::{FallbackPace, PlantConfig, Push};
pub use error::{Fall, SimError};
pub use plant::{FootContact, Plant, SimState, StepInfo};
pub use run::{run, Drive, DriveFn, Driver, End, Ended, Limits, LoopTime, Probe, Tally, Timed};
pub use supervisor::{Answer, Cause, Change, Decision, Supervisor};
