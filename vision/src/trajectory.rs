//! Synthetic head trajectories for tests and the benchmark, until a recorded walk exists.
//!
//! Poses are of the head frame Σ_H in the world (x forward, y left, z up), time in s.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use std::f64::consts::TAU;

/// A plausible walking head: forward at `speed` m/s from x = `x0`, height 1.55 m bobbing
/// ±2.5 cm at the step frequency (2 Hz), swaying ±2 cm sideways at half of it, with pitch
/// ±3°, roll ±1.5° and yaw ±1° wobbles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Walk {
    /// Start position along world x, m.
    pub x0: f64,
    /// Forward speed, m/s.
    pub speed: f64,
    /// Step frequency, Hz (the vertical bob; the sway is at half of it).
    pub step_hz: f64,
}

impl Default for Walk {
    fn default() -> Self {
        Self {
            x0: -0.3,
            speed: 0.5,
            step_hz: 2.0,
        }
    }
}

/// Height of the head above the floor when standing, m.
pub const HEAD_HEIGHT: f64 = 1.55;

impl Walk {
    /// Head pose at time `t` s.
    pub fn head(&self, t: f64) -> Isometry3<f64> {
        let (ws, wg) = (TAU * self.step_hz * t, TAU * 0.5 * self.step_hz * t);
        let x = self.x0 + self.speed * t;
        let y = 0.02 * wg.sin();
        let z = HEAD_HEIGHT + 0.025 * ws.sin();
        let pitch = 3f64.to_radians() * (ws + 0.6).sin();
        let roll = 1.5f64.to_radians() * wg.sin();
        let yaw = 1f64.to_radians() * (wg + 0.3).sin();
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        )
    }
}

/// A still head at (`x`, 0, 1.55 m), looking along world x.
pub fn still_head(x: f64) -> Isometry3<f64> {
    Isometry3::translation(x, 0.0, HEAD_HEIGHT)
}
