//! Pose of the target from one image by model-based matching, in the style of the paper's
//! group ("1-step GA", real-time pose tracking by Maeda, Minami et al.).
//!
//! # Method
//! A population of pose hypotheses of the model frame Σ_R in the camera frame Σ_C is kept
//! from frame to frame. The model is a set of spheres in Σ_R: one marker, or a whole course
//! of markers ([`crate::Course::model`]). Each new image is met by the population of the
//! previous frame, moved on by a constant-velocity prediction (the previous best is also kept
//! where it was, for a head that reverses), which is then evolved for a few generations
//! (elitism, tournament selection, blend crossover, Gaussian mutation with a step that adapts
//! to the observed motion and shrinks over the generations); the best hypothesis is polished
//! by a pattern search (coordinate ascent with step halving) on the same fitness. While the
//! quality stays below `retry_below`, up to `retries` further rounds run with wider steps.
//! A last sub-pixel polish fits the sphere centres to the centroids of their colours
//! (Gauss–Newton), kept if the fitness holds.
//!
//! **Active spheres.** Each frame, only spheres near the view at the predicted pose (centre
//! within a quarter image width of it), at least `min_radius_px` big and not hidden by a
//! nearer sphere take part. Rotations (mutation, crossover, pattern search) turn about their
//! centroid weighted by apparent area: about Σ_R's own origin, which on a course may be many
//! metres away, a small turn would sweep the visible markers across the image.
//!
//! **Fitness.** For a hypothesis, each active sphere is projected exactly: the rays grazing
//! it form a cone of half-angle α = asin(r/d), and sample rays are taken on concentric rings
//! of that cone. *Surface* rings (inside the projected disk, the innermost edge ring half a
//! pixel inside the rim) should show the sphere's colour; *strip* rings (an annulus just
//! outside, the innermost half a pixel beyond the rim) should not. The image is sampled
//! bilinearly, and a pixel's match to a sphere colour is its chroma (the colour minus its
//! grey part) along that colour's hue, less the chroma across it — linear in how much of the
//! pixel the sphere covers, so rim samples carry sub-pixel information and shading (which
//! scales chroma) barely matters. A sphere scores (mean surface match − mean strip match) over
//! its samples on the image, 0 if less than half its surface is on it; the fitness is the mean
//! over the active spheres. The **quality** is the mean score of the spheres judged; an
//! estimate is valid with quality ≥ `min_quality` and at least `min_spheres` judged.
//!
//! **Acquisition** (one marker only, `acquire`). When the best hypothesis is poor (first
//! frame, target lost), the image is scanned once for pixels of the target colours; if at
//! least three colours show, two hypotheses built from their blobs (absolute orientation of
//! the model centres to the blob centres lifted to 3-D by their apparent size, and the last
//! good orientation placed at the blobs' centroid) are injected with a spread of mutants, and
//! the GA runs again. A course is re-acquired by [`crate::relocate`] instead.
//!
//! Everything is deterministic: f32 arithmetic in a fixed order and one seeded
//! [`SplitMix64`], so the same seed and the same images give bit-identical estimates.

use common::SplitMix64;
use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::camera::Camera;
use crate::image::Image;
use crate::scene::Target;

/// Settings of the estimator.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorConfig {
    /// The camera the images come from.
    pub camera: Camera,
    /// The target model (sphere centres in Σ_R, radii, colours).
    pub target: Target,
    /// Initial guess of the pose of Σ_R in Σ_C (translation in m); the first population is
    /// spread around it.
    pub prior: Isometry3<f64>,
    /// Hypotheses in the population.
    pub population: usize,
    /// Hypotheses kept unchanged into the next generation.
    pub elite: usize,
    /// Generations per frame.
    pub generations: usize,
    /// Pattern-search sweeps over the six pose coordinates after the GA.
    pub refine_sweeps: usize,
    /// Further GA rounds (generations + refinement, wider steps) on the same image while the
    /// fit is poor (quality below `retry_below`, or invalid).
    pub retries: usize,
    /// Quality below which a frame is searched again (up to `retries` times).
    pub retry_below: f64,
    /// After the search, polish the pose on the sub-pixel centroids of the spheres' colours
    /// (Gauss–Newton on their reprojection), when that keeps the fitness.
    pub polish: bool,
    /// Smallest mutation step of the position, m (standard deviation per axis).
    pub min_step_position: f64,
    /// Smallest mutation step of the orientation, rad (standard deviation per axis).
    pub min_step_rotation: f64,
    /// Below this quality an estimate is invalid.
    pub min_quality: f64,
    /// Chroma (grey levels of 255) a pixel needs before it starts to match a sphere colour.
    pub chroma_threshold: f64,
    /// Chroma range (grey levels) over which the match rises from 0 to 1.
    pub chroma_ramp: f64,
    /// Scan the whole image for the target colours after a poor fit (global re-acquisition).
    /// Off when several markers may be in view: their blobs would merge; a course re-seeds
    /// the tracker from its prediction instead ([`Estimator::track_from`]).
    pub acquire: bool,
    /// Spheres that must lie wholly in the image at the best pose for a valid estimate.
    pub min_spheres: usize,
    /// Spheres that would look smaller than this radius, pixels, are left out of the fitness
    /// (too few pixels to say anything; far markers of a course).
    pub min_radius_px: f64,
}

impl EstimatorConfig {
    /// Defaults for `camera` and `target`, with the prior: target 1 m straight ahead,
    /// facing the camera (Σ_R x away from the camera, y left, z up).
    pub fn new(camera: Camera, target: Target) -> Self {
        Self {
            camera,
            target,
            prior: Isometry3::from_parts(Translation3::new(0.0, 0.0, 1.0), facing_camera()),
            population: 12,
            elite: 2,
            generations: 3,
            refine_sweeps: 4,
            retries: 0,
            retry_below: 0.0,
            polish: true,
            min_step_position: 0.002,
            min_step_rotation: 0.005,
            min_quality: 0.6,
            chroma_threshold: 20.0,
            chroma_ramp: 50.0,
            acquire: true,
            min_spheres: 6,
            min_radius_px: 1.5,
        }
    }
}

