//! ψ from the image alone (`vision.source = "vision"`): render the view of the head camera at
//! the plant's **true** head pose (the world the camera lives in), estimate the pose of the
//! tracked course marker from that image, and express the head's pose in Σ_R through the
//! marker's known placement. The vision process and the in-process runner both use
//! [`CameraSource`], so both produce the same ψ for the same states.
//!
//! The true head pose is used for two things only: to place the camera when rendering, and
//! to fill the message's `truth_*` fields for evaluation. The estimate itself sees the image,
//! the camera model, the marker model and the course map — and, for the very first frame,
//! the configured starting place `vision.start_head`.

use common::msg::{HeadPoseMsg, InvalidReason as WireReason, PlantState, PoseSource};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::camera::{Camera, Mount};
use crate::config::VisionConfig;
use crate::course::Course;
use crate::estimate::{Estimator, EstimatorConfig, InvalidReason};
use crate::image::Image;
use crate::render::{Noise, Renderer};
use crate::scene::Scene;
use crate::truth::{head_in_world, truth_psi};

/// Keep tracking a marker while its spheres stay this far inside the image, as a fraction of
/// the image width (hand over before it reaches the border).
const KEEP_MARGIN: f64 = 0.04;

/// How long a previous valid estimate is trusted for the plausibility test, s.
const PLAUSIBLE_WINDOW: f64 = 0.1;

/// Render + estimate, frame after frame. Deterministic: the same states give the same
/// messages, bit for bit.
#[derive(Debug, Clone)]
pub struct CameraSource {
    camera: Camera,
    mount: Mount,
    noise_sigma: f64,
    seed: u64,
    max_head_speed: f64,
    course: Course,
    scene: Scene,
    reference: common::Scene,
    renderer: Renderer,
    /// One estimator per colour code (a marker's model), indexed by marker k mod 6.
    estimators: Vec<Estimator>,
    image: Image,
    /// The marker being tracked.
    current: usize,
    /// Last valid ψ (R_T_H) and its capture time, s.
    last: Option<(f64, Isometry3<f64>)>,
    /// The valid ψ before `last`, for a constant-velocity prediction.
    before: Option<(f64, Isometry3<f64>)>,
    /// Camera period, s.
    period: f64,
    /// The prior head pose in Σ_R for the first frame.
    start: Isometry3<f64>,
    started: bool,
}

impl CameraSource {
    /// A camera source for `cfg`, the reference target frame Σ_R of `scene`.
    pub fn new(cfg: &VisionConfig, scene: &common::Scene) -> Result<Self, String> {
        cfg.validate()?;
        let c = &cfg.camera;
        let camera = Camera::with_hfov(c.width, c.height, c.hfov_deg);
        let mount = Mount::new(Vector3::from(c.offset), c.tilt_down_deg.to_radians());
        let course = Course::new(&cfg.course);
        let w_t_r = scene.target_pose();
        let render_scene = course.scene(&w_t_r);
        let codes = course.targets.len().min(6);
        let estimators = course.targets[..codes]
            .iter()
            .map(|t| {
                let mut e = EstimatorConfig::new(camera, t.clone());
                e.acquire = course.markers.len() == 1;
                Estimator::new(e, cfg.seed)
            })
            .collect();
        let s = cfg.start_head;
        let start = w_t_r.inverse()
            * Isometry3::from_parts(
                Translation3::new(s[0], s[1], s[2]),
                UnitQuaternion::identity(),
            );
        Ok(Self {
            camera,
            mount,
            noise_sigma: c.noise_sigma,
            seed: cfg.seed,
            max_head_speed: cfg.max_head_speed,
            course,
            scene: render_scene,
            reference: scene.clone(),
            renderer: Renderer::new(camera),
            estimators,
            image: Image::new(c.width, c.height),
            current: 0,
            last: None,
            before: None,
            period: 1.0 / cfg.rate_hz.max(1e-3),
            start,
            started: false,
        })
    }

    /// The last rendered image.
    pub fn image(&self) -> &Image {
        &self.image
    }

    /// The rendered world.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The rendered world, to change it (e.g. add occluders in tests).
    pub fn scene_mut(&mut self) -> &mut Scene {
        &mut self.scene
    }

    /// The marker being tracked (index into the course).
    pub fn current_marker(&self) -> usize {
        self.current
    }

    /// The head pose in Σ_R expected at time `t` s: the last valid ψ moved on at the velocity
    /// between the last two (if they are less than 50 ms apart and the last is less than
    /// 50 ms old), else the last valid ψ, else the starting place.
    fn predict(&self, t: f64) -> Isometry3<f64> {
        match (self.before, self.last) {
            (Some((t0, p0)), Some((t1, p1))) if t1 - t0 < 0.05 && t - t1 < 0.05 && t1 > t0 => {
                let k = (t - t1) / (t1 - t0);
                let dq = (p1.rotation * p0.rotation.inverse()).powf(k);
                let dt = (p1.translation.vector - p0.translation.vector) * k;
                Isometry3::from_parts(
                    Translation3::from(p1.translation.vector + dt),
                    dq * p1.rotation,
                )
            }
            (_, Some((_, p))) => p,
            _ => self.start,
        }
    }

