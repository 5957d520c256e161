//! The vision process's side of the head camera: ψ(t), the head's pose in the reference
//! frame Σ_R, from the camera's images alone by model-based matching.
//!
//! - [`estimator`]: the seam, [`PoseEstimator`]: what turns an image into the pose of the
//!   course in the camera; [`config`]: the `[estimator]` section that picks one by name.
//! - [`estimate`]: the "1-step GA" estimator in the style of the paper's group (a population
//!   of pose hypotheses carried from frame to frame, fitness from projected surface points
//!   and a background strip), followed by a local refinement; [`estimate::acquire`] finds
//!   markers from scratch by their colours (re-acquisition).
//! - [`pnp`]: the second estimator: blobs of the marker colours, matched to the surveyed
//!   map by the prior, and the pose by Gauss–Newton on their reprojection.
//! - [`pipeline`]: the [`Tracker`]: ψ from frame after frame (tracking, re-acquisition,
//!   plausibility), and the evaluation helpers ([`PsiErrorStats`]).
//! - [`trajectory`]: synthetic head motions (walking, still) for tests and the benchmark.
//! - [`par`]: the small persistent team of threads the estimator splits one frame's work
//!   over (bit-identical results for any team size).
//! - [`node`]: the vision process: frames in over shared memory, ψ out.
//! - [`resume`]: the last valid ψ, saved so that a vision process started mid-run resumes.
//!
//! The camera model, the course and the renderer are the [`camera`] crate's, shared with the
//! plant, which renders the frames. Everything but [`node`] is pure: no IPC, no clock.
//! Randomness comes from seeded [`common::SplitMix64`] generators, so the same seed and
//! images give bit-identical results.

#![warn(missing_docs)]

pub mod config;
pub mod estimate;
pub mod estimator;
pub mod node;
pub mod par;
pub mod pipeline;
pub mod pnp;
pub mod resume;
pub mod trajectory;

pub use camera::config::{CameraConfig, Source};
pub use camera::image::{ImageError, ImageView, ImageViewMut};
pub use camera::{
    Camera, Course, CourseConfig, Image, Mount, Noise, Renderer, Sphere, Stage, Target,
};
pub use config::{EstimatorKind, EstimatorSection};
pub use estimate::{Estimate, Estimator, EstimatorConfig, GaSettings, InvalidReason, Work};
pub use estimator::PoseEstimator;
pub use pipeline::{psi_error, InProcessCamera, PsiErrorStats, PsiRecord, Tracker, TrackerWork};
