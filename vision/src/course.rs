//! A course of markers along the walking path, and which one the camera should track.
//!
//! The robot walks about 21 m in 100 steps, so a single marker ahead of it is passed after a
//! few steps. The course is a row of markers of the same geometry ([`crate::Target::coded`]) on
//! posts beside the path, alternately left and right, each at a known, surveyed placement
//! Σ_Mk in the **reference target frame** Σ_R (the `[scene]` target; ψ is always the head's
//! pose in Σ_R). The camera measures the pose of one marker at a time, Mk_T_C, and ψ follows
//! through the known placement: R_T_H = R_T_Mk · Mk_T_C · C_T_H. This is a landmark map, as
//! a robot with a camera in a room with several known fiducials would use; no marker stands
//! on the path, so the robot never walks through one.
//!
//! Which marker: each marker carries a colour code (the standard marker's six colours shifted
//! by k mod 6 over its spheres, so neighbours differ at every sphere), and the one to track is
//! chosen by prediction (data association) — from the last valid ψ, each marker's pose in the camera is predicted,
//! and the tracker stays on its marker while that is well inside the image, otherwise hands
//! over to the nearest marker that is (and is not seen too obliquely). Markers are 1.5 m apart
//! and the head moves a few mm per frame, so the prediction is never ambiguous.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::camera::{Camera, Mount};
use crate::scene::{Scene, Target};

/// `[vision.course]`: the markers, placed in Σ_R (x along the path, y left, z up).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CourseConfig {
    /// Number of markers.
    pub count: usize,
    /// x of the first marker in Σ_R, m.
    pub first: f64,
    /// Distance between consecutive markers along x_R, m.
    pub spacing: f64,
    /// Lateral distance |y| of each marker from the path's centre line, m; the first is on
    /// the left (+y), then they alternate.
    pub lateral: f64,
    /// Height of the markers' origins above Σ_R's, m.
    pub height: f64,
    /// Each marker is turned about z to face a point on the centre line this far before it,
    /// m, so that it is seen squarely when it is tracked (0: all face along −x_R).
    pub face_from: f64,
    /// Size of each marker relative to the standard marker (about 30 cm across, spheres of
    /// 2.5–3.5 cm radius; see [`Target::standard`]).
    pub marker_scale: f64,
}

impl Default for CourseConfig {
    fn default() -> Self {
        Self {
            count: 16,
            first: 0.0,
            spacing: 1.5,
            lateral: 0.4,
            height: 0.0,
            face_from: 1.5,
            marker_scale: 1.0,
        }
    }
}

impl CourseConfig {
    /// Check the values.
    pub fn validate(&self) -> Result<(), String> {
        let bad = |key: &str, v: f64, e: &str| {
            Err(format!("vision config: `vision.course.{key}` = {v}: {e}"))
        };
        if self.count == 0 || self.count > 1000 {
            return Err(format!(
                "vision config: `vision.course.count` = {}: must be 1..=1000",
                self.count
            ));
        }
        for (k, v) in [
            ("first", self.first),
            ("lateral", self.lateral),
            ("height", self.height),
        ] {
            if !v.is_finite() {
                return bad(k, v, "must be finite");
            }
        }
        if !(self.spacing.is_finite() && (self.spacing > 0.5 || self.count == 1)) {
            return bad(
                "spacing",
                self.spacing,
                "must be > 0.5 m (markers must not overlap)",
            );
        }
        if !(self.marker_scale.is_finite() && self.marker_scale > 0.1 && self.marker_scale < 10.0) {
            return bad("marker_scale", self.marker_scale, "must be in (0.1, 10)");
        }
        if !(self.face_from.is_finite() && self.face_from >= 0.0) {
            return bad("face_from", self.face_from, "must be >= 0 m");
        }
        Ok(())
    }
}

/// The marker placements R_T_Mk (translation in m, in Σ_R).
#[derive(Debug, Clone, PartialEq)]
pub struct Course {
    /// Pose of each marker's frame in Σ_R.
    pub markers: Vec<Isometry3<f64>>,
    /// The marker model of each placement (the same geometry, colour code k mod 6).
    pub targets: Vec<Target>,
}

/// A marker's predicted view: its frame in the camera, and how well it sits in the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Predicted pose of Σ_Mk in Σ_C (translation in m).
    pub marker_in_camera: Isometry3<f64>,
    /// Smallest distance of a sphere's projected disk from the image border, pixels
    /// (negative: partly outside; `-inf`: behind the camera).
    pub margin_px: f64,
    /// Distance from the camera to the marker origin, m.
    pub distance: f64,
    /// Angle between the marker's facing direction (−x_M) and the direction to the camera, rad.
    pub obliquity: f64,
}

