//! What the plant, the vision process and the controller agree on: the paper's joint
//! numbering, which foot supports, and a small seedable random generator so that every
//! process is reproducible from a seed.
//!
//! The wire contract (iceoryx2 message types) will live in a `msg` module here.

pub mod contact;
pub mod joints;
pub mod rng;
pub mod scene;

pub use contact::ContactPhase;
pub use joints::{Side, N_JOINTS};
pub use rng::SplitMix64;
pub use scene::Scene;
