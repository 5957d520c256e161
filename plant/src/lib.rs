//! The plant process: the simulated robot ([`sim`]) behind iceoryx2. It publishes the robot's
//! sensors, the ground truth for evaluation and the head camera's frames, applies the torques
//! it receives behind the fallback supervisor, and logs the run ([`record`]); [`node`] is the
//! process, [`wire`] and [`eval`] its messages.
//!
//! Frames: x forward, y left, z up; pitch joints turn about −y (see `model/humanoid.urdf`).

pub mod cli;
pub mod eval;
pub mod node;
pub mod record;
pub mod wire;
