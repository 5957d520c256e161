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
//! by a pattern search (coordinate ascent; where both sides of a step fail, the vertex of the
//! parabola through the three fits is tried, then the step halves) on the same fitness. A
//! frame after a valid one evolves for `tracking_generations` only. While the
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
//! estimate is valid with quality ≥ `min_quality` and at least `min_spheres` judged. On a
//! course (`group_size` = spheres per marker), a marker none of whose spheres is found while
//! the other markers have `min_spheres` found is taken as absent from the world (knocked
//! over, or hidden whole) and left out of the quality.
//!
//! The image is read once per frame into the chroma plane (the `fitness` module: per pixel
//! (2R − G − B, G − B)), where both the match and the bilinear sample are cheap.
//!
//! **Files**: [`geometry`] (the pose, Kabsch, PnP, error metrics), `fitness` (the chroma
//! frame, the sample pattern, the sphere score), `ga` (the population, its evolution and the
//! pattern search), `polish` (centroids and PnP), [`acquire`] (finding the target without a
//! pose: the one-marker scan and the course's blob finder).
//!
//! **Acquisition** (one marker only, `acquire`). When the best hypothesis is poor (first
//! frame, target lost), the image is scanned once for pixels of the target colours; if at
//! least three colours show, two hypotheses built from their blobs (absolute orientation of
//! the model centres to the blob centres lifted to 3-D by their apparent size, and the last
//! good orientation placed at the blobs' centroid) are injected with a spread of mutants, and
//! the GA runs again. A course is re-acquired by [`acquire::find_markers`] instead.
//!
//! Everything is deterministic: f32 arithmetic in a fixed order and one seeded
//! [`common::SplitMix64`], so the same seed and the same images give bit-identical estimates.

pub mod acquire;
pub(crate) mod fitness;
mod ga;
pub mod geometry;
pub(crate) mod polish;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

pub use geometry::{facing_camera, position_error, rotation_error};

use acquire::ColourSums;
use camera::image::{ImageError, ImageView};
use camera::pinhole::Camera;
use camera::scene::Target;
use fitness::{ChromaImage, Fitness, SphereScore, STRIP_RINGS};
use ga::{Individual, Search};
use geometry::Pose;

/// Chroma (grey levels of 255) a pixel needs before it starts to match a sphere colour.
pub const CHROMA_THRESHOLD: f64 = 20.0;

/// Chroma range (grey levels) over which a pixel's match to a sphere colour rises from 0 to 1.
pub const CHROMA_RAMP: f64 = 50.0;

/// The GA's search effort and acceptance: the `[estimator.ga]` section (formerly
/// `[estimator.ga]`), and the part of [`EstimatorConfig`] a run configures.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaSettings {
    /// Pose hypotheses in the population.
    pub population: usize,
    /// GA generations per frame.
    pub generations: usize,
    /// GA generations of a frame that follows a valid one (tracking: the population, moved
    /// on by the prediction, starts near the pose). A frame after an invalid one, after a
    /// re-seed or relocalisation and the first frame run `generations`.
    pub tracking_generations: usize,
    /// Pattern-search sweeps over the six pose coordinates after the GA.
    pub refine_sweeps: usize,
    /// A pose coordinate of the pattern search is settled once its step has halved this many
    /// times (from half a pixel, 2 pixels in depth, 0.002 rad) and not tried again; the
    /// search ends when all six are. 0: every coordinate, every sweep.
    pub refine_halvings: usize,
    /// Further GA rounds (generations + refinement, wider steps) on the same image while the
    /// fit is poor (quality below `retry_below`, or invalid).
    pub retries: usize,
    /// Quality below which a frame is searched again (up to `retries` times), 0–1.
    pub retry_below: f64,
    /// After the search, polish the pose on the sub-pixel centroids of the spheres' colours
    /// (Gauss–Newton on their reprojection), when that keeps the fitness.
    pub polish: bool,
    /// Below this quality (mean sphere score, 0–1) an estimate is invalid.
    pub min_quality: f64,
    /// Spheres that must lie (at least half) in the image at the best pose for a valid
    /// estimate.
    pub min_spheres: usize,
    /// Spheres that would look smaller than this radius, pixels, are left out of the fitness
    /// (too few pixels to say anything; far markers of a course).
    pub min_radius_px: f64,
}

