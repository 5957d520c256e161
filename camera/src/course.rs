//! A course of markers along the walking path: the landmark map the head camera sees.
//!
//! The robot walks about 24 m in 100 steps, so a single marker ahead of it is passed after a
//! few steps, and the course must reach past where the walk ends (the default, 36 stations
//! over 52.5 m, covers 100 steps at 0.5 m/s with room to spare; the runner refuses a course
//! that ends before the run could, see `biped::RunConfig::validate`). The course is a row of markers of the same geometry ([`crate::Target::coded`]) on
//! posts beside the path, by default a pair at every station (one left, one right), each at a
//! known, surveyed placement Σ_Mk in the **reference target frame** Σ_R (the `[scene]`
//! target; ψ is always the head's pose in Σ_R). No marker stands on the path, so the robot
//! never walks through one.
//!
//! The estimator matches the whole map at once ([`Course::model`]: every sphere of every
//! marker, placed in Σ_R), so the pose it finds is Σ_R in the camera directly and ψ follows
//! as R_T_H = (C_T_R)⁻¹ · C_T_H. Whichever markers are in view take part; as the robot walks
//! they come and go without a hand-over. The markers carry colour codes (the standard
//! marker's six colours shifted by k mod 6 over its spheres, so neighbours differ at every
//! sphere), so a hypothesis shifted by one marker does not match. Pairs are needed because
//! the head yaws by ±40° with the trunk's twist while the half field of view is 30°: a
//! single alternating row leaves stretches where the head looks away from every marker.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::pinhole::{Camera, Mount};
use crate::scene::{Stage, Target};

/// `[course]`: the markers, placed in Σ_R (x along the path, y left, z up).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CourseConfig {
    /// Number of markers (with `both_sides`, two per station). Default 72: 36 stations,
    /// x_R = 0 … 52.5 m.
    pub count: usize,
    /// x of the first marker in Σ_R, m.
    pub first: f64,
    /// Distance between consecutive markers along x_R, m.
    pub spacing: f64,
    /// Lateral distance |y| of each marker from the path's centre line, m; the first is on
    /// the left (+y), then they alternate (or, with `both_sides`, pair up). Default 0.8 m:
    /// nearer, the head passes a marker so closely that it fills the view, cut by the border.
    pub lateral: f64,
    /// A marker on each side at every station (markers 2j left and 2j + 1 right, both at
    /// x = first + j · spacing), so that one is in view whichever way the head yaws; else
    /// one marker per station, alternately left and right.
    pub both_sides: bool,
    /// Height of the markers' origins above Σ_R's, m.
    pub height: f64,
    /// Each marker is turned about z to face a point on the centre line this far before it,
    /// m, so that it is seen squarely when it is tracked (0: all face along −x_R).
    pub face_from: f64,
    /// Size of each marker relative to the standard marker (about 30 cm across, spheres of
    /// 2.5–3.5 cm radius; see [`Target::standard`]). Default 2: 60 cm markers, so that the
    /// nearest, 1.5–3 m away, span 50–110 pixels of a 320-pixel image.
    pub marker_scale: f64,
}

impl Default for CourseConfig {
    fn default() -> Self {
        Self {
            count: 72,
            first: 0.0,
            spacing: 1.5,
            lateral: 0.8,
            both_sides: true,
            height: 0.0,
            face_from: 1.5,
            marker_scale: 2.0,
        }
    }
}

impl CourseConfig {
    /// Number of stations (x positions along the path).
    pub fn stations(&self) -> usize {
        if self.both_sides {
            self.count.div_ceil(2)
        } else {
            self.count
        }
    }

    /// x_R of the last station, m: beyond it there is nothing left to see ahead.
    pub fn last_x(&self) -> f64 {
        self.first + self.stations().saturating_sub(1) as f64 * self.spacing
    }