    /// Capture the frame of `state` and estimate ψ from it. The message has `state_seq`,
    /// `t_sim_capture`, the estimate, quality, validity and reason, `source = Vision`, and the
    /// true pose in the `truth_*` fields (evaluation only); `seq` and the wall-clock stamps
    /// are the caller's.
    pub fn capture(&mut self, state: &PlantState) -> HeadPoseMsg {
        let truth = truth_psi(state, &self.reference);
        let cam_in_world = self.mount.camera_in_world(&head_in_world(state));
        let noise = (self.noise_sigma > 0.0).then(|| Noise {
            sigma: self.noise_sigma,
            seed: self.seed ^ state.seq.wrapping_mul(0x9E37_79B9_7F4A_7C15),
        });
        self.renderer
            .render(&self.scene, &cam_in_world, noise, &mut self.image);

        // Which marker, predicted from the last two valid ψ (or the starting place).
        let predicted = self.predict(state.t_sim);
        let keep = KEEP_MARGIN * f64::from(self.camera.width);
        let next = self
            .course
            .select(self.current, &predicted, &self.mount, &self.camera, keep);
        let lost = self
            .last
            .is_none_or(|(t0, _)| state.t_sim - t0 > 1e-9 + self.period);
        let code = next % self.estimators.len();
        let reseed =
            next != self.current || !self.started || (lost && self.course.markers.len() > 1);
        let est = if !reseed {
            self.estimators[code].estimate(&self.image)
        } else {
            // Hand over (or re-seed after a lost frame) from the predicted view. After a lost
            // frame the head may have turned a lot since the last valid ψ (it yaws ±30° with
            // the trunk's twist), so a few head yaws around the prediction are tried and the
            // best fit kept.
            let yaws: &[f64] = if self.started && !lost {
                &[0.0]
            } else {
                &[0.0, -10.0, 10.0, -20.0, 20.0, -30.0, 30.0]
            };
            let (st, sr) = if self.started && !lost {
                (0.01, 0.02)
            } else {
                (0.04, 0.08)
            };
            let mut best: Option<(Estimator, crate::Estimate)> = None;
            for yaw in yaws {
                let turned = predicted
                    * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw.to_radians());
                let view = self.course.view(next, &turned, &self.mount, &self.camera);
                let mut e = self.estimators[code].clone();
                e.track_from(&view.marker_in_camera, st, sr);
                let r = e.estimate(&self.image);
                let better = best.as_ref().is_none_or(|(_, b)| r.quality > b.quality);
                if better {
                    best = Some((e, r));
                }
                if r.is_valid() {
                    break;
                }
            }
            self.current = next;
            self.started = true;
            match best {
                Some((e, r)) => {
                    self.estimators[code] = e;
                    r
                }
                None => self.estimators[code].estimate(&self.image),
            }
        };
        // ψ = R_T_H = R_T_M · (C_T_M)⁻¹ · (H_T_C)⁻¹.
        let psi = self.course.markers[self.current]
            * est.pose.inverse()
            * self.mount.camera_in_head.inverse();
        let t = state.t_sim;
        let mut valid = est.valid.map_err(|r| match r {
            InvalidReason::OutOfView { .. } => WireReason::TargetNotVisible,
            InvalidReason::Occluded { .. } => WireReason::Occluded,
            InvalidReason::LowFitness { .. } => WireReason::NotConverged,
        });
        if valid.is_ok() {
            if let Some((t0, p0)) = self.last.filter(|(t0, _)| t - t0 <= PLAUSIBLE_WINDOW) {
                let jump = (psi.translation.vector - p0.translation.vector).norm();
                if jump > 0.02 + self.max_head_speed * (t - t0) {
                    valid = Err(WireReason::Implausible);
                }
            }
        }
        if valid.is_ok() {
            self.before = self.last;
            self.last = Some((t, psi));
        }
        let q = psi.rotation.quaternion();
        HeadPoseMsg {
            position: psi.translation.vector.into(),
            orientation: [q.w, q.i, q.j, q.k],
            quality: est.quality as f32,
            valid: u8::from(valid.is_ok()),
            invalid_reason: valid.err().map_or(WireReason::None, |r| r) as u8,
            source: PoseSource::Vision as u8,
            ..truth
        }
    }
}

/// Position error (m) and rotation error (rad) of a message's estimate against its truth
/// fields (evaluation only).
pub fn psi_error(msg: &HeadPoseMsg) -> (f64, f64) {
    let q = |o: [f64; 4]| {
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o[0], o[1], o[2], o[3]))
    };
    let dp = Vector3::from(msg.position) - Vector3::from(msg.truth_position);
    (
        dp.norm(),
        q(msg.orientation).angle_to(&q(msg.truth_orientation)),
    )
}

