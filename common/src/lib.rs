//! What the plant, the vision process and the controller agree on: the paper's joint
//! numbering, which foot supports, and a small seedable random generator so that every
//! process is reproducible from a seed.
//!
//! The wire contract between the processes is [`msg`] (described as data in [`contract`]);
//! [`service`] names the iceoryx2 services of a run (`--domain`), [`ipc`] is the typed
//! transport over iceoryx2, and [`node`] the small runtime every process loop is built on.

pub mod cli;
pub mod config;
pub mod contact;
pub mod contract;
pub mod csvlog;
pub mod ipc;
pub mod joints;
pub mod msg;
pub mod node;
pub mod rng;
pub mod scene;
pub mod service;
pub mod timing;

pub use contact::ContactPhase;
pub use joints::{Side, N_JOINTS};
pub use rng::SplitMix64;
pub use scene::Scene;
