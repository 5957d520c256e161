//! The controller process: answers every state of the plant with the torques of a control law
//! over iceoryx2. [`node`] is the controller host (it fills the wire contract, follows the
//! plant's runs, stands for want of ψ, logs), [`registry`] the laws by name, [`config`] the
//! `[controller]` section. It links the model (for the laws' kinematics) but no simulator.

pub mod config;
pub mod log;
pub mod node;
pub mod registry;
pub mod standby;