    /// Check the values.
    pub fn validate(&self) -> Result<(), String> {
        let bad =
            |key: &str, v: f64, e: &str| Err(format!("course config: `course.{key}` = {v}: {e}"));
        if self.count == 0 || self.count > 1000 {
            return Err(format!(
                "course config: `course.count` = {}: must be 1..=1000",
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
                let station = if cfg.both_sides { k / 2 } else { k };
                let x = cfg.first + station as f64 * cfg.spacing;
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

    /// The whole map as one rigid model in Σ_R: every marker's spheres placed by its
    /// R_T_Mk, marker by marker.
    pub fn model(&self) -> Target {
        Target {
            spheres: self
                .markers
                .iter()
                .zip(&self.targets)
                .flat_map(|(m, t)| {
                    t.spheres.iter().map(move |s| crate::Sphere {
                        centre: m * s.centre,
                        ..*s
                    })
                })
                .collect(),
        }
    }

    /// The rendered world: the standard scene with a marker at every placement but the
    /// `missing` ones (knocked over; Σ_R at `reference_in_world`), the wall 3 m beyond the
    /// last marker.
    pub fn scene(&self, reference_in_world: &Isometry3<f64>, missing: &[usize]) -> Stage {
        let mut placements = self
            .markers
            .iter()
            .zip(&self.targets)
            .enumerate()
            .filter(|(k, _)| !missing.contains(k))
            .map(|(_, (m, t))| (reference_in_world * m, t.clone()));
        let (first, target) = placements
            .next()
            .unwrap_or((*reference_in_world, Target::standard()));
        let mut scene = Stage::standard(first);
        scene.target = target;
        scene.more_targets = placements.collect();
        let far = self
            .markers
            .iter()
            .map(|m| (reference_in_world * m).translation.x)
            .fold(reference_in_world.translation.x, f64::max);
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn some_marker_is_in_view_wherever_the_head_is_along_the_path_and_however_it_yaws() {
        let cfg = CourseConfig::default();
        let course = Course::new(&cfg);
        assert_eq!(
            (course.markers.len(), cfg.stations(), cfg.last_x()),
            (72, 36, 52.5)
        );
        assert!(course.markers[0].translation.y > 0.0 && course.markers[1].translation.y < 0.0);
        assert_eq!(
            course.markers[0].translation.x,
            course.markers[1].translation.x
        );
        assert_eq!(course.model().spheres.len(), 72 * 6);
        let cam = Camera::with_hfov(320, 240, 60.0);
        let mount = Mount::default();
        // Sphere centres well inside the image (a tenth of its width), within 4 m: the
        // estimator needs several spheres in view, and the search room around them.
        let (w, h) = (f64::from(cam.width), f64::from(cam.height));
        let m = 0.1 * w;
        let seen = |course: &Course, head: &Isometry3<f64>| {
            (0..course.markers.len())
                .map(|k| {
                    let v = course.view(k, head, &mount, &cam);
                    if v.distance >= 4.0 {
                        return 0;
                    }
                    course.targets[k]
                        .spheres
                        .iter()
                        .filter(|s| {
                            let c = v.marker_in_camera * s.centre;
                            c.z > 0.1
                                && cam.project(&c).is_some_and(|(u, v)| {
                                    u >= m && v >= m && u < w - m && v < h - m
                                })
                        })
                        .count()
                })
                .sum::<usize>()
        };
        // The head walks from 1.5 m before Σ_R to two stations (3 m) before the last one (the
        // runner's margin), yawing up to ±40°.
        for i in 0..=510 {
            for yaw in [-40.0f64, -20.0, 0.0, 20.0, 40.0] {
                let head = Isometry3::from_parts(
                    Translation3::new(-1.5 + 0.1 * f64::from(i), 0.0, 0.05),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw.to_radians()),
                );
                assert!(seen(&course, &head) >= 6, "head at step {i}, yaw {yaw}°");
            }
        }
        // One row alternating sides would not do.
        let single = Course::new(&CourseConfig {
            both_sides: false,
            count: 16,
            ..CourseConfig::default()
        });
        let blind = (0..=220).any(|i| {
            let head = Isometry3::from_parts(
                Translation3::new(-1.5 + 0.1 * f64::from(i), 0.0, 0.05),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 40f64.to_radians()),
            );
            seen(&single, &head) < 6
        });
        assert!(blind);
    }
}
