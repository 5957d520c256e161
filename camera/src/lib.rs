//! The simulated head camera and the world it sees, shared by the plant (which renders the
//! camera's frames, part of the simulated world) and the vision process (whose estimator
//! models the same camera and the surveyed course).
//!
//! - [`pinhole`]: pinhole intrinsics, the camera mounting on the head, frame conventions
//!   (world and head: x forward, y left, z up; camera: OpenCV optical frame, +z along the
//!   view, x right, y down).
//! - [`scene`]: the rendered world: markers of coloured spheres, floor, wall, posts.
//! - [`course`]: the markers along the walking path, placed in the reference frame Σ_R.
//! - [`render`](mod@render): a z-buffer renderer with Lambert shading and sensor noise.
//! - [`image`]: RGB8 images and PNG output.
//! - [`head`]: the head camera in the simulated world (what the plant renders with).
//! - [`config`]: the `[camera]` section (source, rate, intrinsics, mount, noise), the
//!   plant's; the `[course]` section is [`course::CourseConfig`] (the world: the plant renders
//!   it, the estimator takes it as its surveyed map).
//!
//! Everything here is pure: no IPC, no clock.

pub mod config;
pub mod course;
pub mod head;
pub mod image;
pub mod pinhole;
pub mod render;
pub mod scene;

pub use config::{CameraConfig, Source};
pub use course::{Course, CourseConfig};
pub use head::{Calibration, HeadCamera};
pub use image::Image;
pub use pinhole::{Camera, Mount};
pub use render::{render, Noise, Renderer};
pub use scene::{Sphere, Stage, Target};
