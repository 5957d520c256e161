//! The head camera: renders a known target from the head pose and estimates ψ(t) from the
//! image alone by model-based matching (lands with the vision issue).
//!
//! So far: the pinhole camera and its mount ([`camera`]), the scene with the sphere marker
//! ([`scene`]), a z-buffer renderer with sensor noise ([`render`]) and RGB8 images saved as
//! PNG ([`image`]). The estimator is still to come; this crate names the pose it will
//! produce.

#![warn(missing_docs)]

pub mod camera;
pub mod image;
pub mod render;
pub mod scene;

pub use camera::{Camera, Mount};
pub use image::Image;
pub use render::{render, Noise, Renderer};
pub use scene::{Scene, Sphere, Target};

/// A head pose estimate: position in m and orientation as a unit quaternion (w, x, y, z),
/// both of the target frame Σ_R seen from the head camera frame Σ_H.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseEstimate {
    /// Target position in the camera frame, m.
    pub position: [f64; 3],
    /// Target orientation in the camera frame, unit quaternion (w, x, y, z).
    pub orientation: [f64; 4],
}
