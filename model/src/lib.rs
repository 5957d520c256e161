//! The paper's 17-link humanoid as a model, and its rigid-body dynamics: what the plant
//! (the simulator) and the controller (the laws) both need, and nothing of either.
//!
//! - [`Model`] / [`Data`]: the immutable kinematic tree loaded from the URDF model file
//!   ([`urdf`]), and preallocated scratch (Pinocchio's shape).
//! - One algorithm per module: [`forward_kinematics`] and the point Jacobian
//!   ([`kinematics`]), [`rnea`] (Newton–Euler, the paper's Eqs. (1)–(4)), [`crba`] (M(q)),
//!   [`forward_dynamics`] (Eq. (5) solved for q̈), [`energy`], [`Rk4`].
//! - [`Humanoid`]: the model rooted at either foot, re-rooting of model and state at a
//!   support switch, and the planar floating base the contact simulation uses.
//!
//! Frames: x forward, y left, z up; pitch joints turn about −y (see `model/humanoid.urdf`).
//! Nothing here allocates inside an algorithm call (tested with a counting allocator).

pub mod crba;
pub mod data;
pub mod energy;
pub mod error;
pub mod fd;
pub mod humanoid;
pub mod integrate;
pub mod kinematics;
pub mod links;
pub mod rnea;
pub mod tree;
pub mod urdf;

pub use crba::crba;
pub use data::Data;
pub use energy::energy;
pub use error::{DynamicsError, ModelError};
pub use fd::forward_dynamics;
pub use humanoid::{Humanoid, DEFAULT_URDF};
pub use integrate::Rk4;
pub use kinematics::{forward_kinematics, point_jacobian, point_position, world_velocities};
pub use rnea::{gravity_torques, inverse_dynamics_with_friction, rnea};
pub use tree::{JointKind, Model};
