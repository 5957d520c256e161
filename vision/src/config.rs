//! The `[estimator]` section of the run configuration, read by the vision process (and the
//! in-process runner's camera): which estimator turns the images into ψ, its settings, where
//! the head is believed to start, and the plausibility gate. (Until the estimator seam these
//! keys were `vision.estimator.*` — now `estimator.ga.*` —, `vision.start_head`,
//! `vision.max_head_speed`, `vision.threads` and the estimator's half of `vision.seed`.)
//!
//! The camera the images come from is the `[camera]` section ([`camera::CameraConfig`], the
//! plant's); the course the estimator matches is the `[course]` section
//! ([`camera::CourseConfig`], the world, read by both).

use serde::{Deserialize, Serialize};

use crate::estimate::GaSettings;
use crate::pnp::PnpSettings;

/// Which estimator turns an image into a pose ([`crate::PoseEstimator`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum EstimatorKind {
    /// Model-based matching of the rendered spheres by a GA and a pattern search
    /// ([`crate::Estimator`]), settings `[estimator.ga]`.
    #[default]
    Ga,
    /// Blobs of the marker colours matched to the surveyed map by the prior, and the pose
    /// from them by Gauss–Newton/Levenberg–Marquardt on the reprojection error
    /// ([`crate::pnp::PnpEstimator`]), settings `[estimator.pnp]`.
    Pnp,
}

impl EstimatorKind {
    /// The name in the config (`ga`, `pnp`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Ga => "ga",
            Self::Pnp => "pnp",
        }
    }
}

/// The `[estimator]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorSection {
    /// Which estimator (`"ga"`, `"pnp"`).
    pub kind: EstimatorKind,
    /// The GA's search effort and acceptance (`kind = "ga"`).
    pub ga: GaSettings,
    /// The PnP estimator's gates and acceptance (`kind = "pnp"`).
    pub pnp: PnpSettings,
    /// Seed of the estimator's randomness (the GA's; the PnP estimator has none).
    pub seed: u64,
    /// Where the head is believed to be at the start, world frame, m (head upright, looking
    /// along +x): the prior of the first frame only, a documented starting place like a
    /// robot's home position. Everything after comes from the images.
    pub start_head: [f64; 3],
    /// Fastest plausible head motion, m/s: a valid estimate farther than
    /// `2 cm + max_head_speed · Δt` from the previous valid one (within 0.1 s) is marked
    /// `Implausible`.
    pub max_head_speed: f64,
    /// Threads the GA works on one frame with, the calling one included: each fitness
    /// evaluation scores the pose's spheres in parts on this many (`vision::par::Team`,
    /// helpers that spin 100 µs after a job, then sleep). 1: the calling thread alone. ψ is
    /// the same, bit for bit, for any value. 0 (the default): automatic, see
    /// [`EstimatorSection::resolved_threads`]. 0..=8.
    pub threads: usize,
}

impl Default for EstimatorSection {
    fn default() -> Self {
        Self {
            kind: EstimatorKind::Ga,
            ga: GaSettings::default(),
            pnp: PnpSettings::default(),
            seed: 1,
            start_head: [0.0, 0.0, 1.57],
            max_head_speed: 2.0,
            threads: 0,
        }
    }
}

impl EstimatorSection {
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

    /// Check the values; the error names the key (`estimator.…`).
    pub fn validate(&self) -> Result<(), String> {
        let bad = |key: &str, v: f64, e: &str| {
            Err(format!("estimator config: `estimator.{key}` = {v}: {e}"))
        };
        for (k, v) in [
            ("start_head[0]", self.start_head[0]),
            ("start_head[1]", self.start_head[1]),
            ("start_head[2]", self.start_head[2]),
        ] {
            if !v.is_finite() {
                return bad(k, v, "must be finite");
            }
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
        self.ga.validate()?;
        self.pnp.validate()
    }
}

pub use camera::config::CAMERA_RATE_HZ;