impl Default for GaSettings {
    /// The settings of a run (the course in the loop).
    fn default() -> Self {
        // The accuracy comes from the pattern search (its parabola steps and 4 halvings from
        // half a pixel); 8 hypotheses × 2 generations find the basin as well as 24 × 5 did,
        // and 1 generation suffices after a valid frame. On the benchmark's course this is
        // about 82 fitness evaluations per frame (`cargo bench -p vision -- --ga-320`).
        Self {
            population: 8,
            generations: 2,
            tracking_generations: 1,
            refine_halvings: 4,
            ..Self::full_effort()
        }
    }
}

impl GaSettings {
    /// The effort of the first version of the estimator, on every frame: 24 hypotheses,
    /// 5 generations, 10 refinement sweeps. The benchmark's baseline.
    pub fn full_effort() -> Self {
        Self {
            population: 24,
            generations: 5,
            tracking_generations: 5,
            refine_sweeps: 10,
            refine_halvings: 0,
            retries: 2,
            retry_below: 0.74,
            polish: true,
            min_quality: 0.68,
            min_spheres: 4,
            min_radius_px: 1.8,
        }
    }

    /// The settings of [`EstimatorConfig::new`]: one marker in view (the estimator's unit
    /// tests and the single-target benchmark).
    pub fn single_marker() -> Self {
        Self {
            population: 12,
            generations: 3,
            tracking_generations: 3,
            refine_sweeps: 4,
            refine_halvings: 0,
            retries: 0,
            retry_below: 0.0,
            polish: true,
            min_quality: 0.6,
            min_spheres: 6,
            min_radius_px: 1.5,
        }
    }

    /// Check the values; the error names the key (`estimator.ga.…`).
    pub fn validate(&self) -> Result<(), String> {
        let bad = |key: &str, v: f64, e: &str| {
            Err(format!("estimator config: `estimator.ga.{key}` = {v}: {e}"))
        };
        if self.population < 4 || self.population > 1000 {
            return bad("population", self.population as f64, "must be 4..=1000");
        }
        if self.refine_halvings > 30 {
            return bad(
                "refine_halvings",
                self.refine_halvings as f64,
                "must be 0..=30",
            );
        }
        if self.generations > 100 {
            return bad("generations", self.generations as f64, "must be 0..=100");
        }
        if self.tracking_generations > 100 {
            return bad(
                "tracking_generations",
                self.tracking_generations as f64,
                "must be 0..=100",
            );
        }
        if self.refine_sweeps > 100 {
            return bad(
                "refine_sweeps",
                self.refine_sweeps as f64,
                "must be 0..=100",
            );
        }
        if self.retries > 10 {
            return bad("retries", self.retries as f64, "must be 0..=10");
        }
        if !(self.retry_below.is_finite() && (0.0..=1.0).contains(&self.retry_below)) {
            return bad("retry_below", self.retry_below, "must be in [0, 1]");
        }
        if !(self.min_quality.is_finite() && (0.0..1.0).contains(&self.min_quality)) {
            return bad("min_quality", self.min_quality, "must be in [0, 1)");
        }
        if !(self.min_radius_px.is_finite() && self.min_radius_px >= 0.5) {
            return bad("min_radius_px", self.min_radius_px, "must be >= 0.5 pixels");
        }
        Ok(())
    }
}

/// Settings of the GA estimator: the configured [`GaSettings`] and what the tracker sets up.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorConfig {
    /// The camera the images come from.
    pub camera: Camera,
    /// The target model (sphere centres in Σ_R, radii, colours).
    pub target: Target,
    /// Initial guess of the pose of Σ_R in Σ_C (translation in m); the first population is
    /// spread around it.
    pub prior: Isometry3<f64>,
    /// The search effort and acceptance (`[estimator.ga]`).
    pub ga: GaSettings,
    /// Hypotheses kept unchanged into the next generation.
    pub elite: usize,
    /// Smallest mutation step of the position, m (standard deviation per axis).
    pub min_step_position: f64,
    /// Smallest mutation step of the orientation, rad (standard deviation per axis).
    pub min_step_rotation: f64,
    /// Chroma (grey levels of 255) a pixel needs before it starts to match a sphere colour.
    pub chroma_threshold: f64,
    /// Chroma range (grey levels) over which the match rises from 0 to 1.
    pub chroma_ramp: f64,
    /// Scan the whole image for the target colours after a poor fit (global re-acquisition).
    /// Off when several markers may be in view: their blobs would merge; a course re-seeds
    /// the tracker from its prediction instead ([`Estimator::track_from`]).
    pub acquire: bool,
    /// The model's spheres come in rigid groups of this many consecutive spheres (the
    /// markers of a course, 6 each). A group none of whose spheres is found where the pose
    /// puts them, while the other groups have `min_spheres` found, is taken as absent from
    /// the world (knocked over, or hidden whole) and left out of the quality. 0: one group.
    pub group_size: usize,
    /// Threads a fitness evaluation's spheres are scored on, this one included
    /// ([`crate::par::Team`]; 1: this thread only). The estimates are the same, bit for
    /// bit, for any value.
    pub threads: usize,
}

