//! The second estimator behind [`PoseEstimator`]: blob detection of the coloured marker
//! spheres and PnP on the surveyed course map.
//!
//! # Method
//! 1. **Blobs.** Every pixel is classified to the nearest of the course's sphere colours (the
//!    chroma match of the GA's fitness, [`crate::estimate`]; too little chroma or no clear
//!    winner: none) and connected regions of one colour are blobs with an area and a centroid
//!    (the blob finder the tracker relocalises with, [`crate::estimate::acquire`]). A matched
//!    blob's centre is then the centroid of its colour's pixels (shaded ones too) in a window
//!    about it, as in the GA's sub-pixel polish.
//! 2. **Correspondences from the prior.** The codes of the course repeat every six markers,
//!    so colours alone do not say which sphere a blob is; the prior does: every sphere of the
//!    map is projected at the prior pose (its last valid estimate, or the pose the tracker
//!    seeds it with; no motion prediction: extrapolating the last frames' motion carried
//!    their depth errors forward and grew them on the recorded walk), and those that would be
//!    wholly in the image, at least `min_radius_px` big and not hidden by a nearer one are
//!    candidates. Each blob of a candidate's colour within `gate_px` of it and of a
//!    compatible area (0.4–2.5 times the predicted disk) is a possible match; the closest
//!    pairs are taken one to one.
//! 3. **Pose.** Gauss–Newton on the reprojection error of the matched sphere centres
//!    ([`crate::estimate::geometry`]'s, from the prior, in f64), each centroid corrected for
//!    where a sphere's image (an ellipse off the axis) has its centre: for a sphere at c
//!    (Σ_C) of radius R that is (f·c_x·c_z/(c_z² − R²), f·c_y·c_z/(c_z² − R²)) + principal
//!    point, not the projection of c. The solver's rotation turns about the matched spheres'
//!    centroid (Σ_R's origin may be metres away). Matches left more than `max_residual_px`
//!    off are dropped and the pose fitted again; then the matching is done again at the new
//!    pose with a gate of max(3 · `max_residual_px`, half the sphere's radius + 2 px), and
//!    fitted again (three rounds in all).
//! 4. **Acceptance.** Valid with at least `min_spheres` matches and an RMS reprojection error
//!    at most `max_rms_px`. The quality is the fraction of the candidates matched times
//!    1/(1 + rms²) (rms in pixels), in [0, 1].
//!
//! No randomness: the same images and priors give the same estimates, bit for bit.
//!
//! SQPnP (the `sqpnp` crate, 0.4) was looked at for the pose: it solves PnP globally without
//! a start, but takes f32 points through `glam` and builds on nalgebra 0.34 (a second nalgebra
//! beside the workspace's 0.35); the correspondences here come from the prior, which is
//! already near the solution, so Gauss–Newton from it does the job without the dependency.

use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use camera::image::ImageView;
use camera::pinhole::Camera;
use camera::scene::Target;

use crate::config::EstimatorKind;
use crate::estimate::acquire::{blobs, Blob};
use crate::estimate::fitness::{ChromaImage, Hue};
use crate::estimate::geometry::gauss_newton;
use crate::estimate::polish::colour_centroid;
use crate::estimate::{Estimate, InvalidReason, Work, CHROMA_RAMP, CHROMA_THRESHOLD};
use crate::estimator::PoseEstimator;

/// The PnP estimator's gates and acceptance: the `[estimator.pnp]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PnpSettings {
    /// Fewest matched spheres for a valid pose (at least 4).
    pub min_spheres: usize,
    /// A blob is matched to a sphere only if its centroid is within this many pixels of where
    /// the prior puts the sphere (the first round; later rounds use a few residuals).
    pub gate_px: f64,
    /// A match whose reprojection error is larger than this, pixels, is dropped as an
    /// outlier and the pose fitted again.
    pub max_residual_px: f64,
    /// Largest RMS reprojection error of a valid pose, pixels.
    pub max_rms_px: f64,
    /// Spheres that would look smaller than this radius at the prior, pixels, are not
    /// matched (too few pixels for a centroid).
    pub min_radius_px: f64,
}

impl Default for PnpSettings {
    fn default() -> Self {
        Self {
            min_spheres: 5,
            gate_px: 15.0,
            max_residual_px: 1.5,
            max_rms_px: 0.8,
            min_radius_px: 2.0,
        }
    }
}

