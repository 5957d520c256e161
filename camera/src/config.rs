//! The `[vision]` section of the run configuration.

use serde::{Deserialize, Serialize};

use crate::course::CourseConfig;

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

/// The head camera (`[vision.camera]`): resolution, field of view and how it is mounted on
/// the head (see [`crate::pinhole`] for the frames).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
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
    /// from `vision.seed` and the state's sequence number.
    pub noise_sigma: f64,
    /// An error of the mount that the estimator is not told about: the camera's optical
    /// centre is this far (m, in Σ_H) from `offset`. Only the rendering uses the true mount;
    /// the estimator and ψ use the nominal one. For robustness studies; default 0.
    pub mount_error_offset: [f64; 3],
    /// The mount's orientation error (as `mount_error_offset`): the true camera is turned
    /// from the nominal one by these angles, degrees, about the head's x, y, z axes (roll,
    /// pitch, yaw, applied in that order in Σ_H). Default 0.
    pub mount_error_deg: [f64; 3],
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
            width: 320,
            height: 240,
            hfov_deg: 90.0,
            offset: [0.0; 3],
            tilt_down_deg: 0.0,
            noise_sigma: 3.0,
            mount_error_offset: [0.0; 3],
            mount_error_deg: [0.0; 3],
        }
    }
}

/// The estimator's search effort and acceptance (`[vision.estimator]`), for the camera
/// source; see `vision::estimate` for the method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorSettings {
    /// Pose hypotheses in the population.
    pub population: usize,
    /// GA generations per frame.
    pub generations: usize,
    /// Pattern-search sweeps after the GA.
    pub refine_sweeps: usize,
    /// A pose coordinate of the pattern search is settled once its step has halved this many
    /// times (from about a pixel, 4 in depth, 0.004 rad); 0: all coordinates, every sweep.
    pub refine_halvings: usize,
    /// Further GA rounds on the same frame while the fit is poor.
    pub retries: usize,
    /// Quality below which a frame is searched again (up to `retries` times), 0–1.
    pub retry_below: f64,
    /// Polish the pose on the spheres' sub-pixel colour centroids after the search.
    pub polish: bool,
    /// Below this quality (mean sphere score, 0–1) an estimate is invalid.
    pub min_quality: f64,
    /// Fewer spheres (at least half in the image) than this: invalid.
    pub min_spheres: usize,
    /// Spheres that would look smaller than this radius, pixels, are left out of the fit.
    pub min_radius_px: f64,
}

impl Default for EstimatorSettings {
    fn default() -> Self {
        // The accuracy comes from the refinement sweeps (8 sweeps instead of 10 cost 0.3 mm
        // of mean error on the benchmark's course); 8 hypotheses × 2 generations find the
        // basin as well as 24 × 5 did (cargo bench -p vision -- --course --baseline). A
        // pattern-search coordinate settled after 6 halvings (1/64 of its first step) saves
        // a fifth of the fitness evaluations in the loop (134 → 105 per frame, `cargo bench -p
        // biped --bench vision_loop`) for about 0.1 mm of mean ψ error; after 4 halvings the
        // mean error rose by 1 mm.
        Self {
            population: 8,
            generations: 2,
            refine_halvings: 6,
            ..Self::full_effort()
        }
    }
}

impl EstimatorSettings {
    /// The effort of the first version of the estimator, on every frame: 24 hypotheses,
    /// 5 generations, 10 refinement sweeps. The benchmark's baseline.
    pub fn full_effort() -> Self {
        Self {
            population: 24,
            generations: 5,
            refine_sweeps: 10,
            refine_halvings: 0,
            retries: 2,
            retry_below: 0.74,
            polish: true,
            min_quality: 0.68,
            min_spheres: 4,
            min_radius_px: 1.8,
        }
    }
}

/// Camera frames per second of simulated time when `source = "vision"` and `rate_hz` is 0.
/// 200 Hz: at 100 Hz the walk at D = 50 took 30–46 steps for seeds where 200 Hz took 98–100.
pub const CAMERA_RATE_HZ: f64 = 200.0;

/// The vision process's configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VisionConfig {
    /// Where ψ comes from.
    pub source: Source,
    /// Camera frames per second of simulated time (truth: one ψ per plant state when 0; the
    /// camera source needs a rate > 0).
    pub rate_hz: f64,
    /// The head camera.
    pub camera: CameraConfig,
    /// The markers along the path, placed in the reference target frame Σ_R.
    pub course: CourseConfig,
    /// Search effort and acceptance of the estimator.
    pub estimator: EstimatorSettings,
    /// Seed of the estimator and the sensor noise.
    pub seed: u64,
    /// Where the head is believed to be at the start, world frame, m (head upright, looking
    /// along +x): the prior of the first frame only, a documented starting place like a
    /// robot's home position. Everything after comes from the images.
    pub start_head: [f64; 3],
    /// Fastest plausible head motion, m/s: a valid estimate farther than
    /// `2 cm + max_head_speed · Δt` from the previous valid one (within 0.1 s) is marked
    /// `Implausible`.
    pub max_head_speed: f64,
    /// With `source = "truth"`: white Gaussian noise added to each axis of the position, σ in
    /// mm (0: exact), seeded by `seed` and the state's sequence number. For studying how
    /// much ψ noise a controller takes.
    pub truth_noise_mm: f64,
    /// Threads the estimator works on one frame with, the calling one included: each fitness
    /// evaluation scores the pose's spheres in parts on this many (`vision::par::Team`,
    /// helpers that spin 100 µs after a job, then sleep). 1: the calling thread alone. ψ is
    /// the same, bit for bit, for any value. 0 (the default): automatic, see
    /// [`VisionConfig::resolved_threads`]. 0..=8.
    pub threads: usize,
}