impl Course {
    /// The placements of `cfg`.
    pub fn new(cfg: &CourseConfig) -> Self {
        let markers = (0..cfg.count)
            .map(|k| {
                let x = cfg.first + k as f64 * cfg.spacing;
                let y = if k % 2 == 0 {
                    cfg.lateral
                } else {
                    -cfg.lateral
                };
                let yaw = if cfg.face_from > 0.0 {
                    y.atan2(cfg.face_from)
                } else {
                    0.0
                };
                Isometry3::from_parts(
                    Translation3::new(x, y, cfg.height),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
                )
            })
            .collect();
        Self {
            markers,
            targets: (0..cfg.count)
                .map(|k| Target::coded(cfg.marker_scale, k))
                .collect(),
        }
    }

    /// The rendered world: the standard scene with a marker at every placement (Σ_R at
    /// `reference_in_world`), the wall 3 m beyond the last marker.
    pub fn scene(&self, reference_in_world: &Isometry3<f64>) -> Scene {
        let mut placements = self
            .markers
            .iter()
            .zip(&self.targets)
            .map(|(m, t)| (reference_in_world * m, t.clone()));
        let (first, target) = placements
            .next()
            .unwrap_or((*reference_in_world, Target::standard()));
        let mut scene = Scene::standard(first);
        scene.target = target;
        scene.more_targets = placements.collect();
        let far = scene
            .placements()
            .map(|(p, _)| p.translation.x)
            .fold(f64::MIN, f64::max);
        scene.wall.x = far + 3.0;
        scene
    }

    /// The predicted view of marker `k` from a head at `head_in_reference` (R_T_H).
    pub fn view(
        &self,
        k: usize,
        head_in_reference: &Isometry3<f64>,
        mount: &Mount,
        camera: &Camera,
    ) -> View {
        let target = &self.targets[k];
        let cam_in_r = head_in_reference * mount.camera_in_head;
        let m_in_c = cam_in_r.inverse() * self.markers[k];
        let mut margin = f64::INFINITY;
        for s in &target.spheres {
            let c = m_in_c * s.centre;
            let Some((u, v)) = camera.project(&c).filter(|_| c.z > 0.1) else {
                margin = f64::NEG_INFINITY;
                break;
            };
            let r = camera.fx * s.radius / c.z;
            let (w, h) = (f64::from(camera.width), f64::from(camera.height));
            margin = margin.min((u - r).min(w - 1.0 - u - r).min(v - r).min(h - 1.0 - v - r));
        }
        let to_cam = (cam_in_r.translation.vector - self.markers[k].translation.vector)
            .try_normalize(1e-9)
            .unwrap_or_else(Vector3::x);
        let facing = self.markers[k].rotation * -Vector3::x();
        View {
            marker_in_camera: m_in_c,
            margin_px: margin,
            distance: (m_in_c * Point3::origin()).coords.norm(),
            obliquity: facing.dot(&to_cam).clamp(-1.0, 1.0).acos(),
        }
    }

    /// The marker to track from a head believed at `head_in_reference`: `current` while it
    /// stays at least `keep_px` inside the image, nearer than 0.5 m never; otherwise the
    /// nearest marker at least `2 · keep_px` inside and seen within 60° of square. Returns
    /// `current` when no marker qualifies.
    pub fn select(
        &self,
        current: usize,
        head_in_reference: &Isometry3<f64>,
        mount: &Mount,
        camera: &Camera,
        keep_px: f64,
    ) -> usize {
        let ok = |v: &View, px: f64| {
            v.margin_px >= px && v.distance >= 0.5 && v.obliquity < 60f64.to_radians()
        };
        if current < self.markers.len()
            && ok(
                &self.view(current, head_in_reference, mount, camera),
                keep_px,
            )
        {
            return current;
        }
        (0..self.markers.len())
            .map(|k| (k, self.view(k, head_in_reference, mount, camera)))
            .filter(|(_, v)| ok(v, 2.0 * keep_px))
            .min_by(|a, b| a.1.distance.total_cmp(&b.1.distance))
            .map_or(current, |(k, _)| k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markers_alternate_beside_the_path_and_are_handed_over_as_the_head_walks() {
        let course = Course::new(&CourseConfig::default());
        assert_eq!(course.markers.len(), 16);
        assert!(course.markers[0].translation.y > 0.0 && course.markers[1].translation.y < 0.0);
        let cam = Camera::with_hfov(320, 240, 60.0);
        let mount = Mount::default();
        // Σ_R at head height 1.5 m ahead of the start: walk the head along x_R.
        let mut current = 0;
        let mut seen = vec![];
        for i in 0..200 {
            let head = Isometry3::translation(-1.5 + 0.1 * f64::from(i), 0.0, 0.05);
            current = course.select(current, &head, &mount, &cam, 10.0);
            let v = course.view(current, &head, &mount, &cam);
            assert!(v.margin_px >= 10.0, "at {i}: marker {current} {v:?}");
            if seen.last() != Some(&current) {
                seen.push(current);
            }
        }
        assert!(seen.len() >= 12, "{seen:?}");
        assert_eq!(seen, (0..seen.len()).collect::<Vec<_>>());
    }
}
