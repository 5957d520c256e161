//! The pinhole camera and how it is mounted on the head.
//!
//! # Frames
//! - **World** Σ_W: x forward, y left, z up, floor at z = 0 (same as the plant).
//! - **Head** Σ_H: fixed to the head link, same axis convention as the world when the robot
//!   stands upright and looks ahead: x forward (the viewing direction), y left, z up.
//! - **Camera** Σ_C (optical, OpenCV style): origin at the centre of projection, +z along the
//!   optical axis (the viewing direction), +x to the right in the image, +y down in the image.
//!
//! A [`Mount`] is the pose of Σ_C in Σ_H. The default mount puts the optical centre at the
//! head origin and the optical axis along +x_H, i.e. x_C = −y_H, y_C = −z_H, z_C = +x_H.
//!
//! # Pixels
//! Pixel (i, j) is column i (0 at the left), row j (0 at the top); its centre is at the image
//! coordinates (u, v) = (i, j), so a camera-frame point p projects to
//! u = fx·p.x/p.z + cx, v = fy·p.y/p.z + cy.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Pinhole intrinsics and resolution. Focal lengths and principal point are in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Horizontal focal length, pixels.
    pub fx: f64,
    /// Vertical focal length, pixels.
    pub fy: f64,
    /// Principal point, column, pixels (pixel centres are at integer coordinates).
    pub cx: f64,
    /// Principal point, row, pixels.
    pub cy: f64,
}

impl Camera {
    /// Square pixels, principal point at the image centre, horizontal field of view
    /// `hfov_deg` degrees.
    pub fn with_hfov(width: u32, height: u32, hfov_deg: f64) -> Self {
        let fx = 0.5 * f64::from(width) / (0.5 * hfov_deg.to_radians()).tan();
        Self {
            width,
            height,
            fx,
            fy: fx,
            cx: 0.5 * f64::from(width) - 0.5,
            cy: 0.5 * f64::from(height) - 0.5,
        }
    }

    /// Project a point given in the camera frame (m) to image coordinates (u, v) in pixels.
    /// `None` if the point is not in front of the camera (z ≤ 1 mm).
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64)> {
        (p.z > 1e-3).then(|| (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }

    /// Whether image coordinates (u, v) lie on the image (within the outer pixel borders).
    pub fn contains(&self, u: f64, v: f64) -> bool {
        u >= -0.5
            && v >= -0.5
            && u < f64::from(self.width) - 0.5
            && v < f64::from(self.height) - 0.5
    }

    /// Number of pixels, width × height.
    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

/// Rotation taking optical-frame coordinates to head-frame coordinates for a camera that
/// looks along +x_H with its image upright: columns are x_C = −y_H, y_C = −z_H, z_C = +x_H.
pub fn optical_in_head() -> UnitQuaternion<f64> {
    let m = Matrix3::new(
        0.0, 0.0, 1.0, //
        -1.0, 0.0, 0.0, //
        0.0, -1.0, 0.0,
    );
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

/// Where the camera sits on the head: the pose of the camera frame Σ_C in the head frame Σ_H.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mount {
    /// Pose of Σ_C in Σ_H (translation in m).
    pub camera_in_head: Isometry3<f64>,
}

impl Default for Mount {
    /// Optical centre at the head origin, looking along +x_H, no tilt.
    fn default() -> Self {
        Self::new(Vector3::zeros(), 0.0)
    }
}

impl Mount {
    /// Optical centre at `offset` (m, in Σ_H), looking along +x_H pitched down by
    /// `tilt_down` rad (a rotation about +y_H).
    pub fn new(offset: Vector3<f64>, tilt_down: f64) -> Self {
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), tilt_down);
        Self {
            camera_in_head: Isometry3::from_parts(
                Translation3::from(offset),
                tilt * optical_in_head(),
            ),
        }
    }

    /// Pose of Σ_C in the world given the head pose in the world.
    pub fn camera_in_world(&self, head_in_world: &Isometry3<f64>) -> Isometry3<f64> {
        head_in_world * self.camera_in_head
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_mount_looks_forward_with_image_upright() {
        let cam = Mount::default().camera_in_world(&Isometry3::identity());
        let ahead_in_cam = cam.inverse() * Point3::new(2.0, 0.0, 0.0);
        assert!((ahead_in_cam.coords - Vector3::new(0.0, 0.0, 2.0)).norm() < 1e-12);
        // Left in the world is to the left (−x) in the image, up is up (−y).
        let left = cam.inverse() * Point3::new(2.0, 0.5, 0.0);
        let up = cam.inverse() * Point3::new(2.0, 0.0, 0.5);
        assert!(left.x < 0.0 && up.y < 0.0);
    }

    #[test]
    fn principal_point_projects_to_the_centre() {
        let c = Camera::with_hfov(320, 240, 60.0);
        let (u, v) = c.project(&Point3::new(0.0, 0.0, 1.0)).expect("in front");
        assert_eq!((u, v), (159.5, 119.5));
        assert!((c.fx - 277.128).abs() < 1e-3);
    }
}