impl PnpSettings {
    /// Check the values; the error names the key (`estimator.pnp.…`).
    pub fn validate(&self) -> Result<(), String> {
        let bad = |key: &str, v: f64, e: &str| {
            Err(format!(
                "estimator config: `estimator.pnp.{key}` = {v}: {e}"
            ))
        };
        if !(4..=1000).contains(&self.min_spheres) {
            return bad("min_spheres", self.min_spheres as f64, "must be 4..=1000");
        }
        for (k, v) in [
            ("gate_px", self.gate_px),
            ("max_residual_px", self.max_residual_px),
            ("max_rms_px", self.max_rms_px),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(k, v, "must be > 0 pixels");
            }
        }
        if !(self.min_radius_px.is_finite() && self.min_radius_px >= 1.0) {
            return bad("min_radius_px", self.min_radius_px, "must be >= 1 pixel");
        }
        Ok(())
    }
}

/// A sphere of the map: centre in Σ_R (m), radius (m), index of its colour in the hues.
#[derive(Debug, Clone, Copy)]
struct MapSphere {
    centre: Vector3<f64>,
    radius: f64,
    colour: usize,
}

/// A sphere where a pose puts it: its index, the centre of its image (pixels), the
/// projection of its centre (pixels), its apparent radius (pixels) and depth (m).
#[derive(Debug, Clone, Copy)]
struct Seen {
    sphere: usize,
    image_centre: (f64, f64),
    projected: (f64, f64),
    radius_px: f64,
    depth: f64,
}

/// The blob-and-PnP estimator. Holds the prior between frames.
#[derive(Debug, Clone)]
pub struct PnpEstimator {
    settings: PnpSettings,
    camera: Camera,
    spheres: Vec<MapSphere>,
    hues: Vec<Hue>,
    /// The frame being estimated, on the chroma plane (reused from frame to frame).
    frame: ChromaImage,
    /// Where the next frame's search starts (the last valid estimate, or the tracker's
    /// seed): C_T_R, translation in m.
    prior: Isometry3<f64>,
    work: Work,
}

impl PnpEstimator {
    /// The estimator for images of `camera` and the surveyed map `map` (sphere centres in
    /// Σ_R, m); the prior until [`PoseEstimator::track_from`] is the map 1 m ahead, facing the
    /// camera.
    pub fn new(settings: PnpSettings, camera: Camera, map: Target) -> Self {
        let mut palette: Vec<[f64; 3]> = Vec::new();
        let spheres = map
            .spheres
            .iter()
            .map(|s| {
                let colour = palette
                    .iter()
                    .position(|c| *c == s.colour)
                    .unwrap_or_else(|| {
                        palette.push(s.colour);
                        palette.len() - 1
                    });
                MapSphere {
                    centre: s.centre.coords,
                    radius: s.radius,
                    colour,
                }
            })
            .collect();
        let hues = palette
            .iter()
            .map(|&c| Hue::of(c, CHROMA_THRESHOLD as f32, CHROMA_RAMP as f32))
            .collect();
        Self {
            settings,
            camera,
            spheres,
            hues,
            frame: ChromaImage::default(),
            prior: Isometry3::from_parts(
                nalgebra::Translation3::new(0.0, 0.0, 1.0),
                crate::estimate::facing_camera(),
            ),
            work: Work::default(),
        }
    }

    /// The spheres that would be wholly in the image at `pose`, big enough and not hidden by
    /// a nearer one.
    fn candidates(&self, pose: &Isometry3<f64>) -> Vec<Seen> {
        let cam = &self.camera;
        let (w, h) = (f64::from(cam.width) - 1.0, f64::from(cam.height) - 1.0);
        let mut seen: Vec<Seen> = Vec::new();
        for (k, s) in self.spheres.iter().enumerate() {
            let c = pose * Point3::from(s.centre);
            if c.z < 0.2 || c.z <= 2.0 * s.radius {
                continue;
            }
            let r_px = cam.fx * s.radius / c.z;
            let d = c.z * c.z - s.radius * s.radius;
            let image_centre = (
                cam.fx * c.x * c.z / d + cam.cx,
                cam.fy * c.y * c.z / d + cam.cy,
            );
            let m = r_px + 1.0;
            let (u, v) = image_centre;
            if r_px < self.settings.min_radius_px || u < m || v < m || u > w - m || v > h - m {
                continue;
            }
            seen.push(Seen {
                sphere: k,
                image_centre,
                projected: (cam.fx * c.x / c.z + cam.cx, cam.fy * c.y / c.z + cam.cy),
                radius_px: r_px,
                depth: c.z,
            });
        }
        let hidden: Vec<bool> = seen
            .iter()
            .map(|a| {
                seen.iter().any(|b| {
                    b.depth < a.depth
                        && (a.image_centre.0 - b.image_centre.0)
                            .hypot(a.image_centre.1 - b.image_centre.1)
                            < a.radius_px + b.radius_px + 2.0
                })
            })
            .collect();
        let mut flags = hidden.into_iter();
        seen.retain(|_| !flags.next().unwrap_or(false));
        seen
    }