impl EstimatorConfig {
    /// Defaults for `camera` and `target` ([`GaSettings::single_marker`]), with the prior:
    /// target 1 m straight ahead, facing the camera (Σ_R x away from the camera, y left, z up).
    pub fn new(camera: Camera, target: Target) -> Self {
        Self {
            camera,
            target,
            prior: Isometry3::from_parts(Translation3::new(0.0, 0.0, 1.0), facing_camera()),
            ga: GaSettings::single_marker(),
            elite: 2,
            min_step_position: 0.002,
            min_step_rotation: 0.005,
            chroma_threshold: CHROMA_THRESHOLD,
            chroma_ramp: CHROMA_RAMP,
            acquire: true,
            group_size: 0,
            threads: 1,
        }
    }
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
    /// The image is not of the camera's resolution (nothing was estimated).
    #[error("bad image: {0}")]
    Image(ImageError),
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
    /// Groups of spheres (markers) judged absent and left out of the counts.
    absent: usize,
}

/// A sphere scoring above this is found in the image where the pose puts it.
const VISIBLE_SCORE: f32 = 0.3;

/// What the estimator has spent, counted since it was made (diagnosis and benchmarks; the
/// counts do not change any estimate).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Work {
    /// Images estimated ([`Estimator::estimate`] calls with an image of the right size).
    pub frames: u64,
    /// Fitness evaluations of a pose (each over the frame's active spheres).
    pub evaluations: u64,
    /// Further GA rounds on a poor frame (quality below `retry_below`, or invalid).
    pub retry_rounds: u64,
    /// Frames that ran at least one further round.
    pub retried_frames: u64,
    /// Acquisition scans of the whole image (one-marker models).
    pub scans: u64,
}

impl Counts {
    /// Enough of the model in view, matching well enough, for a valid estimate.
    fn good(&self, cfg: &EstimatorConfig) -> bool {
        self.in_view >= self.need && f64::from(self.quality) >= cfg.ga.min_quality
    }
}

/// The 1-step GA pose estimator. Holds the population between frames. A tracked frame
/// allocates nothing; an acquisition (after a poor fit) allocates a few small vectors.
///
/// Cost per frame: about population × (generations + 1) (`tracking_generations` after a
/// valid frame) + up to 18 × refine_sweeps fitness evaluations (fewer with
/// `refine_halvings`) of the active spheres × 38 samples, independent of the image
/// resolution.
#[derive(Debug, Clone)]
pub struct Estimator {
    config: EstimatorConfig,
    fitness: Fitness,
    /// The frame being estimated, on the chroma plane (reused from frame to frame).
    frame: ChromaImage,
    search: Search,
    sums: Vec<ColourSums>,
    last_good: Option<Pose>,
    last_best: Pose,
    /// Motion of the target in Σ_C between the last two valid frames (rotation about the
    /// pivot, displacement of the pivot), used as a constant-velocity prediction.
    motion: Option<(UnitQuaternion<f32>, Vector3<f32>)>,
    /// Whether the last frame gave a valid estimate.
    last_valid: bool,
    /// The spheres taking part in this frame's fitness (near the view at the predicted pose,
    /// big enough), indices into the model's spheres.
    active: Vec<usize>,
    /// Scratch: whether each active sphere is hidden by a nearer one.
    hidden: Vec<bool>,
    /// Scratch: the active spheres' scores at a pose ([`Estimator::counts`]).
    scores: Vec<SphereScore>,
    /// What has been spent so far.
    work: Work,
}

/// The polished pose is taken if its fitness is at most this much below the searched one's.
const POLISH_FIT_SLACK: f32 = 0.01;

/// Fraction of the last frame's motion predicted for the next (damped constant velocity).
const PREDICTION_GAIN: f32 = 1.0;