/// Orientation of a target frame (x away from the camera, y left, z up) in the optical frame
/// when it faces the camera squarely.
pub fn facing_camera() -> UnitQuaternion<f64> {
    crate::camera::optical_in_head().inverse()
}

/// Why an estimate is not valid.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum InvalidReason {
    /// The target is (partly) outside the field of view: fewer than all spheres project into
    /// the image, and the rest do not explain the image well enough.
    #[error("target out of view ({in_view} of the spheres in the image)")]
    OutOfView {
        /// Spheres that project into the image at the best (or last good) pose.
        in_view: usize,
    },
    /// The target should be in view, but too few of its spheres can be seen.
    #[error("target occluded ({visible} spheres visible)")]
    Occluded {
        /// Spheres whose colour is found where the best pose puts them.
        visible: usize,
    },
    /// The target colours are there, but no pose explains them well enough.
    #[error("fitness too low (quality {quality:.3})")]
    LowFitness {
        /// The quality reached.
        quality: f64,
    },
}

/// The estimator's output for one image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Pose of the target frame Σ_R in the camera frame Σ_C (translation in m). When invalid,
    /// the best hypothesis found, for diagnosis only.
    pub pose: Isometry3<f64>,
    /// Fitness of `pose` clamped to [0, 1]: 1 would be every surface sample exactly the sphere
    /// colour and no strip sample of it.
    pub quality: f64,
    /// Whether the pose can be used, and why not.
    pub valid: Result<(), InvalidReason>,
    /// Model spheres that took part in the fitness (near the view, big enough, not hidden
    /// by a nearer one).
    pub active: usize,
    /// Active spheres at least half in the image at `pose`.
    pub in_view: usize,
}

impl Estimate {
    /// Position of Σ_R in Σ_C, m.
    pub fn position(&self) -> [f64; 3] {
        self.pose.translation.vector.into()
    }

    /// Orientation of Σ_R in Σ_C as a unit quaternion (w, x, y, z).
    pub fn quaternion_wxyz(&self) -> [f64; 4] {
        let q = self.pose.rotation;
        [q.w, q.i, q.j, q.k]
    }

    /// True when the estimate is valid.
    pub fn is_valid(&self) -> bool {
        self.valid.is_ok()
    }
}

/// A pose hypothesis: Σ_R in Σ_C, f32.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Pose {
    t: Vector3<f32>,
    q: UnitQuaternion<f32>,
}

impl Pose {
    pub(crate) fn from_iso(p: &Isometry3<f64>) -> Self {
        Self {
            t: p.translation.vector.cast(),
            q: p.rotation.cast(),
        }
    }
    pub(crate) fn to_iso(self) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(self.t.cast::<f64>()), self.q.cast())
    }
}

#[derive(Debug, Clone, Copy)]
struct Individual {
    pose: Pose,
    fit: f32,
}

/// One model sphere, ready for projection.
#[derive(Debug, Clone, Copy)]
struct ModelSphere {
    centre: Vector3<f32>,
    radius: f32,
    /// Unit chroma direction of the sphere colour (albedo minus its grey part), for the
    /// colour match.
    hue: Vector3<f32>,
}

/// A ring of samples on the cone of a sphere: radius as a fraction of the cone's tangent
/// (1 = rim) plus an offset in pixels, and whether it is surface or strip.
#[derive(Debug, Clone, Copy)]
struct Ring {
    scale: f32,
    offset_px: f32,
    surface: bool,
    first: usize,
    count: usize,
}

/// Per-sphere outcome of a detailed evaluation.
#[derive(Debug, Clone, Copy, Default)]
struct SphereScore {
    /// Mean surface match minus mean strip match.
    score: f32,
    /// Whether it was judged at all (at least half its surface samples on the image).
    seen: bool,
}

/// How the active spheres fare at a pose.
#[derive(Debug, Clone, Copy, Default)]
struct Counts {
    /// Active spheres judged (at least half their surface samples on the image).
    in_view: usize,
    /// Active spheres whose colour is found where the pose puts them (score > 0.3).
    visible: usize,
    /// Mean score of the spheres judged (0 with none).
    quality: f32,
    /// Spheres that must be judged for a valid estimate: `min_spheres`, or all the active
    /// ones if fewer (a marker turned so that one sphere hides another).
    need: usize,
}

impl Counts {
    /// Enough of the model in view, matching well enough, for a valid estimate.
    fn good(&self, cfg: &EstimatorConfig) -> bool {
        self.in_view >= self.need && f64::from(self.quality) >= cfg.min_quality
    }
}

/// Blob statistics of one colour from an acquisition scan: pixel count, sums of u and v.
#[derive(Debug, Clone, Copy, Default)]
struct Blob {
    n: f32,
    su: f32,
    sv: f32,
}

/// The 1-step GA pose estimator. Holds the population between frames. A tracked frame
/// allocates nothing; an acquisition (after a poor fit) allocates a few small vectors.
///
/// Cost per frame: about (population × (generations + 1) + 12 × refine_sweeps) fitness
/// evaluations of 6 spheres × 38 samples, independent of the image resolution.
#[derive(Debug, Clone)]
pub struct Estimator {
    config: EstimatorConfig,
    spheres: Vec<ModelSphere>,
    rings: Vec<Ring>,
    /// Unit (cos, sin) of every sample, ring by ring.
    dirs: Vec<(f32, f32)>,
    /// Surface samples per sphere.
    surface_samples: usize,
    pop: Vec<Individual>,
    next: Vec<Individual>,
    blobs: Vec<Blob>,
    rng: SplitMix64,
    step_t: f32,
    step_r: f32,
    last_good: Option<Pose>,
    last_best: Pose,
    /// Motion of the target in Σ_C between the last two valid frames (rotation about the
    /// target origin, displacement of the origin), used as a constant-velocity prediction.
    motion: Option<(UnitQuaternion<f32>, Vector3<f32>)>,
    /// Whether the last frame gave a valid estimate.
    last_valid: bool,
    /// The spheres taking part in this frame's fitness (near the view at the predicted pose,
    /// big enough), indices into `spheres`.
    active: Vec<usize>,
    /// Scratch: whether each active sphere is hidden by a nearer one.
    hidden: Vec<bool>,
    /// Centre of rotation of the mutations and the refinement, in the model frame Σ_R: the
    /// centroid of the active spheres (a rotation about a far-away Σ_R origin would sweep
    /// the visible spheres across the image).
    pivot: Vector3<f32>,
}

