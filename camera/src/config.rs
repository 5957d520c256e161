//! The `[camera]` section of the run configuration (the plant's: what produces the images
//! or the motion capture's ψ).

use serde::{Deserialize, Serialize};

/// Where ψ comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// The plant's true head pose, no rendering (`--source truth`).
    #[default]
    Truth,
    /// Rendered by the head camera and estimated by model-based matching.
    Vision,
}

/// The `[camera]` section, read by the plant: where ψ comes from and, for the camera
/// source, the head camera that produces the images — rate, resolution, field of view, how it
/// is mounted on the head (see [`crate::pinhole`] for the frames), its sensor noise and the
/// mount error nobody is told about. (Until the estimator seam these keys were `vision.source`,
/// `vision.rate_hz`, `vision.seed`, `vision.truth_noise_mm` and `vision.camera.*`.)
///
/// The vision process reads the camera model it assumes from here too (the robot's
/// calibration: resolution, field of view, nominal mount, frame rate), never the mount error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    /// Where ψ comes from.
    pub source: Source,
    /// Camera frames per second of simulated time (truth: one ψ per plant state when 0; the
    /// camera source needs a rate > 0, and 0 there means [`CAMERA_RATE_HZ`]).
    pub rate_hz: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Horizontal field of view, degrees (square pixels, principal point at the centre).
    /// Default 90°: the head yaws ±40–50° with the trunk's twist, and with 60° the markers
    /// leave the view often enough to stop the walk at D = 50 within a few steps.
    pub hfov_deg: f64,
    /// Optical centre in the head frame Σ_H (x forward, y left, z up), m.
    pub offset: [f64; 3],
    /// Downward pitch of the optical axis from +x_H, degrees.
    pub tilt_down_deg: f64,
    /// Sensor noise, standard deviation in grey levels of 255 (0: none); seeded per frame
    /// from `camera.seed` and the state's sequence number.
    pub noise_sigma: f64,
    /// An error of the mount that the estimator is not told about: the camera's optical
    /// centre is this far (m, in Σ_H) from `offset`. Only the rendering uses the true mount;
    /// the estimator and ψ use the nominal one. For robustness studies; default 0.
    pub mount_error_offset: [f64; 3],
    /// The mount's orientation error (as `mount_error_offset`): the true camera is turned
    /// from the nominal one by these angles, degrees, about the head's x, y, z axes (roll,
    /// pitch, yaw, applied in that order in Σ_H). Default 0.
    pub mount_error_deg: [f64; 3],
    /// Seed of the sensor noise and of the motion capture's noise (`truth_noise_mm`).
    pub seed: u64,
    /// With `source = "truth"`: white Gaussian noise added to each axis of the position, σ in
    /// mm (0: exact), seeded by `seed` and the state's sequence number. For studying how
    /// much ψ noise a controller takes.
    pub truth_noise_mm: f64,
    /// Markers of the `[course]` (indices, 0 = the first) knocked over in the world the camera
    /// sees: absent from the rendered world, still in the surveyed map the estimator matches
    /// ([`crate::Course::model`]). For robustness studies; default none.
    pub missing_markers: Vec<usize>,
}

impl CameraConfig {
    /// The mount the estimator assumes: `offset` and `tilt_down_deg`.
    pub fn nominal_mount(&self) -> crate::Mount {
        crate::Mount::new(
            nalgebra::Vector3::from(self.offset),
            self.tilt_down_deg.to_radians(),
        )
    }

    /// The mount the camera really has (the rendered side): the nominal one moved by
    /// `mount_error_offset` and turned by `mount_error_deg` in Σ_H.
    pub fn true_mount(&self) -> crate::Mount {
        let [r, p, y] = self.mount_error_deg.map(f64::to_radians);
        let error = nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::from(nalgebra::Vector3::from(self.mount_error_offset)),
            nalgebra::UnitQuaternion::from_euler_angles(r, p, y),
        );
        let nominal = self.nominal_mount();
        // The error acts in Σ_H about the optical centre.
        let t = nominal.camera_in_head.translation.vector;
        crate::Mount {
            camera_in_head: nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::from(t + error.translation.vector),
                error.rotation * nominal.camera_in_head.rotation,
            ),
        }
    }
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            source: Source::Truth,
            rate_hz: 0.0,
            width: 320,
            height: 240,
            hfov_deg: 90.0,
            offset: [0.0; 3],
            tilt_down_deg: 0.0,
            noise_sigma: 3.0,
            mount_error_offset: [0.0; 3],
            mount_error_deg: [0.0; 3],
            seed: 1,
            truth_noise_mm: 0.0,
            missing_markers: Vec::new(),
        }
    }
}