impl Estimator {
    /// An estimator with the population spread around `config.prior`, randomness from `seed`,
    /// its fitness evaluations split over `config.threads` threads (if a helper thread cannot
    /// be started, it says so on stderr and evaluates on the calling thread alone: the same
    /// estimates).
    pub fn new(config: EstimatorConfig, seed: u64) -> Self {
        let mut fitness = Fitness::new(
            config.camera,
            &config.target,
            config.chroma_threshold,
            config.chroma_ramp,
        );
        if config.threads > 1 {
            match crate::par::Team::new(config.threads, "vision-fit") {
                Ok(team) => fitness.split_over(std::sync::Arc::new(team)),
                Err(e) => eprintln!(
                    "vision: cannot start the estimator's helper threads ({e}); estimating on one thread"
                ),
            }
        }
        let n = config.ga.population.max(config.elite + 2);
        let mut est = Self {
            fitness,
            frame: ChromaImage::default(),
            search: Search::new(n, seed),
            sums: vec![ColourSums::default(); config.target.spheres.len()],
            last_good: None,
            last_best: Pose::from_iso(&config.prior),
            motion: None,
            last_valid: false,
            active: Vec::with_capacity(config.target.spheres.len()),
            hidden: Vec::with_capacity(config.target.spheres.len()),
            scores: Vec::with_capacity(config.target.spheres.len()),
            work: Work::default(),
            config,
        };
        est.reset();
        est
    }

    /// The settings.
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// What the estimator has spent since it was made (a clone carries the counts on).
    pub fn work(&self) -> Work {
        self.work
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
        let n = self.config.ga.population.max(self.config.elite + 2);
        self.search.restart(centre, n, step_t, step_r);
    }

    /// Estimate the target pose in `image`, advancing the population by one frame. An image
    /// not of the configured camera's resolution gives an invalid estimate
    /// ([`InvalidReason::Image`]) and leaves the track as it was.
    pub fn estimate(&mut self, image: &ImageView) -> Estimate {
        let cam = self.config.camera;
        if let Err(e) = image.expect_size(cam.width, cam.height) {
            return Estimate {
                pose: self.last_best.to_iso(),
                quality: 0.0,
                valid: Err(InvalidReason::Image(e)),
                active: 0,
                in_view: 0,
            };
        }
        self.fitness.wake();
        self.frame.fill(image);
        // The previous best where it was, in case the head reversed (the rest are moved by
        // the constant-velocity prediction).
        let unmoved = self.search.leader();
        if let Some(m) = self.motion {
            for k in 0..self.search.pop.len() {
                self.search.pop[k].pose = self.search.moved(self.search.pop[k].pose, m);
            }
        }
        let lead = self.search.leader().pose;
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
            self.search.replace_worst(unmoved);
        }
        // Tracking (the last frame valid), the first round may evolve less; further rounds
        // and the acquisition's run `generations`.
        let first_generations = if self.last_valid {
            self.config.ga.tracking_generations
        } else {
            self.config.ga.generations
        };
        let (generations, elite, sweeps, halvings) = (
            self.config.ga.generations,
            self.config.elite,
            self.config.ga.refine_sweeps,
            self.config.ga.refine_halvings,
        );
        let fx = cam.fx as f32;
        self.work.frames += 1;
        let mut evaluations = 0u64;
        let (fitness, active, search, frame) =
            (&self.fitness, &self.active, &mut self.search, &self.frame);
        let mut fit = |p: &Pose| {
            evaluations += 1;
            fitness.fitness(p, active, frame)
        };
        search.score_all(&mut fit);
        search.evolve(first_generations, elite, &mut fit);
        let mut best = search.refine(search.best(), sweeps, halvings, fx, &mut fit);
        let mut counts = self.counts(&best.pose);
        // A poor fit is more often a search that fell short than a bad image: search again
        // from the population with wider steps (a few times at most) while the quality is
        // below `retry_below`.
        for round in 0..self.config.ga.retries {
            if counts.good(&self.config) && f64::from(counts.quality) >= self.config.ga.retry_below
            {
                break;
            }
            self.work.retry_rounds += 1;
            self.work.retried_frames += u64::from(round == 0);
            let (fitness, active, search, frame) =
                (&self.fitness, &self.active, &mut self.search, &self.frame);
            let mut fit = |p: &Pose| {
                evaluations += 1;
                fitness.fitness(p, active, frame)
            };
            search.step_t = (2.0 * search.step_t).min(0.05);
            search.step_r = (2.0 * search.step_r).min(0.1);
            search.replace_worst(best);
            search.evolve(generations, elite, &mut fit);
            let again = search.refine(search.best(), sweeps, halvings, fx, &mut fit);
            if again.fit > best.fit {
                best = again;
                counts = self.counts(&best.pose);
            }
        }