    /// One-to-one matches (candidate index, blob index) within `gate` pixels, closest first.
    fn associate(&self, cands: &[Seen], found: &[Blob], gate: f64) -> Vec<(usize, usize)> {
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (i, c) in cands.iter().enumerate() {
            let colour = self.spheres[c.sphere].colour;
            let area = std::f64::consts::PI * c.radius_px * c.radius_px;
            for (j, b) in found.iter().enumerate() {
                if b.colour != colour || !(0.4..2.5).contains(&(f64::from(b.n) / area)) {
                    continue;
                }
                let d =
                    (f64::from(b.u) - c.image_centre.0).hypot(f64::from(b.v) - c.image_centre.1);
                if d < gate.max(0.5 * c.radius_px + 2.0) {
                    pairs.push((d, i, j));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let (mut cand_used, mut blob_used) = (vec![false; cands.len()], vec![false; found.len()]);
        let mut out = Vec::new();
        for (_, i, j) in pairs {
            if !cand_used[i] && !blob_used[j] {
                cand_used[i] = true;
                blob_used[j] = true;
                out.push((i, j));
            }
        }
        out
    }

    /// Where each match's sphere is seen, pixels: the centroid of its colour in a window
    /// about the blob's ([`crate::estimate::polish::colour_centroid`], as in the GA's
    /// sub-pixel polish: darker, shaded pixels counted too), or the blob's centroid where
    /// that window holds more than the sphere.
    fn observed(
        &self,
        cands: &[Seen],
        found: &[Blob],
        matches: &[(usize, usize)],
    ) -> Vec<(f64, f64)> {
        matches
            .iter()
            .map(|&(i, j)| {
                let b = &found[j];
                let hue = &self.hues[self.spheres[cands[i].sphere].colour];
                colour_centroid(&self.frame, hue, (b.u, b.v), cands[i].radius_px as f32)
                    .map_or((f64::from(b.u), f64::from(b.v)), |(u, v)| {
                        (f64::from(u), f64::from(v))
                    })
            })
            .collect()
    }

    /// The pose fitted to `matches` seen at `obs` from `start`, and each match's reprojection
    /// error (pixels, of the sphere's image centre against `obs`).
    fn fit(
        &mut self,
        start: &Isometry3<f64>,
        cands: &[Seen],
        matches: &[(usize, usize)],
        obs: &[(f64, f64)],
    ) -> (Isometry3<f64>, Vec<f64>) {
        // The observation less the ellipse's offset from the projected centre at `start`:
        // what the centre projects to, for the PnP's point model.
        // The model about the matched spheres' centroid, so that the solver's rotation steps
        // turn about them and not about Σ_R's origin, which may be metres away (a course).
        let centroid = matches
            .iter()
            .map(|&(i, _)| self.spheres[cands[i].sphere].centre)
            .sum::<Vector3<f64>>()
            / matches.len().max(1) as f64;
        let about = Isometry3::translation(centroid.x, centroid.y, centroid.z);
        let model: Vec<Vector3<f32>> = matches
            .iter()
            .map(|&(i, _)| (self.spheres[cands[i].sphere].centre - centroid).cast::<f32>())
            .collect();
        let seen: Vec<(f32, f32)> = matches
            .iter()
            .zip(obs)
            .map(|(&(i, _), &(u, v))| {
                let c = &cands[i];
                (
                    (u - (c.image_centre.0 - c.projected.0)) as f32,
                    (v - (c.image_centre.1 - c.projected.1)) as f32,
                )
            })
            .collect();
        self.work.evaluations += 1;
        let (fitted, cost, start_cost) =
            gauss_newton(&(start * about), &model, &seen, &self.camera);
        // Kept if it fits better with every matched sphere in front of the camera (Σ_R's own
        // origin may be behind it: the head walks past the start of the course).
        let in_front = model
            .iter()
            .all(|m| (fitted * Point3::from(m.cast::<f64>())).z > 0.0);
        let pose = if cost < start_cost && in_front {
            fitted * about.inverse()
        } else {
            *start
        };
        let residuals = matches
            .iter()
            .zip(obs)
            .map(|(&(i, _), &(ou, ov))| {
                let s = self.spheres[cands[i].sphere];
                let c = pose * Point3::from(s.centre);
                let d = c.z * c.z - s.radius * s.radius;
                if c.z <= 0.0 || d <= 0.0 {
                    return f64::INFINITY;
                }
                let u = self.camera.fx * c.x * c.z / d + self.camera.cx;
                let v = self.camera.fy * c.y * c.z / d + self.camera.cy;
                (u - ou).hypot(v - ov)
            })
            .collect();
        (pose, residuals)
    }
}

impl PoseEstimator for PnpEstimator {
    fn kind(&self) -> EstimatorKind {
        EstimatorKind::Pnp
    }

    fn estimate(&mut self, image: &ImageView) -> Estimate {
        let cam = self.camera;
        if let Err(e) = image.expect_size(cam.width, cam.height) {
            return Estimate {
                pose: self.prior,
                quality: 0.0,
                valid: Err(InvalidReason::Image(e)),
                active: 0,
                in_view: 0,
            };
        }
        self.work.frames += 1;
        self.frame.fill(image);
        let found = blobs(&self.frame, &self.hues);
        let s = self.settings.clone();
        let mut pose = self.prior;
        let mut cands = self.candidates(&pose);
        let n_cands = cands.len();
        let mut inliers = 0;
        let mut rms = f64::INFINITY;
        let mut matched = 0;
        for round in 0..3 {
            if round > 0 {
                cands = self.candidates(&pose);
            }
            let gate = if round == 0 {
                s.gate_px
            } else {
                (3.0 * s.max_residual_px).max(3.0)
            };
            let mut matches = self.associate(&cands, &found, gate);
            matched = matched.max(matches.len());
            if matches.len() < s.min_spheres {
                break;
            }
            let mut obs = self.observed(&cands, &found, &matches);
            let (mut p, mut res) = self.fit(&pose, &cands, &matches, &obs);
            let kept: Vec<usize> = (0..matches.len())
                .filter(|&k| res[k] <= s.max_residual_px)
                .collect();
            if kept.len() < matches.len() && kept.len() >= s.min_spheres {
                matches = kept.iter().map(|&k| matches[k]).collect();
                obs = kept.iter().map(|&k| obs[k]).collect();
                (p, res) = self.fit(&pose, &cands, &matches, &obs);
            }
            pose = p;
            inliers = res.iter().filter(|&&r| r <= s.max_residual_px).count();
            rms = (res.iter().map(|r| r * r).sum::<f64>() / res.len() as f64).sqrt();
        }
        let quality = if rms.is_finite() && n_cands > 0 {
            (inliers as f64 / n_cands as f64).min(1.0) / (1.0 + rms * rms)
        } else {
            0.0
        };
        let valid = if n_cands < s.min_spheres {
            Err(InvalidReason::OutOfView { in_view: n_cands })
        } else if matched < s.min_spheres || inliers < s.min_spheres {
            Err(InvalidReason::Occluded { visible: inliers })
        } else if rms > s.max_rms_px {
            Err(InvalidReason::LowFitness { quality })
        } else {
            Ok(())
        };
        if valid.is_ok() {
            // The next frame starts here (a constant-velocity prediction carried the poses'
            // depth errors forward, and grew them, on the recorded walk).
            self.prior = pose;
        }
        Estimate {
            pose: if valid.is_ok() { pose } else { self.prior },
            quality,
            valid,
            active: n_cands,
            in_view: inliers,
        }
    }

    fn track_from(&mut self, pose: &Isometry3<f64>, _position_spread: f64, _rotation_spread: f64) {
        self.prior = *pose;
    }

    fn work(&self) -> Work {
        self.work
    }

    fn clone_box(&self) -> Box<dyn PoseEstimator> {
        Box::new(self.clone())
    }
}