/// Camera frames per second of simulated time when `source = "vision"` and `rate_hz` is 0.
/// 200 Hz: at 100 Hz the walk at D = 50 took 30–46 steps for seeds where 200 Hz took 98–100.
pub const CAMERA_RATE_HZ: f64 = 200.0;

impl CameraConfig {
    /// The camera model the images are rendered with and the estimator assumes.
    pub fn model(&self) -> crate::Camera {
        crate::Camera::with_hfov(self.width, self.height, self.hfov_deg)
    }

    /// With the camera source and no rate set (0), use [`CAMERA_RATE_HZ`].
    pub fn fill_camera_rate(&mut self) {
        if self.source == Source::Vision && self.rate_hz == 0.0 {
            self.rate_hz = CAMERA_RATE_HZ;
        }
    }

    /// Check the values; the error names the key (`camera.…`).
    pub fn validate(&self) -> Result<(), String> {
        let bad =
            |key: &str, v: f64, e: &str| Err(format!("camera config: `camera.{key}` = {v}: {e}"));
        if !(self.rate_hz.is_finite() && self.rate_hz >= 0.0) {
            return bad("rate_hz", self.rate_hz, "must be a finite rate >= 0 Hz");
        }
        if self.source == Source::Vision && self.rate_hz <= 0.0 {
            return bad(
                "rate_hz",
                self.rate_hz,
                "the camera source needs a frame rate > 0 Hz (e.g. 100)",
            );
        }
        if self.width < 16 || self.height < 16 || self.width > 4096 || self.height > 4096 {
            return Err(format!(
                "camera config: `camera.width` × `camera.height` = {}x{}: width and height must be 16..=4096 pixels",
                self.width, self.height
            ));
        }
        if !(self.hfov_deg.is_finite() && self.hfov_deg > 5.0 && self.hfov_deg < 170.0) {
            return bad("hfov_deg", self.hfov_deg, "must be in (5, 170) degrees");
        }
        for (k, v) in [
            ("tilt_down_deg", self.tilt_down_deg),
            ("offset[0]", self.offset[0]),
            ("offset[1]", self.offset[1]),
            ("offset[2]", self.offset[2]),
            ("mount_error_offset[0]", self.mount_error_offset[0]),
            ("mount_error_offset[1]", self.mount_error_offset[1]),
            ("mount_error_offset[2]", self.mount_error_offset[2]),
            ("mount_error_deg[0]", self.mount_error_deg[0]),
            ("mount_error_deg[1]", self.mount_error_deg[1]),
            ("mount_error_deg[2]", self.mount_error_deg[2]),
        ] {
            if !v.is_finite() {
                return bad(k, v, "must be finite");
            }
        }
        if !(self.noise_sigma.is_finite() && self.noise_sigma >= 0.0) {
            return bad("noise_sigma", self.noise_sigma, "must be >= 0 grey levels");
        }
        if !(self.truth_noise_mm.is_finite() && self.truth_noise_mm >= 0.0) {
            return bad("truth_noise_mm", self.truth_noise_mm, "must be >= 0 mm");
        }
        Ok(())
    }

    /// Check what refers to the `course`: every knocked-over marker is one of its markers.
    pub fn check_course(&self, course: &crate::CourseConfig) -> Result<(), String> {
        match self.missing_markers.iter().find(|&&k| k >= course.count) {
            Some(k) => Err(format!(
                "camera config: `camera.missing_markers` has marker {k}: the course has {} \
                 (0..{})",
                course.count, course.count
            )),
            None => Ok(()),
        }
    }
}