impl Default for VisionConfig {
    fn default() -> Self {
        Self {
            source: Source::Truth,
            rate_hz: 0.0,
            camera: CameraConfig::default(),
            course: CourseConfig::default(),
            estimator: EstimatorSettings::default(),
            seed: 1,
            start_head: [0.0, 0.0, 1.57],
            max_head_speed: 2.0,
            truth_noise_mm: 0.0,
            threads: 0,
        }
    }
}

impl VisionConfig {
    /// With the camera source and no rate set (0), use [`CAMERA_RATE_HZ`].
    pub fn fill_camera_rate(&mut self) {
        if self.source == Source::Vision && self.rate_hz == 0.0 {
            self.rate_hz = CAMERA_RATE_HZ;
        }
    }

    /// The estimator's threads as used: `threads`, or with 0 (automatic) 2 in lockstep and in
    /// process — the second core of a 2-core machine, otherwise idle while a frame is
    /// estimated — and 1 in real time (`realtime`), where the plant's busy-polling loop keeps
    /// a core to itself and a helper thread cost deadline misses instead of saving time
    /// (docs/results.md, section `processes`). `biped run` writes the resolved value into the
    /// run's config.
    pub fn resolved_threads(&self, realtime: bool) -> usize {
        match self.threads {
            0 if realtime => 1,
            0 => 2,
            n => n,
        }
    }

    /// Check the values.
    pub fn validate(&self) -> Result<(), String> {
        let bad =
            |key: &str, v: f64, e: &str| Err(format!("vision config: `vision.{key}` = {v}: {e}"));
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
        let c = &self.camera;
        if c.width < 16 || c.height < 16 || c.width > 4096 || c.height > 4096 {
            return Err(format!(
                "vision config: `vision.camera` {}x{}: width and height must be 16..=4096 pixels",
                c.width, c.height
            ));
        }
        if !(c.hfov_deg.is_finite() && c.hfov_deg > 5.0 && c.hfov_deg < 170.0) {
            return bad("camera.hfov_deg", c.hfov_deg, "must be in (5, 170) degrees");
        }
        for (k, v) in [
            ("camera.tilt_down_deg", c.tilt_down_deg),
            ("camera.offset[0]", c.offset[0]),
            ("camera.offset[1]", c.offset[1]),
            ("camera.offset[2]", c.offset[2]),
            ("start_head[0]", self.start_head[0]),
            ("start_head[1]", self.start_head[1]),
            ("start_head[2]", self.start_head[2]),
            ("camera.mount_error_offset[0]", c.mount_error_offset[0]),
            ("camera.mount_error_offset[1]", c.mount_error_offset[1]),
            ("camera.mount_error_offset[2]", c.mount_error_offset[2]),
            ("camera.mount_error_deg[0]", c.mount_error_deg[0]),
            ("camera.mount_error_deg[1]", c.mount_error_deg[1]),
            ("camera.mount_error_deg[2]", c.mount_error_deg[2]),
        ] {
            if !v.is_finite() {
                return bad(k, v, "must be finite");
            }
        }
        if !(c.noise_sigma.is_finite() && c.noise_sigma >= 0.0) {
            return bad(
                "camera.noise_sigma",
                c.noise_sigma,
                "must be >= 0 grey levels",
            );
        }
        if !(self.truth_noise_mm.is_finite() && self.truth_noise_mm >= 0.0) {
            return bad("truth_noise_mm", self.truth_noise_mm, "must be >= 0 mm");
        }
        if !(self.max_head_speed.is_finite() && self.max_head_speed > 0.0) {
            return bad("max_head_speed", self.max_head_speed, "must be > 0 m/s");
        }
        if self.threads > 8 {
            return bad(
                "threads",
                self.threads as f64,
                "must be 0 (automatic) ..= 8",
            );
        }
        let e = &self.estimator;
        if e.population < 4 || e.population > 1000 {
            return Err(format!(
                "vision config: `vision.estimator.population` = {}: must be 4..=1000",
                e.population
            ));
        }
        if e.refine_halvings > 30 {
            return Err(format!(
                "vision config: `vision.estimator.refine_halvings` = {}: must be 0..=30",
                e.refine_halvings
            ));
        }
        if e.generations > 100 || e.refine_sweeps > 100 || e.retries > 10 {
            return Err(format!(
                "vision config: `vision.estimator`: generations {} (max 100), refine_sweeps {} (max 100), retries {} (max 10) out of range",
                e.generations, e.refine_sweeps, e.retries
            ));
        }
        if !(e.retry_below.is_finite() && (0.0..=1.0).contains(&e.retry_below)) {
            return bad("estimator.retry_below", e.retry_below, "must be in [0, 1]");
        }
        if !(e.min_quality.is_finite() && (0.0..1.0).contains(&e.min_quality)) {
            return bad("estimator.min_quality", e.min_quality, "must be in [0, 1)");
        }
        if !(e.min_radius_px.is_finite() && e.min_radius_px >= 0.5) {
            return bad(
                "estimator.min_radius_px",
                e.min_radius_px,
                "must be >= 0.5 pixels",
            );
        }
        self.course.validate()
    }
}
