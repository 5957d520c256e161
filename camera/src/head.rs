//! The head camera as part of the simulated world: what it shows from the head's true pose.
//! The plant renders with it (on a thread of its own) and the in-process runner does the same;
//! nothing on the estimator's side ever holds one.

use common::msg::{encoding, FrameHeader};
use nalgebra::Isometry3;

use crate::config::CameraConfig;
use crate::course::{Course, CourseConfig};
use crate::image::{Image, ImageError, ImageViewMut};
use crate::pinhole::{Camera, Mount};
use crate::render::{Noise, Renderer};
use crate::scene::Stage;

/// The simulated head camera and the world in front of it.
#[derive(Debug, Clone)]
pub struct HeadCamera {
    camera: Camera,
    /// The robot's calibration of the mount (sent in every frame header).
    nominal: Mount,
    /// Where the camera really sits: the nominal mount with `camera.mount_error_*`
    /// applied, an error the estimator is not told about.
    actual: Mount,
    noise_sigma: f64,
    seed: u64,
    scene: Stage,
    renderer: Renderer,
    image: Image,
}

impl HeadCamera {
    /// The camera of `cfg` looking at the course of `course` placed at `reference_in_world`
    /// (W_T_R of the `[scene]`); `cfg.seed` seeds the sensor noise (per frame, with the
    /// state's sequence number).
    pub fn new(
        cfg: &CameraConfig,
        course: &CourseConfig,
        reference_in_world: &Isometry3<f64>,
    ) -> Self {
        let camera = cfg.model();
        let scene = Course::new(course).scene(reference_in_world);
        Self {
            camera,
            nominal: cfg.nominal_mount(),
            actual: cfg.true_mount(),
            noise_sigma: cfg.noise_sigma,
            seed: cfg.seed,
            scene,
            renderer: Renderer::new(camera),
            image: Image::new(cfg.width, cfg.height),
        }
    }

    /// The camera model.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The rendered world.
    pub fn scene(&self) -> &Stage {
        &self.scene
    }

    /// The rendered world, to change it (occluders, knocked-over markers in tests).
    pub fn scene_mut(&mut self) -> &mut Stage {
        &mut self.scene
    }

    /// Bytes of one frame's pixels (RGB8, no row padding).
    pub fn frame_bytes(&self) -> usize {
        3 * self.camera.pixels()
    }

    /// Renders the view from the head at `head_in_world` (W_T_H, the true pose) for state
    /// `state_seq` into `out` (e.g. a loaned shared-memory sample); an error if `out` is not
    /// of the camera's size.
    pub fn render_into(
        &mut self,
        head_in_world: &Isometry3<f64>,
        state_seq: u64,
        out: &mut ImageViewMut,
    ) -> Result<(), ImageError> {
        let noise = (self.noise_sigma > 0.0).then(|| Noise {
            sigma: self.noise_sigma,
            seed: self.seed ^ state_seq.wrapping_mul(0x9E37_79B9_7F4A_7C15),
        });
        let cam_in_world = self.actual.camera_in_world(head_in_world);
        self.renderer.render(&self.scene, &cam_in_world, noise, out)
    }

    /// Renders as [`HeadCamera::render_into`] into the internal image, and returns it.
    pub fn render(&mut self, head_in_world: &Isometry3<f64>, state_seq: u64) -> &Image {
        let mut image = std::mem::replace(&mut self.image, Image::new(0, 0));
        // The internal image is of the camera's size: this cannot fail.
        let _ = self.render_into(head_in_world, state_seq, &mut image.view_mut());
        self.image = image;
        &self.image
    }

    /// The last rendered image.
    pub fn image(&self) -> &Image {
        &self.image
    }

    /// The header fields this camera knows: size, encoding, intrinsics and the nominal mount
    /// (sequence numbers and stamps are the caller's).
    pub fn header(&self) -> FrameHeader {
        let c = &self.camera;
        let m = self.nominal.camera_in_head;
        let q = m.rotation.quaternion();
        FrameHeader {
            width: c.width,
            height: c.height,
            stride: 3 * c.width,
            encoding: encoding::RGB8,
            intrinsics: [c.fx, c.fy, c.cx, c.cy],
            mount_position: m.translation.vector.into(),
            mount_orientation: [q.w, q.i, q.j, q.k],
            ..FrameHeader::default()
        }
    }
}