/// The polished pose is taken if its fitness is at most this much below the searched one's.
const POLISH_FIT_SLACK: f32 = 0.01;

/// Largest RMS reprojection error of the sphere centroids for a polished pose, pixels.
const POLISH_MAX_RMS_PX: f32 = 0.6;

/// Fraction of the last frame's motion predicted for the next (damped constant velocity).
const PREDICTION_GAIN: f32 = 1.0;

const SURFACE_RINGS: [(f32, f32, usize); 2] = [(0.5, 0.0, 6), (1.0, -0.5, 12)];
const STRIP_RINGS: [(f32, f32, usize); 2] = [(1.0, 0.5, 12), (1.6, 1.0, 8)];

impl Estimator {
    /// An estimator with the population spread around `config.prior`, randomness from `seed`.
    pub fn new(config: EstimatorConfig, seed: u64) -> Self {
        let spheres = config
            .target
            .spheres
            .iter()
            .map(|s| ModelSphere {
                centre: s.centre.coords.cast(),
                radius: s.radius as f32,
                hue: hue_of(s.colour),
            })
            .collect();
        let mut rings = Vec::new();
        let mut dirs = Vec::new();
        for (surface, set) in [(true, &SURFACE_RINGS[..]), (false, &STRIP_RINGS[..])] {
            for (k, &(scale, offset_px, count)) in set.iter().enumerate() {
                let first = dirs.len();
                // Stagger rings so that samples of neighbouring rings do not line up.
                let phase = 0.5 * k as f32 + if surface { 0.0 } else { 0.25 };
                for n in 0..count {
                    let a = std::f32::consts::TAU * (n as f32 + phase) / count as f32;
                    dirs.push((a.cos(), a.sin()));
                }
                rings.push(Ring {
                    scale,
                    offset_px,
                    surface,
                    first,
                    count,
                });
            }
        }
        let n = config.population.max(config.elite + 2);
        let surface_samples = rings.iter().filter(|r| r.surface).map(|r| r.count).sum();
        let mut est = Self {
            surface_samples,
            spheres,
            rings,
            dirs,
            pop: Vec::with_capacity(2 * n),
            next: Vec::with_capacity(2 * n),
            blobs: vec![Blob::default(); config.target.spheres.len()],
            rng: SplitMix64::new(seed),
            step_t: 0.0,
            step_r: 0.0,
            last_good: None,
            last_best: Pose::from_iso(&config.prior),
            motion: None,
            last_valid: false,
            active: Vec::with_capacity(config.target.spheres.len()),
            hidden: Vec::with_capacity(config.target.spheres.len()),
            pivot: Vector3::zeros(),
            config,
        };
        est.reset();
        est
    }

    /// The settings.
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// Forget the track: spread the population around the prior again (the random stream
    /// continues).
    pub fn reset(&mut self) {
        let prior = Pose::from_iso(&self.config.prior);
        self.restart(prior, None, 0.05, 0.1);
    }

    /// Track from a known pose: spread the population around `pose` (Σ_R in Σ_C,
    /// translation in m) with mutation steps `step_position` m and `step_rotation` rad, and
    /// take it as the last good pose (for the out-of-view test and re-acquisition). Used to
    /// re-seed a course from a predicted or relocalised pose.
    pub fn track_from(&mut self, pose: &Isometry3<f64>, step_position: f64, step_rotation: f64) {
        let p = Pose::from_iso(pose);
        self.restart(p, Some(p), step_position as f32, step_rotation as f32);
    }

    /// A fresh population: `centre` and mutants of it at steps `step_t` m, `step_r` rad; no
    /// motion, `last_good` as given.
    fn restart(&mut self, centre: Pose, last_good: Option<Pose>, step_t: f32, step_r: f32) {
        self.last_good = last_good;
        self.last_best = centre;
        self.motion = None;
        self.last_valid = false;
        self.step_t = step_t;
        self.step_r = step_r;
        let n = self.config.population.max(self.config.elite + 2);
        self.pop.clear();
        self.pop.push(Individual {
            pose: centre,
            fit: f32::NEG_INFINITY,
        });
        while self.pop.len() < n {
            let p = self.mutate(centre, 1.0);
            self.pop.push(Individual {
                pose: p,
                fit: f32::NEG_INFINITY,
            });
        }
    }