/// Error statistics of ψ against the truth over a run (evaluation only).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct PsiErrorStats {
    /// Frames captured.
    pub frames: u64,
    /// Frames with a valid estimate.
    pub valid: u64,
    /// Invalid frames by reason: not visible, occluded, not converged, implausible.
    pub invalid_not_visible: u64,
    /// See `invalid_not_visible`.
    pub invalid_occluded: u64,
    /// See `invalid_not_visible`.
    pub invalid_not_converged: u64,
    /// See `invalid_not_visible`.
    pub invalid_implausible: u64,
    /// Mean position error of the valid estimates, mm.
    pub position_mean_mm: f64,
    /// 95th percentile position error, mm.
    pub position_p95_mm: f64,
    /// Largest position error, mm.
    pub position_max_mm: f64,
    /// Mean rotation error of the valid estimates, degrees.
    pub rotation_mean_deg: f64,
    /// Largest rotation error, degrees.
    pub rotation_max_deg: f64,
    #[serde(skip)]
    pos: Vec<f64>,
    #[serde(skip)]
    rot: Vec<f64>,
}

impl PsiErrorStats {
    /// Add one message.
    pub fn add(&mut self, msg: &HeadPoseMsg) {
        self.frames += 1;
        if msg.valid != 0 {
            self.valid += 1;
            let (p, r) = psi_error(msg);
            self.pos.push(p * 1e3);
            self.rot.push(r.to_degrees());
            return;
        }
        match WireReason::try_from(msg.invalid_reason) {
            Ok(WireReason::Occluded) => self.invalid_occluded += 1,
            Ok(WireReason::NotConverged) => self.invalid_not_converged += 1,
            Ok(WireReason::Implausible) => self.invalid_implausible += 1,
            _ => self.invalid_not_visible += 1,
        }
    }

    /// Fill the summary fields from the samples added so far.
    pub fn finish(&mut self) {
        let mean = |v: &[f64]| {
            if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
        self.position_mean_mm = mean(&self.pos);
        self.position_max_mm = max(&self.pos);
        self.rotation_mean_deg = mean(&self.rot);
        self.rotation_max_deg = max(&self.rot);
        let mut s = self.pos.clone();
        s.sort_by(f64::total_cmp);
        self.position_p95_mm = s
            .get(((s.len() as f64 - 1.0) * 0.95).round().max(0.0) as usize)
            .copied()
            .unwrap_or(0.0);
    }

    /// One line for a summary.
    pub fn line(&self) -> String {
        format!(
            "{} frames, {} valid ({} not visible, {} occluded, {} not converged, {} implausible); position error mean {:.2} / p95 {:.2} / max {:.2} mm, rotation mean {:.3} / max {:.3}°",
            self.frames,
            self.valid,
            self.invalid_not_visible,
            self.invalid_occluded,
            self.invalid_not_converged,
            self.invalid_implausible,
            self.position_mean_mm,
            self.position_p95_mm,
            self.position_max_mm,
            self.rotation_mean_deg,
            self.rotation_max_deg
        )
    }
}

/// Where ψ comes from, for the vision process and the in-process runner alike.
#[derive(Debug, Clone)]
pub enum PsiSource {
    /// The true head pose (`vision.source = "truth"`), in the scene's Σ_R.
    Truth(common::Scene),
    /// The head camera and the estimator (`vision.source = "vision"`).
    Camera(Box<CameraSource>),
}

impl PsiSource {
    /// The source `cfg` asks for, with the reference target frame of `scene`.
    pub fn new(cfg: &VisionConfig, scene: &common::Scene) -> Result<Self, String> {
        Ok(match cfg.source {
            crate::Source::Truth => Self::Truth(scene.clone()),
            crate::Source::Vision => Self::Camera(Box::new(CameraSource::new(cfg, scene)?)),
        })
    }

    /// ψ for `state` (`seq` and wall-clock stamps are the caller's).
    pub fn capture(&mut self, state: &PlantState) -> HeadPoseMsg {
        match self {
            Self::Truth(scene) => truth_psi(state, scene),
            Self::Camera(c) => c.capture(state),
        }
    }

    /// Whether ψ comes from images (its errors are worth reporting).
    pub fn is_camera(&self) -> bool {
        matches!(self, Self::Camera(_))
    }
}

/// One ψ every this many plant states: the camera period `1 / rate_hz` in control periods
/// `dt` (s), at least 1; every state when `rate_hz` is 0.
pub fn frame_every(rate_hz: f64, dt: f64) -> u64 {
    if rate_hz > 0.0 && dt > 0.0 {
        (1.0 / (rate_hz * dt)).round().max(1.0) as u64
    } else {
        1
    }
}
