//! The controller process: answers every state of the plant with the torques of a control law
//! from the [`laws`] crate, over iceoryx2 ([`node`]). It links the model (for the laws'
//! kinematics) but no simulator.

pub mod log;
pub mod node;
pub mod standby;
