//! Experiments with the paper's humanoid: the run configuration, the in-process runner
//! (plant + control law in one loop), reports, logs and pictures, and the `biped` command.

pub mod analysis;
pub mod body;
pub mod cli;
pub mod config;
pub mod experiments;
pub mod fallback;
pub mod launch;
pub mod report;
pub mod runner;
pub mod svg;
pub mod walk;

pub use config::RunConfig;
pub use runner::{observe, Outcome, Runner};
