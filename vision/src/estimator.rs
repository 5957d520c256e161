//! The estimator seam: what turns one camera image into the pose of the course in the
//! camera, [`PoseEstimator`], and the estimators behind it by name
//! ([`crate::config::EstimatorKind`]).
//!
//! An estimator is made for one camera model (intrinsics of the `[camera]` the frames come
//! from) and one surveyed course map (the `[course]`, all its markers as one rigid model in
//! the reference frame Σ_R, [`camera::Course::model`]). Frame after frame it returns the pose
//! of Σ_R in the camera frame Σ_C (C_T_R, OpenCV optical frame: x right, y down, z along the
//! view; m), or an invalid estimate with its reason. The prior is its own (its last estimates)
//! unless the [`crate::Tracker`] gives it one ([`PoseEstimator::track_from`]: the starting
//! place, a prediction after lost frames, a relocalised marker). The tracker turns C_T_R into
//! ψ (the head in Σ_R) through the nominal mount, gates it for plausibility and fills the
//! message; an estimator never sees the true pose.

use nalgebra::Isometry3;

use camera::course::Course;
use camera::image::ImageView;
use camera::pinhole::Camera;

use crate::config::{EstimatorKind, EstimatorSection};
use crate::estimate::{Estimate, Estimator, EstimatorConfig, Work};

/// A pose estimator behind the [`crate::Tracker`].
///
/// Deterministic: the same calls with the same images give the same estimates, bit for bit.
pub trait PoseEstimator: std::fmt::Debug + Send {
    /// Which estimator this is (`estimator.kind`).
    fn kind(&self) -> EstimatorKind;

    /// The pose of Σ_R in Σ_C (translation in m) seen in `image`, the next frame of the
    /// camera the estimator was made for; invalid with its reason when it cannot say. An image
    /// of another size is an invalid estimate ([`crate::InvalidReason::Image`]), not a panic.
    fn estimate(&mut self, image: &ImageView) -> Estimate;

    /// Take `pose` (C_T_R, translation in m) as the prior of the next frame, uncertain by
    /// about `position_spread` m and `rotation_spread` rad, and forget the motion so far.
    fn track_from(&mut self, pose: &Isometry3<f64>, position_spread: f64, rotation_spread: f64);

    /// What it has spent since it was made (a clone carries the counts on).
    fn work(&self) -> Work;

    /// A copy with the same state (the tracker tries hypotheses on copies and keeps the best).
    fn clone_box(&self) -> Box<dyn PoseEstimator>;
}

impl Clone for Box<dyn PoseEstimator> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

impl PoseEstimator for Estimator {
    fn kind(&self) -> EstimatorKind {
        EstimatorKind::Ga
    }

    fn estimate(&mut self, image: &ImageView) -> Estimate {
        Estimator::estimate(self, image)
    }

    fn track_from(&mut self, pose: &Isometry3<f64>, position_spread: f64, rotation_spread: f64) {
        Estimator::track_from(self, pose, position_spread, rotation_spread);
    }

    fn work(&self) -> Work {
        Estimator::work(self)
    }

    fn clone_box(&self) -> Box<dyn PoseEstimator> {
        Box::new(self.clone())
    }
}

/// The estimator `cfg.kind` for images of `camera` and the surveyed `course`, with the
/// settings of `cfg` (its threads resolved as in lockstep and in process,
/// [`EstimatorSection::resolved_threads`]).
pub fn make(cfg: &EstimatorSection, camera: Camera, course: &Course) -> Box<dyn PoseEstimator> {
    match cfg.kind {
        EstimatorKind::Ga => {
            let mut e = EstimatorConfig::new(camera, course.model());
            // A lone marker may be searched for over the whole image; on a course the blobs
            // of several markers would merge, so re-acquisition goes by the prediction.
            e.acquire = course.markers.len() == 1;
            // A marker knocked over or hidden whole is left out of the quality.
            e.group_size = course.targets.first().map_or(0, |t| t.spheres.len());
            e.ga = cfg.ga.clone();
            e.threads = cfg.resolved_threads(false);
            Box::new(Estimator::new(e, cfg.seed))
        }
        EstimatorKind::Pnp => Box::new(crate::pnp::PnpEstimator::new(
            cfg.pnp.clone(),
            camera,
            course.model(),
        )),
    }
}
