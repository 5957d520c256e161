//! The head camera: renders a known target from the head pose and estimates ψ(t), the pose
//! of the target seen from the head camera, from the image alone by model-based matching.
//!
//! - [`camera`]: pinhole intrinsics, the camera mounting on the head, frame conventions
//!   (world and head: x forward, y left, z up; camera: OpenCV optical frame, +z along the
//!   view, x right, y down).
//! - [`scene`]: the target (a marker of six coloured spheres), floor, wall, occluders.
//! - [`course`]: the markers along the walking path, placed in the reference frame Σ_R.
//! - [`relocate`]: markers found from scratch by their colours (re-acquisition of a course).
//! - [`pipeline`]: ψ from the image — render at the true head pose, estimate, compose.
//! - [`render`](mod@render): a z-buffer renderer with Lambert shading and optional sensor noise.
//! - [`image`]: the RGB8 image and PNG output.
//! - [`trajectory`]: synthetic head motions (walking, still) for tests and the benchmark.
//! - [`estimate`]: the "1-step GA" estimator in the style of the paper's group (a population
//!   of pose hypotheses carried from frame to frame, fitness from projected surface points
//!   and a background strip), followed by a local refinement.
//!
//! Everything here is pure: no IPC, no clock. Randomness comes from seeded
//! [`common::SplitMix64`] generators, so the same seed and images give bit-identical results.

#![warn(missing_docs)]

pub mod camera;
pub mod config;
pub mod course;
pub mod estimate;
pub mod image;
pub mod node;
pub mod pipeline;
pub mod relocate;
pub mod render;
pub mod scene;
pub mod trajectory;
pub mod truth;

pub use camera::{Camera, Mount};
pub use config::{CameraConfig, EstimatorSettings, Source, VisionConfig};
pub use course::{Course, CourseConfig};
pub use estimate::{Estimate, Estimator, EstimatorConfig, InvalidReason};
pub use image::Image;
pub use pipeline::{frame_every, CameraSource, PsiErrorStats, PsiRecord, PsiSource};
pub use render::{render, Noise, Renderer};
pub use scene::{Scene, Sphere, Target};

/// A head pose estimate as it goes on the wire: position in m and orientation as a unit
/// quaternion (w, x, y, z), both of the target frame Σ_R seen from the head camera frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseEstimate {
    /// Target position in the camera frame, m.
    pub position: [f64; 3],
    /// Target orientation in the camera frame, unit quaternion (w, x, y, z).
    pub orientation: [f64; 4],
}

impl From<&Estimate> for PoseEstimate {
    fn from(e: &Estimate) -> Self {
        Self {
            position: e.position(),
            orientation: e.quaternion_wxyz(),
        }
    }
}