    /// Estimate the target pose in `image` (which must have the configured camera's
    /// resolution), advancing the population by one frame.
    ///
    /// # Panics
    /// If the image size differs from the configured camera's.
    pub fn estimate(&mut self, image: &Image) -> Estimate {
        let cam = self.config.camera;
        assert!(
            image.width == cam.width && image.height == cam.height,
            "image is {}x{}, camera {}x{}",
            image.width,
            image.height,
            cam.width,
            cam.height
        );
        // The previous best where it was, in case the head reversed (the rest are moved by
        // the constant-velocity prediction).
        let unmoved = self.leader();
        if let Some((dq, dc)) = self.motion {
            for k in 0..self.pop.len() {
                let p = self.rotate(self.pop[k].pose, dq);
                self.pop[k].pose = Pose { t: p.t + dc, ..p };
            }
        }
        let lead = self.leader().pose;
        self.select_active(&lead);
        if self.active.is_empty() {
            // Nothing of the model can be near the view: no search, out of view.
            self.adapt(
                &Individual {
                    pose: lead,
                    fit: 0.0,
                },
                false,
            );
            return Estimate {
                pose: lead.to_iso(),
                quality: 0.0,
                valid: Err(InvalidReason::OutOfView { in_view: 0 }),
                active: 0,
                in_view: 0,
            };
        }
        if self.motion.is_some() {
            if let Some(worst) = self.pop.iter_mut().min_by(|a, b| a.fit.total_cmp(&b.fit)) {
                *worst = unmoved;
            }
        }
        for k in 0..self.pop.len() {
            self.pop[k].fit = self.fitness(&self.pop[k].pose, image);
        }
        self.evolve(image);
        let mut best = self.refine(self.best(), image);
        let mut counts = self.counts(&best.pose, image);
        // A poor fit is more often a search that fell short than a bad image: search again
        // from the population with wider steps (a few times at most) while the quality is
        // below `retry_below`.
        for _ in 0..self.config.retries {
            if counts.good(&self.config) && f64::from(counts.quality) >= self.config.retry_below {
                break;
            }
            self.step_t = (2.0 * self.step_t).min(0.05);
            self.step_r = (2.0 * self.step_r).min(0.1);
            if let Some(worst) = self.pop.iter_mut().min_by(|a, b| a.fit.total_cmp(&b.fit)) {
                *worst = best;
            }
            self.evolve(image);
            let again = self.refine(self.best(), image);
            if again.fit > best.fit {
                best = again;
                counts = self.counts(&best.pose, image);
            }
        }

        if self.config.polish && counts.good(&self.config) {
            if let Some(p) = self.polish(&best.pose, image) {
                let fit = self.fitness(&p, image);
                if fit >= best.fit - POLISH_FIT_SLACK {
                    best = Individual { pose: p, fit };
                    counts = self.counts(&best.pose, image);
                }
            }
        }

        let mut present = usize::MAX; // colours found by an acquisition scan, if one ran
        if !counts.good(&self.config) && self.config.acquire {
            present = self.scan(image);
            if present >= 3 {
                self.inject_from_blobs();
                for k in 0..self.pop.len() {
                    self.pop[k].fit = self.fitness(&self.pop[k].pose, image);
                }
                self.evolve(image);
                let again = self.refine(self.best(), image);
                if again.fit > best.fit {
                    best = again;
                    counts = self.counts(&best.pose, image);
                }
            }
        }
        // Keep the refined best in the population in place of the worst.
        if let Some(worst) = self.pop.iter_mut().min_by(|a, b| a.fit.total_cmp(&b.fit)) {
            *worst = best;
        }

        let quality = f64::from(counts.quality.clamp(0.0, 1.0));
        let valid = if counts.good(&self.config) {
            Ok(())
        } else {
            Err(self.reason(&counts, present, quality))
        };
        self.adapt(&best, valid.is_ok());
        Estimate {
            pose: best.pose.to_iso(),
            quality,
            valid,
            active: self.active.len(),
            in_view: counts.in_view,
        }
    }

    /// The hypothesis the frame starts from: the best of the previous frame (the first of
    /// equals, so a fresh population starts from its seed).
    fn leader(&self) -> Individual {
        let mut lead = self.pop[0];
        for ind in &self.pop[1..] {
            if ind.fit > lead.fit {
                lead = *ind;
            }
        }
        lead
    }

