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

/// What an estimator knows of the camera: its pinhole model and its nominal mount in Σ_H
/// (the robot's calibration, never the mount error). Every frame header carries it, as a real
/// camera driver publishes its camera info; [`Calibration::of_frame`] reads it back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// Image size and intrinsics.
    pub camera: Camera,
    /// The nominal mount: the optical frame Σ_C in Σ_H.
    pub mount: Mount,
}

impl Calibration {
    /// The calibration a frame's header carries: its size, intrinsics (fx, fy, cx, cy px)
    /// and nominal mount. An error names the field that is not finite, positive or a unit
    /// quaternion.
    pub fn of_frame(h: &FrameHeader) -> Result<Self, String> {
        let [fx, fy, cx, cy] = h.intrinsics;
        if h.width == 0 || h.height == 0 {
            return Err(format!("frame {}: size {}×{}", h.seq, h.width, h.height));
        }
        let pinhole = fx > 0.0 && fy > 0.0 && [fx, fy, cx, cy].iter().all(|v| v.is_finite());
        if !pinhole {
            return Err(format!(
                "frame {}: intrinsics fx, fy, cx, cy = {:?} px are not a pinhole camera",
                h.seq, h.intrinsics
            ));
        }
        let [w, x, y, z] = h.mount_orientation;
        let q = nalgebra::Quaternion::new(w, x, y, z);
        if !h.mount_position.iter().all(|v| v.is_finite()) || (q.norm() - 1.0).abs() > 1e-6 {
            return Err(format!(
                "frame {}: mount position {:?} m, orientation {:?} is not a pose (unit quaternion \
                 [w, x, y, z])",
                h.seq, h.mount_position, h.mount_orientation
            ));
        }
        Ok(Self {
            camera: Camera {
                width: h.width,
                height: h.height,
                fx,
                fy,
                cx,
                cy,
            },
            mount: Mount {
                camera_in_head: Isometry3::from_parts(
                    nalgebra::Translation3::from(nalgebra::Vector3::from(h.mount_position)),
                    // As sent when it is unit to the last bits (the plant's own), so that the
                    // estimator's numbers are the ones of the camera's own mount.
                    if (q.norm() - 1.0).abs() < 1e-12 {
                        nalgebra::UnitQuaternion::new_unchecked(q)
                    } else {
                        nalgebra::UnitQuaternion::new_normalize(q)
                    },
                ),
            },
        })
    }
}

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
        let scene = Course::new(course).scene(reference_in_world, &cfg.missing_markers);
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

    /// The calibration this camera publishes in its headers.
    pub fn calibration(&self) -> Calibration {
        Calibration {
            camera: self.camera,
            mount: self.nominal,
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_header_gives_back_the_cameras_calibration_and_bad_fields_are_named() {
        let cfg = CameraConfig {
            offset: [0.03, 0.0, 0.05],
            tilt_down_deg: 12.0,
            mount_error_deg: [0.0, 3.0, 0.0],
            ..CameraConfig::default()
        };
        let head = HeadCamera::new(&cfg, &CourseConfig::default(), &Isometry3::identity());
        let h = head.header();
        // Bit for bit the nominal mount, never the true one.
        assert_eq!(Calibration::of_frame(&h), Ok(head.calibration()));
        assert_ne!(head.calibration().mount, cfg.true_mount());
        let mut bad = h;
        bad.intrinsics[2] = f64::NAN;
        let e = Calibration::of_frame(&bad).expect_err("NaN cx");
        assert!(e.contains("intrinsics"), "{e}");
        let mut bad = h;
        bad.mount_orientation = [2.0, 0.0, 0.0, 0.0];
        let e = Calibration::of_frame(&bad).expect_err("not unit");
        assert!(e.contains("unit quaternion"), "{e}");
        let mut bad = h;
        bad.width = 0;
        assert!(Calibration::of_frame(&bad).is_err());
    }
}