        if self.config.ga.polish && counts.good(&self.config) {
            if let Some(p) =
                polish::polish(&self.fitness, &cam, &self.active, &best.pose, &self.frame)
            {
                let fit = self.fitness.fitness(&p, &self.active, &self.frame);
                evaluations += 1;
                if fit >= best.fit - POLISH_FIT_SLACK {
                    best = Individual { pose: p, fit };
                    counts = self.counts(&best.pose);
                }
            }
        }

        let mut present = usize::MAX; // colours found by an acquisition scan, if one ran
        if !counts.good(&self.config) && self.config.acquire {
            self.work.scans += 1;
            present = acquire::scan(&self.fitness, &self.frame, &mut self.sums);
            if present >= 3 {
                self.inject_from_scan();
                let (fitness, active, search, frame) =
                    (&self.fitness, &self.active, &mut self.search, &self.frame);
                let mut fit = |p: &Pose| {
                    evaluations += 1;
                    fitness.fitness(p, active, frame)
                };
                search.score_all(&mut fit);
                search.evolve(generations, elite, &mut fit);
                let again = search.refine(search.best(), sweeps, halvings, fx, &mut fit);
                if again.fit > best.fit {
                    best = again;
                    counts = self.counts(&best.pose);
                }
            }
        }
        // Keep the refined best in the population in place of the worst.
        self.search.replace_worst(best);
        self.work.evaluations += evaluations;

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

    /// Replace the worse half of the population with hypotheses built from the colour sums
    /// of the last scan, and mutants of them.
    fn inject_from_scan(&mut self) {
        let q = self.last_good.map_or(self.last_best.q, |p| p.q);
        let seeds = acquire::seeds_from_scan(&self.fitness, &self.sums, &self.config.camera, q);
        let search = &mut self.search;
        search.pop.sort_by(|a, b| b.fit.total_cmp(&a.fit));
        let n = search.pop.len();
        let half = n / 2;
        let mut k = half;
        let (st, sr) = (search.step_t, search.step_r);
        search.step_t = 0.02;
        search.step_r = 0.08;
        while k < n {
            for seed in seeds.iter().flatten() {
                if k >= n {
                    break;
                }
                let pose = if k < half + 2 {
                    *seed
                } else {
                    search.mutate(*seed, 1.0)
                };
                search.pop[k] = Individual::unscored(pose);
                k += 1;
            }
            if seeds.iter().all(Option::is_none) {
                break;
            }
        }
        (search.step_t, search.step_r) = (st.max(0.01), sr.max(0.04));
    }

