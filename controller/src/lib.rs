//! The controller process: answers every state of the plant with the torques of a control law
//! over iceoryx2. [`node`] is the controller host's I/O (ψ intake, the wire contract, logs,
//! timing) around [`host`], its decisions with no I/O (a fresh law per plant run and after
//! the fallback, the standby for want of ψ), which the in-process runner drives too;
//! [`registry`] the laws by name, [`config`] the
//! `[controller]` section. It links the model (for the laws' kinematics) but no simulator.

pub mod config;
pub mod host;
pub mod log;
pub mod node;
pub mod registry;
pub mod standby;
