//! What the plant, the vision process and the controller agree on, with no transport: the
//! paper's joint numbering, which foot supports, the scene, and a small seedable random
//! generator so that every process is reproducible from a seed.
//!
//! The wire contract between the processes is [`msg`] (described as data in [`contract`]);
//! [`config`] holds the configuration values and the error type the processes share,
//! [`terms`] the controller's log record, and [`csvlog`] the CSV rows of the logs' records. The iceoryx2 transport, the service names,
//! the node runtime and the reading of the configuration file are the `ipc` crate's.

pub mod config;
pub mod contact;
pub mod contract;
pub mod csvlog;
pub mod joints;
pub mod msg;
pub mod outfile;
pub mod rng;
pub mod scene;
pub mod terms;

pub use contact::ContactPhase;
pub use joints::{Side, N_JOINTS};
pub use rng::SplitMix64;
pub use scene::Scene;

/// iceoryx2, for the `ZeroCopySend` implementations [`wire_message!`] makes (feature
/// `iceoryx2`): the declaring crate needs no iceoryx2 of its own.
#[cfg(feature = "iceoryx2")]
#[doc(hidden)]
pub use iceoryx2 as __iceoryx2;