    /// Choose this frame's active spheres from the pose `at`: in front of the camera, at
    /// least `min_radius_px` big, centre within a quarter of the image width beyond the
    /// border (the search may move them in). Sets the pivot to their centroid weighted by
    /// apparent area. With
    /// acquisition on and nothing near the view, all spheres (the scan may find them).
    fn select_active(&mut self, at: &Pose) {
        let cam = self.config.camera;
        let (fx, fy, cx, cy) = (cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
        let (w, h) = (cam.width as f32, cam.height as f32);
        let margin = 0.25 * w;
        let rot = at.q.to_rotation_matrix().into_inner();
        let min_r = self.config.min_radius_px as f32;
        self.active.clear();
        for (k, s) in self.spheres.iter().enumerate() {
            let p = rot * s.centre + at.t;
            if p.z < 0.2 {
                continue;
            }
            let (u, v) = (fx * p.x / p.z + cx, fy * p.y / p.z + cy);
            let r = fx * s.radius / p.z;
            if r >= min_r && u > -margin && u < w + margin && v > -margin && v < h + margin {
                self.active.push(k);
            }
        }
        // Spheres of the model that hide each other (markers of a course in a row): one whose
        // disk or strip a nearer sphere's disk covers is left out, it cannot be seen whole.
        // Few spheres are active, so the pairwise test is cheap.
        let disk = |k: usize| {
            let s = &self.spheres[k];
            let p = rot * s.centre + at.t;
            (
                fx * p.x / p.z + cx,
                fy * p.y / p.z + cy,
                fx * s.radius / p.z,
                p.z,
            )
        };
        self.hidden.clear();
        for &i in &self.active {
            let (u, v, r, z) = disk(i);
            let strip = STRIP_RINGS[1].0 * r + STRIP_RINGS[1].1;
            self.hidden.push(self.active.iter().any(|&j| {
                let (uj, vj, rj, zj) = disk(j);
                zj < z && (u - uj).powi(2) + (v - vj).powi(2) < (strip + rj + 1.0).powi(2)
            }));
        }
        let mut flags = self.hidden.iter();
        self.active
            .retain(|_| !flags.next().copied().unwrap_or(false));
        if self.active.is_empty() && self.config.acquire {
            self.active.extend(0..self.spheres.len());
        }
        // Weighted by apparent area: the near markers, which the fit rests on, dominate.
        let (mut sum, mut wsum) = (Vector3::zeros(), 0.0f32);
        for &k in &self.active {
            let s = &self.spheres[k];
            let z = (rot * s.centre + at.t).z.max(0.2);
            let w = (s.radius / z).powi(2);
            sum += s.centre * w;
            wsum += w;
        }
        if wsum > 0.0 {
            self.pivot = sum / wsum;
        }
    }

    /// How the active spheres fare at `pose`.
    fn counts(&self, pose: &Pose, image: &Image) -> Counts {
        let rot = pose.q.to_rotation_matrix().into_inner();
        let mut c = Counts {
            need: self.config.min_spheres.min(self.active.len()).max(1),
            ..Counts::default()
        };
        let mut sum = 0.0;
        for &k in &self.active {
            let s = self.sphere_score(&rot, &pose.t, &self.spheres[k], image);
            if s.seen {
                c.in_view += 1;
                sum += s.score;
            }
            if s.score > 0.3 {
                c.visible += 1;
            }
        }
        c.quality = if c.in_view > 0 {
            sum / c.in_view as f32
        } else {
            0.0
        };
        c
    }

    /// Classify a failure: out of view, occluded, or low fitness.
    fn reason(&self, counts: &Counts, present: usize, quality: f64) -> InvalidReason {
        // Where is the target? At the best hypothesis if that explains part of the image;
        // otherwise it vanished since the last good pose: through the border if it was then
        // near it (within a tenth of the image width), else in the middle (occluded).
        let need = counts.need;
        let explains =
            counts.visible >= 3 && f64::from(counts.quality) >= 0.5 * self.config.min_quality;
        let in_view = match self.last_good {
            Some(p) if !explains => {
                let edge = 0.1 * self.config.camera.width as f32;
                let inside = self.inside(&p, edge);
                if inside >= self.config.min_spheres.min(self.spheres.len()) {
                    need
                } else {
                    need.saturating_sub(1)
                }
            }
            _ => counts.in_view,
        };
        if in_view < need {
            InvalidReason::OutOfView { in_view }
        } else if counts.visible < 3 || present < 3 {
            InvalidReason::Occluded {
                visible: counts.visible,
            }
        } else {
            InvalidReason::LowFitness { quality }
        }
    }

    /// Model spheres whose projected disk lies at least `margin` pixels inside the image at
    /// `p` (from the sphere geometry alone, no image).
    fn inside(&self, p: &Pose, margin: f32) -> usize {
        let cam = self.config.camera;
        let (fx, fy, cx, cy) = (cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
        let (w, h) = ((cam.width - 1) as f32, (cam.height - 1) as f32);
        let rot = p.q.to_rotation_matrix().into_inner();
        self.spheres
            .iter()
            .filter(|s| {
                let c = rot * s.centre + p.t;
                if c.z <= 2.0 * s.radius {
                    return false;
                }
                let (u, v, r) = (
                    fx * c.x / c.z + cx,
                    fy * c.y / c.z + cy,
                    fx * s.radius / c.z,
                );
                let m = margin + r;
                u >= m && v >= m && u <= w - m && v <= h - m
            })
            .count()
    }

    /// Sub-pixel polish of `pose`: the centroid of each active sphere's colour in a window
    /// around where `pose` projects it (pixels matching its colour, each counted once, so
    /// shading does not pull the centroid), for spheres wholly in the image and mostly
    /// found; then Gauss–Newton on the reprojection of their centres. `None` with fewer than
    /// four such spheres or a poor reprojection.
    fn polish(&self, pose: &Pose, image: &Image) -> Option<Pose> {
        let cam = self.config.camera;
        let (fx, fy, cx, cy) = (cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
        let (w, h) = (image.width as i32, image.height as i32);
        let rot = pose.q.to_rotation_matrix().into_inner();
        let mut model = Vec::new();
        let mut seen = Vec::new();
        for &k in &self.active {
            let s = &self.spheres[k];
            let c = rot * s.centre + pose.t;
            if c.z <= 2.0 * s.radius {
                continue;
            }
            let (u0, v0, r) = (
                fx * c.x / c.z + cx,
                fy * c.y / c.z + cy,
                fx * s.radius / c.z,
            );
            let half = (1.3 * r + 1.0).ceil() as i32;
            let (i0, j0) = (u0.round() as i32 - half, v0.round() as i32 - half);
            if r < 2.0 || i0 < 0 || j0 < 0 || i0 + 2 * half >= w || j0 + 2 * half >= h {
                continue;
            }
            let (mut n, mut su, mut sv) = (0.0f32, 0.0f32, 0.0f32);
            for j in j0..=j0 + 2 * half {
                for i in i0..=i0 + 2 * half {
                    let o = 3 * (j as usize * w as usize + i as usize);
                    let rgb = [0, 1, 2].map(|c| f32::from(image.data[o + c]));
                    if self.matching(&rgb, &s.hue) > 0.2 {
                        n += 1.0;
                        su += i as f32;
                        sv += j as f32;
                    }
                }
            }
            let area = std::f32::consts::PI * r * r;
            if !(0.7 * area..1.3 * area + 4.0).contains(&n) {
                continue; // partly hidden, or another blob of the colour in the window
            }
            let (u, v) = (su / n, sv / n);
            if (u - u0).hypot(v - v0) > 0.5 * r {
                continue;
            }
            model.push(s.centre);
            seen.push((u, v));
        }
        if model.len() < 4 {
            return None;
        }
        let p = pnp(*pose, &model, &seen, &cam);
        let rot = p.q.to_rotation_matrix().into_inner();
        let mut sum = 0.0;
        for (m, &(u, v)) in model.iter().zip(&seen) {
            let c = rot * m + p.t;
            sum += (fx * c.x / c.z + cx - u).powi(2) + (fy * c.y / c.z + cy - v).powi(2);
        }
        (sum / model.len() as f32 <= POLISH_MAX_RMS_PX * POLISH_MAX_RMS_PX).then_some(p)
    }

    /// Where the pivot is seen from the camera at `p`.
    fn pivot_in_camera(&self, p: &Pose) -> Vector3<f32> {
        p.q * self.pivot + p.t
    }

    /// `p` turned by `dq` (Σ_C axes) about the pivot.
    fn rotate(&self, p: Pose, dq: UnitQuaternion<f32>) -> Pose {
        let c = self.pivot_in_camera(&p);
        Pose {
            t: dq * (p.t - c) + c,
            q: dq * p.q,
        }
    }

    /// After a frame: set the mutation steps from the motion of the best pose (so that a
    /// faster-moving head is searched more widely) and widen them when lost.
    fn adapt(&mut self, best: &Individual, valid: bool) {
        let (min_t, min_r) = (
            self.config.min_step_position as f32,
            self.config.min_step_rotation as f32,
        );
        // What the prediction missed this frame (or the whole motion without one), at the
        // pivot.
        let predicted = match self.motion {
            Some((dq, dc)) => {
                let p = self.rotate(self.last_best, dq);
                Pose { t: p.t + dc, ..p }
            }
            None => self.last_best,
        };
        let miss_t = (self.pivot_in_camera(&best.pose) - self.pivot_in_camera(&predicted)).norm();
        let miss_r = best.pose.q.angle_to(&predicted.q);
        if valid {
            self.step_t = (1.5 * miss_t).clamp(min_t, 0.05);
            self.step_r = (1.5 * miss_r).clamp(min_r, 0.1);
            // Only from two consecutive valid frames; damped, as the estimates are noisy.
            self.motion = self.last_valid.then(|| {
                let prev = self.last_best;
                let dq = (best.pose.q * prev.q.inverse()).powf(PREDICTION_GAIN);
                let dc = self.pivot_in_camera(&best.pose) - self.pivot_in_camera(&prev);
                (dq, dc * PREDICTION_GAIN)
            });
            self.last_good = Some(best.pose);
        } else {
            self.step_t = (2.0 * self.step_t).clamp(min_t, 0.1);
            self.step_r = (2.0 * self.step_r).clamp(min_r, 0.3);
            self.motion = None;
        }
        self.last_best = best.pose;
        self.last_valid = valid;
    }

    fn best(&self) -> Individual {
        *self
            .pop
            .iter()
            .max_by(|a, b| a.fit.total_cmp(&b.fit))
            .expect("the population is never empty")
    }

    /// Several GA generations on the current image. The population must be evaluated.
    fn evolve(&mut self, image: &Image) {
        let n = self.pop.len();
        let elite = self.config.elite.min(n);
        for g in 0..self.config.generations {
            // Stable sort with a total order: deterministic ties.
            self.pop.sort_by(|a, b| b.fit.total_cmp(&a.fit));
            self.next.clear();
            self.next.extend_from_slice(&self.pop[..elite]);
            // Coarse to fine within the frame.
            let shrink = 0.6f32.powi(g as i32);
            while self.next.len() < n {
                let a = self.tournament();
                let child = if self.rng.uniform() < 0.5 {
                    let b = self.tournament();
                    let w = self.rng.uniform() as f32;
                    // Blend where the parents put the pivot, and their orientations.
                    let c = self.pivot_in_camera(&a) * w + self.pivot_in_camera(&b) * (1.0 - w);
                    let q = a.q.try_slerp(&b.q, 1.0 - w, 1e-6).unwrap_or(a.q);
                    Pose {
                        t: c - q * self.pivot,
                        q,
                    }
                } else {
                    a
                };
                // Spread the steps over a factor 8 so that both coarse and fine moves are tried.
                let scale = shrink * 0.5f32.powi((self.rng.next_u64() % 4) as i32) * 2.0;
                let pose = self.mutate(child, scale);
                let fit = self.fitness(&pose, image);
                self.next.push(Individual { pose, fit });
            }
            std::mem::swap(&mut self.pop, &mut self.next);
        }
    }

    /// Binary tournament.
    fn tournament(&mut self) -> Pose {
        let n = self.pop.len() as u64;
        let a = &self.pop[(self.rng.next_u64() % n) as usize];
        let b = &self.pop[(self.rng.next_u64() % n) as usize];
        if a.fit >= b.fit {
            a.pose
        } else {
            b.pose
        }
    }

    /// Gaussian mutation: position per axis, orientation as a small rotation about the
    /// pivot (in Σ_C axes), both scaled from the current adaptive steps.
    fn mutate(&mut self, p: Pose, scale: f32) -> Pose {
        let (st, sr) = (self.step_t * scale, self.step_r * scale);
        let mut n = || self.rng.normal() as f32;
        let dt = Vector3::new(n(), n(), n()) * st;
        let dr = Vector3::new(n(), n(), n()) * sr;
        let p = self.rotate(p, UnitQuaternion::from_scaled_axis(dr));
        Pose { t: p.t + dt, ..p }
    }

    /// Pattern search from `start`: for each of x, y, z and the rotations about x, y, z (Σ_C
    /// axes through the pivot), try ± the step; keep improvements, halve the step of a
    /// coordinate that did not improve.
    fn refine(&self, start: Individual, image: &Image) -> Individual {
        let mut best = start;
        let z = self.pivot_in_camera(&best.pose).z.max(0.1);
        // About a pixel for x and y, more in depth (seen by size and spread only).
        let px = z / self.config.camera.fx as f32;
        let mut steps = [px, px, 4.0 * px, 0.004, 0.004, 0.004];
        for _ in 0..self.config.refine_sweeps {
            for (k, step) in steps.iter_mut().enumerate() {
                let mut improved = false;
                for sign in [1.0f32, -1.0] {
                    let mut cand = best.pose;
                    let d = sign * *step;
                    if k < 3 {
                        cand.t[k] += d;
                    } else {
                        let mut axis = Vector3::zeros();
                        axis[k - 3] = d;
                        cand = self.rotate(cand, UnitQuaternion::from_scaled_axis(axis));
                    }
                    let fit = self.fitness(&cand, image);
                    if fit > best.fit {
                        best = Individual { pose: cand, fit };
                        improved = true;
                        break;
                    }
                }
                if !improved {
                    *step *= 0.5;
                }
            }
        }
        best
    }

    /// Fitness of a pose: mean over the active spheres of (mean surface match − mean strip
    /// match); a sphere the pose puts outside the image counts 0.
    fn fitness(&self, pose: &Pose, image: &Image) -> f32 {
        let rot = pose.q.to_rotation_matrix().into_inner();
        let mut total = 0.0;
        for &k in &self.active {
            total += self
                .sphere_score(&rot, &pose.t, &self.spheres[k], image)
                .score;
        }
        total / self.active.len().max(1) as f32
    }

    fn sphere_score(
        &self,
        rot: &Matrix3<f32>,
        t: &Vector3<f32>,
        s: &ModelSphere,
        image: &Image,
    ) -> SphereScore {
        let cam = &self.config.camera;
        let (fx, fy, cx, cy) = (cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
        let p = rot * s.centre + t;
        let d2 = p.norm_squared();
        let r = s.radius;
        if p.z <= 2.0 * r || d2 <= 4.0 * r * r {
            return SphereScore::default();
        }
        // Wholly off the image, strip included: no sample would land on it.
        let (uc, vc) = (fx * p.x / p.z + cx, fy * p.y / p.z + cy);
        let reach = 2.0 * fx * r / p.z + 2.0;
        let (w, h) = (image.width as f32, image.height as f32);
        if uc < -reach || vc < -reach || uc > w + reach || vc > h + reach {
            return SphereScore::default();
        }
        let d = d2.sqrt();
        let axis = p / d;
        let sin_a = r / d;
        let tan_a = sin_a / (1.0 - sin_a * sin_a).sqrt();
        // Orthonormal basis across the cone axis.
        let e1 = Vector3::new(axis.z, 0.0, -axis.x).normalize();
        let e2 = axis.cross(&e1);
        // Pixels per unit of tangent at the rim, to express the rim offsets in pixels.
        let px_per_tan = fx / axis.z;
        let (w, h) = (image.width as usize, image.height as usize);
        let (umax, vmax) = ((w - 1) as f32, (h - 1) as f32);
        // Means over the samples that land on the image: a sphere cut by the border is judged
        // by its visible part, so the fit is not pulled to drag it inside. Less than half of
        // its surface on the image: it does not count.
        let (mut surf, mut nsurf, mut strip, mut nstrip) = (0.0f32, 0usize, 0.0f32, 0usize);
        for ring in &self.rings {
            let radius = tan_a * ring.scale + ring.offset_px / px_per_tan;
            let (mut acc, mut n) = (0.0, 0usize);
            for &(c, sn) in &self.dirs[ring.first..ring.first + ring.count] {
                let dir = axis + (e1 * c + e2 * sn) * radius;
                let u = fx * dir.x / dir.z + cx;
                let v = fy * dir.y / dir.z + cy;
                if u >= 0.0 && v >= 0.0 && u < umax && v < vmax {
                    acc += self.matching(&bilinear(&image.data, w, u, v), &s.hue);
                    n += 1;
                }
            }
            if ring.surface {
                surf += acc;
                nsurf += n;
            } else {
                strip += acc;
                nstrip += n;
            }
        }
        if 2 * nsurf < self.surface_samples {
            return SphereScore::default();
        }
        SphereScore {
            score: surf / nsurf as f32 - strip / nstrip.max(1) as f32,
            seen: true,
        }
    }

    /// How well colour `rgb` (0–255) matches a sphere of chroma direction `hue`, in [0, 1]:
    /// chroma along the hue less the chroma across it, through a ramp.
    #[inline]
    fn matching(&self, rgb: &[f32; 3], hue: &Vector3<f32>) -> f32 {
        colour_match(
            rgb,
            hue,
            self.config.chroma_threshold as f32,
            self.config.chroma_ramp as f32,
        )
    }

    /// Scan the image for target-coloured pixels (every other pixel and row); fill the blob
    /// statistics and return how many sphere colours were seen.
    fn scan(&mut self, image: &Image) -> usize {
        let (w, h) = (image.width as usize, image.height as usize);
        let c0 = self.config.chroma_threshold as f32;
        self.blobs.fill(Blob::default());
        for j in (0..h).step_by(2) {
            for i in (0..w).step_by(2) {
                let k = 3 * (j * w + i);
                let rgb = [0, 1, 2].map(|c| f32::from(image.data[k + c]));
                let grey = (rgb[0] + rgb[1] + rgb[2]) * (1.0 / 3.0);
                let chroma2 = rgb.iter().map(|x| (x - grey) * (x - grey)).sum::<f32>();
                if chroma2 < c0 * c0 {
                    continue;
                }
                let (mut best, mut which) = (0.5f32, usize::MAX);
                for (n, s) in self.spheres.iter().enumerate() {
                    let m = self.matching(&rgb, &s.hue);
                    if m > best {
                        (best, which) = (m, n);
                    }
                }
                if let Some(b) = self.blobs.get_mut(which) {
                    b.n += 4.0; // each scanned pixel stands for a 2×2 block
                    b.su += 4.0 * i as f32;
                    b.sv += 4.0 * j as f32;
                }
            }
        }
        self.blobs.iter().filter(|b| b.n >= 12.0).count()
    }

    /// Replace the worse half of the population with hypotheses built from the blobs of the
    /// last scan, and mutants of them.
    fn inject_from_blobs(&mut self) {
        let cam = self.config.camera;
        let (fx, fy, cx, cy) = (cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
        // Blob centres lifted to 3-D: the distance from the apparent radius.
        let mut model = Vec::new();
        let mut seen = Vec::new();
        for (s, b) in self.spheres.iter().zip(&self.blobs) {
            if b.n < 12.0 {
                continue;
            }
            let (u, v) = (b.su / b.n, b.sv / b.n);
            let rho = (b.n / std::f32::consts::PI).sqrt();
            let ray = Vector3::new((u - cx) / fx, (v - cy) / fy, 1.0).normalize();
            let dist = s.radius * fx / rho;
            model.push(s.centre);
            seen.push(ray * dist);
        }
        let mut seeds = [None, None];
        seeds[0] = kabsch(&model, &seen);
        // The last good orientation, moved so that the model centroid lands on the blobs'.
        if let Some(q) = self.last_good.map(|p| p.q).or(Some(self.last_best.q)) {
            let mc = model.iter().sum::<Vector3<f32>>() / model.len() as f32;
            let sc = seen.iter().sum::<Vector3<f32>>() / seen.len() as f32;
            seeds[1] = Some(Pose { t: sc - q * mc, q });
        }
        // Both polished by fitting the projected model centres to the blob centres (a small
        // PnP); the blob centroids are good to a fraction of a pixel, their sizes are not.
        let centres: Vec<(f32, f32)> = self
            .blobs
            .iter()
            .filter(|b| b.n >= 12.0)
            .map(|b| (b.su / b.n, b.sv / b.n))
            .collect();
        for seed in seeds.iter_mut().flatten() {
            *seed = pnp(*seed, &model, &centres, &cam);
        }
        self.pop.sort_by(|a, b| b.fit.total_cmp(&a.fit));
        let n = self.pop.len();
        let half = n / 2;
        let mut k = half;
        let (st, sr) = (self.step_t, self.step_r);
        self.step_t = 0.02;
        self.step_r = 0.08;
        while k < n {
            for seed in seeds.iter().flatten() {
                if k >= n {
                    break;
                }
                let pose = if k < half + 2 {
                    *seed
                } else {
                    self.mutate(*seed, 1.0)
                };
                self.pop[k] = Individual {
                    pose,
                    fit: f32::NEG_INFINITY,
                };
                k += 1;
            }
            if seeds.iter().all(Option::is_none) {
                break;
            }
        }
        (self.step_t, self.step_r) = (st.max(0.01), sr.max(0.04));
    }
}

/// How well colour `rgb` (0–255) matches the unit chroma direction `hue`, in [0, 1]: chroma
/// along the hue less the chroma across it, above `threshold` and through a `ramp` (grey
/// levels).
#[inline]
pub(crate) fn colour_match(rgb: &[f32; 3], hue: &Vector3<f32>, threshold: f32, ramp: f32) -> f32 {
    let grey = (rgb[0] + rgb[1] + rgb[2]) * (1.0 / 3.0);
    let chroma = Vector3::new(rgb[0] - grey, rgb[1] - grey, rgb[2] - grey);
    let along = chroma.dot(hue);
    let across = (chroma.norm_squared() - along * along).max(0.0).sqrt();
    ((along - across - threshold) / ramp).clamp(0.0, 1.0)
}

/// Unit chroma direction of an albedo (the colour minus its grey part).
pub(crate) fn hue_of(colour: [f64; 3]) -> Vector3<f32> {
    let c = Vector3::from(colour.map(|x| x as f32));
    let grey = (c.x + c.y + c.z) / 3.0;
    (c - Vector3::repeat(grey))
        .try_normalize(1e-6)
        .unwrap_or_else(Vector3::zeros)
}

/// Bilinear sample of an RGB8 image at (u, v), which must satisfy 0 ≤ u < w − 1,
/// 0 ≤ v < h − 1.
#[inline]
fn bilinear(data: &[u8], w: usize, u: f32, v: f32) -> [f32; 3] {
    let (i, j) = (u as usize, v as usize);
    let (fu, fv) = (u - i as f32, v - j as f32);
    let k = 3 * (j * w + i);
    let row = 3 * w;
    let mut out = [0.0; 3];
    for (c, o) in out.iter_mut().enumerate() {
        let p00 = f32::from(data[k + c]);
        let p10 = f32::from(data[k + 3 + c]);
        let p01 = f32::from(data[k + row + c]);
        let p11 = f32::from(data[k + row + 3 + c]);
        let top = p00 + (p10 - p00) * fu;
        let bottom = p01 + (p11 - p01) * fu;
        *o = top + (bottom - top) * fv;
    }
    out
}

/// Rigid transform taking `model` points onto `seen` points in the least-squares sense
/// (Kabsch/Horn); `None` with fewer than three points or a degenerate configuration.
pub(crate) fn kabsch(model: &[Vector3<f32>], seen: &[Vector3<f32>]) -> Option<Pose> {
    if model.len() < 3 {
        return None;
    }
    let n = model.len() as f64;
    let mc = model.iter().map(|v| v.cast::<f64>()).sum::<Vector3<f64>>() / n;
    let sc = seen.iter().map(|v| v.cast::<f64>()).sum::<Vector3<f64>>() / n;
    let mut cov = Matrix3::<f64>::zeros();
    for (m, s) in model.iter().zip(seen) {
        cov += (s.cast::<f64>() - sc) * (m.cast::<f64>() - mc).transpose();
    }
    let svd = cov.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let d = (u * vt).determinant().signum();
    let r = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * vt;
    let q = UnitQuaternion::from_matrix(&r);
    let t = sc - q * mc;
    let pose = Isometry3::from_parts(Translation3::from(t), q);
    (t.z > 0.0).then(|| Pose::from_iso(&pose))
}

/// Gauss–Newton on the reprojection error of the model points `model` (Σ_R) against image
/// points `seen` (pixels), from `start`; returns `start` if it does not improve.
pub(crate) fn pnp(start: Pose, model: &[Vector3<f32>], seen: &[(f32, f32)], cam: &Camera) -> Pose {
    if model.len() < 3 {
        return start;
    }
    let residuals = |p: &Isometry3<f64>, out: &mut Vec<f64>| {
        out.clear();
        for (m, &(u, v)) in model.iter().zip(seen) {
            let q = p * Point3::from(m.cast::<f64>());
            let z = q.z.max(1e-3);
            out.push(cam.fx * q.x / z + cam.cx - f64::from(u));
            out.push(cam.fy * q.y / z + cam.cy - f64::from(v));
        }
    };
    let step = |p: &Isometry3<f64>, d: &[f64]| {
        let rot = UnitQuaternion::from_scaled_axis(Vector3::new(d[3], d[4], d[5]));
        Isometry3::from_parts(
            Translation3::from(p.translation.vector + Vector3::new(d[0], d[1], d[2])),
            rot * p.rotation,
        )
    };
    let cost = |r: &[f64]| r.iter().map(|x| x * x).sum::<f64>();
    let mut pose = start.to_iso();
    let (mut r0, mut r1) = (Vec::new(), Vec::new());
    residuals(&pose, &mut r0);
    let start_cost = cost(&r0);
    let m = r0.len();
    let mut jac = nalgebra::DMatrix::<f64>::zeros(m, 6);
    for _ in 0..10 {
        residuals(&pose, &mut r0);
        for k in 0..6 {
            let mut d = [0.0; 6];
            d[k] = 1e-6;
            residuals(&step(&pose, &d), &mut r1);
            for i in 0..m {
                jac[(i, k)] = (r1[i] - r0[i]) / 1e-6;
            }
        }
        let jt = jac.transpose();
        // A little damping keeps depth from running off when the points are few.
        let normal = &jt * &jac + nalgebra::DMatrix::<f64>::identity(6, 6) * 1e-3;
        let rhs = -(&jt * nalgebra::DVector::from_column_slice(&r0));
        let Some(d) = normal.cholesky().map(|c| c.solve(&rhs)) else {
            break;
        };
        pose = step(&pose, d.as_slice());
    }
    residuals(&pose, &mut r0);
    if cost(&r0) < start_cost && pose.translation.z > 0.0 {
        Pose::from_iso(&pose)
    } else {
        start
    }
}

/// Rotation angle between two orientations, rad (for error reports).
pub fn rotation_error(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    a.angle_to(b)
}

/// Distance between the origins of two poses, m (for error reports).
pub fn position_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    (Point3::from(a.translation.vector) - Point3::from(b.translation.vector)).norm()
}
