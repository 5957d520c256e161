//! The Visual Lifting Approach controller of the paper (Eqs. (6)–(18)): τ = τh + τt + τw.
//!
//! The control law lands with the contact + controller issue; this crate already fixes the
//! interface every controller implements, so the in-process runner and the controller
//! process can be written against it.

use common::N_JOINTS;

/// What a controller sees each control period. Angles in rad, rates in rad/s, positions in m
/// in the world frame (x forward, y left, z up), time in s since the start of the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Simulation time t, s.
    pub t: f64,
    /// Time of the last support switch t2 of Eqs. (8)–(16), s.
    pub t_switch: f64,
    /// Joint angles q1..q17 (paper numbering, index 0 = joint 1), rad.
    pub q: [f64; N_JOINTS],
    /// Joint rates, rad/s.
    pub qd: [f64; N_JOINTS],
    /// Head reference point in the world frame, m (ψ(t) position part).
    pub head: [f64; 3],
}

/// A control law: an observation in, 17 joint torques (N·m, τ1 = 0) out. Pure: no IPC, no clock.
pub trait ControlLaw {
    /// Torques for this period.
    fn torque(&mut self, obs: &Observation) -> [f64; N_JOINTS];
}
