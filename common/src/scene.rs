//! The static scene every process agrees on: where the visual target Σ_R stands.

use serde::{Deserialize, Serialize};

/// The `[scene]` section of the run config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scene {
    /// Origin of the target frame Σ_R in the world frame (x forward, y left, z up), m.
    pub target_position: [f64; 3],
    /// Rotation of Σ_R about the world z axis, rad (0: axes parallel to the world's).
    pub target_yaw: f64,
}

impl Scene {
    /// The target's pose in the world, W_T_R.
    pub fn target_pose(&self) -> nalgebra::Isometry3<f64> {
        let p = self.target_position;
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(p[0], p[1], p[2]),
            nalgebra::UnitQuaternion::from_axis_angle(
                &nalgebra::Vector3::z_axis(),
                self.target_yaw,
            ),
        )
    }
}

impl Default for Scene {
    fn default() -> Self {
        Self {
            target_position: [1.5, 0.0, 1.5],
            target_yaw: 0.0,
        }
    }
}