    /// Choose this frame's active spheres from the pose `at`: in front of the camera, at
    /// least `min_radius_px` big, centre within a quarter of the image width beyond the
    /// border (the search may move them in). Sets the pivot to their centroid weighted by
    /// apparent area. With acquisition on and nothing near the view, all spheres (the scan
    /// may find them).
    fn select_active(&mut self, at: &Pose) {
        let cam = self.config.camera;
        let (fx, fy, cx, cy) = (cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
        let (w, h) = (cam.width as f32, cam.height as f32);
        let margin = 0.25 * w;
        let rot = at.q.to_rotation_matrix().into_inner();
        let min_r = self.config.ga.min_radius_px as f32;
        let spheres = &self.fitness.spheres;
        self.active.clear();
        for (k, s) in spheres.iter().enumerate() {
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
            let s = &spheres[k];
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
            self.active.extend(0..spheres.len());
        }
        // Weighted by apparent area: the near markers, which the fit rests on, dominate.
        let (mut sum, mut wsum) = (Vector3::zeros(), 0.0f32);
        for &k in &self.active {
            let s = &spheres[k];
            let z = (rot * s.centre + at.t).z.max(0.2);
            let w = (s.radius / z).powi(2);
            sum += s.centre * w;
            wsum += w;
        }
        if wsum > 0.0 {
            self.search.pivot = sum / wsum;
        }
    }

    /// How the active spheres fare at `pose`.
    fn counts(&mut self, pose: &Pose) -> Counts {
        let rot = pose.q.to_rotation_matrix().into_inner();
        // Each active sphere scored once (into the reused scratch, in the order of `active`).
        let mut scores = std::mem::take(&mut self.scores);
        scores.clear();
        scores.extend(
            self.active
                .iter()
                .map(|&k| self.fitness.sphere_score(&rot, &pose.t, k, &self.frame)),
        );
        let c = self.counts_of(&scores);
        self.scores = scores;
        c
    }

    /// [`Estimator::counts`] from the active spheres' scores (`scores[n]` of `active[n]`).
    fn counts_of(&self, scores: &[SphereScore]) -> Counts {
        let size = self.config.group_size;
        let group = |k: usize| k.checked_div(size).unwrap_or(0);
        // Spheres of the whole model whose colour is found: other groups explain the image
        // when they alone have `min_spheres` of them.
        let visible_total = scores.iter().filter(|s| s.score > VISIBLE_SCORE).count();
        let mut c = Counts::default();
        let mut sum = 0.0;
        let mut absent_spheres = 0;
        // Group by group (the active spheres are in model order): a group none of whose
        // judged spheres is found, while the others explain the image, is absent from the
        // world (a marker knocked over or hidden whole) and left out of the quality.
        let mut start = 0;
        while start < self.active.len() {
            let g = group(self.active[start]);
            let end = self.active[start..]
                .iter()
                .position(|&k| group(k) != g)
                .map_or(self.active.len(), |n| start + n);
            let (mut in_view, mut visible, mut gsum) = (0, 0, 0.0);
            for s in &scores[start..end] {
                if s.seen {
                    in_view += 1;
                    gsum += s.score;
                }
                visible += usize::from(s.score > VISIBLE_SCORE);
            }
            let explained_by_others = visible_total - visible >= self.config.ga.min_spheres.max(3);
            if in_view > 0 && visible == 0 && explained_by_others {
                c.absent += 1;
                absent_spheres += end - start;
            } else {
                c.in_view += in_view;
                c.visible += visible;
                sum += gsum;
            }
            start = end;
        }
        c.need = self
            .config
            .ga
            .min_spheres
            .min(self.active.len() - absent_spheres)
            .max(1);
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
            counts.visible >= 3 && f64::from(counts.quality) >= 0.5 * self.config.ga.min_quality;
        let in_view = match self.last_good {
            Some(p) if !explains => {
                let edge = 0.1 * self.config.camera.width as f32;
                let inside = self.inside(&p, edge);
                if inside >= self.config.ga.min_spheres.min(self.fitness.spheres.len()) {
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
        self.fitness
            .spheres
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

    /// After a frame: set the mutation steps from the motion of the best pose (so that a
    /// faster-moving head is searched more widely) and widen them when lost.
    fn adapt(&mut self, best: &Individual, valid: bool) {
        let (min_t, min_r) = (
            self.config.min_step_position as f32,
            self.config.min_step_rotation as f32,
        );
        let search = &mut self.search;
        // What the prediction missed this frame (or the whole motion without one), at the
        // pivot.
        let predicted = match self.motion {
            Some(m) => search.moved(self.last_best, m),
            None => self.last_best,
        };
        let miss_t =
            (search.pivot_in_camera(&best.pose) - search.pivot_in_camera(&predicted)).norm();
        let miss_r = best.pose.q.angle_to(&predicted.q);
        if valid {
            search.step_t = (1.5 * miss_t).clamp(min_t, 0.05);
            search.step_r = (1.5 * miss_r).clamp(min_r, 0.1);
            // Only from two consecutive valid frames; damped, as the estimates are noisy.
            self.motion = self.last_valid.then(|| {
                let prev = self.last_best;
                let dq = (best.pose.q * prev.q.inverse()).powf(PREDICTION_GAIN);
                let dc = search.pivot_in_camera(&best.pose) - search.pivot_in_camera(&prev);
                (dq, dc * PREDICTION_GAIN)
            });
            self.last_good = Some(best.pose);
        } else {
            search.step_t = (2.0 * search.step_t).clamp(min_t, 0.1);
            search.step_r = (2.0 * search.step_r).clamp(min_r, 0.3);
            self.motion = None;
        }
        self.last_best = best.pose;
        self.last_valid = valid;
    }
}
