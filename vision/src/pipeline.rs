//! ψ from the image alone (`vision.source = "vision"`): render the view of the head camera at
//! the plant's **true** head pose (the world the camera lives in), estimate the pose of the
//! course (all its markers as one model in Σ_R) in the camera from that image, and invert it
//! into the head's pose in Σ_R. The vision process and the in-process runner both use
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
use crate::relocate::find_markers;
use crate::render::{Noise, Renderer};
use crate::scene::Scene;
use crate::truth::{head_in_world, truth_psi};

/// A valid ψ farther than this from the previous valid one (plus the head's travel at
/// `max_head_speed`) is implausible, m.
const PLAUSIBLE_JUMP: f64 = 0.02;

/// How long a previous valid estimate is trusted for the plausibility test, s.
const PLAUSIBLE_WINDOW: f64 = 0.1;

/// The head velocity used to predict across lost frames is the mean over about this long
/// of valid ψ, s (a step or two: the sway and bob average out, the walking speed stays).
const VELOCITY_WINDOW: f64 = 0.5;

/// Head yaws (degrees, about z_H) tried around the prediction when re-seeding after a lost
/// frame; the head yaws by up to ±40° with the trunk's twist.
const RESEED_YAWS: [f64; 9] = [0.0, -10.0, 10.0, -20.0, 20.0, -30.0, 30.0, -40.0, 40.0];

/// Offsets along x_R (m) tried with each yaw: the prediction's along-path error grows with
/// the time lost.
const RESEED_SHIFTS: [f64; 3] = [0.0, -0.06, 0.06];

/// Re-seeds tried per lost frame (the next frame goes on through the yaw × shift list),
/// bounding the cost of a lost frame to about this many tracked ones.
const RESEEDS_PER_FRAME: usize = 3;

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
    /// The estimator, matching the whole course ([`Course::model`]) as one rigid model in Σ_R.
    estimator: Estimator,
    image: Image,
    /// The last frame's estimate.
    estimate: Option<crate::Estimate>,
    /// Last valid ψ (R_T_H) and its capture time, s.
    last: Option<(f64, Isometry3<f64>)>,
    /// Recent valid head positions in Σ_R with their times, oldest first (for the velocity).
    track: std::collections::VecDeque<(f64, Vector3<f64>)>,
    /// Camera period, s.
    period: f64,
    /// The prior head pose in Σ_R for the first frame.
    start: Isometry3<f64>,
    /// An implausible ψ and its time, kept to see whether the next frame confirms it.
    pending: Option<(f64, Isometry3<f64>)>,
    /// Frames since the last valid one (0 while tracking); picks the re-seed yaws.
    lost_frames: usize,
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
        let mut e = EstimatorConfig::new(camera, course.model());
        // A lone marker may be searched for over the whole image; on a course the blobs of
        // several markers would merge, so re-acquisition goes by the prediction instead.
        e.acquire = course.markers.len() == 1;
        let x = &cfg.estimator;
        e.population = x.population;
        e.generations = x.generations;
        e.refine_sweeps = x.refine_sweeps;
        e.retries = x.retries;
        e.retry_below = x.retry_below;
        e.polish = x.polish;
        e.min_quality = x.min_quality;
        e.min_spheres = x.min_spheres;
        e.min_radius_px = x.min_radius_px;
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
            estimator: Estimator::new(e, cfg.seed),
            image: Image::new(c.width, c.height),
            estimate: None,
            last: None,
            track: std::collections::VecDeque::new(),
            period: 1.0 / cfg.rate_hz.max(1e-3),
            start,
            pending: None,
            lost_frames: 0,
            started: false,
        })
    }

    /// The estimate of the last frame (pose of Σ_R in the camera), for diagnosis.
    pub fn last_estimate(&self) -> Option<&crate::Estimate> {
        self.estimate.as_ref()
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

    /// The head pose in Σ_R expected at time `t` s: the last valid ψ moved on at the mean
    /// velocity of the recent valid ψ (for at most 2 s), else the starting place.
    fn predict(&self, t: f64) -> Isometry3<f64> {
        let velocity = match (self.track.front(), self.track.back()) {
            (Some((t0, p0)), Some((t1, p1))) if t1 - t0 > 0.5 * VELOCITY_WINDOW => {
                (p1 - p0) / (t1 - t0)
            }
            _ => Vector3::zeros(),
        };
        match self.last {
            Some((t1, p)) => {
                let dt = (t - t1).clamp(0.0, 2.0);
                Isometry3::from_parts(
                    Translation3::from(p.translation.vector + velocity * dt),
                    p.rotation,
                )
            }
            None => self.start,
        }
    }

    /// After a lost frame: find markers in the image by their colours, take each (best
    /// first, at most two) as the course marker of its code nearest the prediction (within
    /// 2 m), and track from there. The estimate if one is valid.
    fn relocate(&mut self, t: f64) -> Option<crate::Estimate> {
        let cfg = self.estimator.config();
        let codes = &self.course.targets[..self.course.targets.len().min(6)];
        let found = find_markers(
            &self.image,
            &self.camera,
            codes,
            cfg.chroma_threshold,
            cfg.chroma_ramp,
        );
        let predicted = self.predict(t).translation.vector;
        let cam_in_head = self.mount.camera_in_head;
        for sight in found.iter().take(2) {
            // C_T_R = C_T_Mk · (R_T_Mk)⁻¹ for the marker k of this code nearest the prediction.
            let best = (sight.code..self.course.markers.len())
                .step_by(codes.len())
                .map(|k| {
                    let c_t_r = sight.marker_in_camera * self.course.markers[k].inverse();
                    let head = c_t_r.inverse() * cam_in_head.inverse();
                    (c_t_r, (head.translation.vector - predicted).norm())
                })
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let Some((c_t_r, dist)) = best.filter(|b| b.1 < 2.0) else {
                continue;
            };
            let _ = dist;
            let mut e = self.estimator.clone();
            e.track_from(&c_t_r, 0.01, 0.02);
            let r = e.estimate(&self.image);
            if r.is_valid() {
                self.estimator = e;
                return Some(r);
            }
        }
        None
    }

    /// Re-seed from the prediction at time `t`: the head may have turned a lot since the last
    /// valid ψ, so straight from the prediction first, then two of the turned and shifted
    /// ones (a different two each lost frame); the best fit is kept.
    fn reseed(&mut self, t: f64) -> crate::Estimate {
        let predicted = self.predict(t);
        let turns = RESEED_YAWS.len() * RESEED_SHIFTS.len() - 1;
        let first = (self.lost_frames * (RESEEDS_PER_FRAME - 1)) % turns;
        let mut best: Option<(Estimator, crate::Estimate)> = None;
        for n in 0..RESEEDS_PER_FRAME {
            let k = if n == 0 {
                0
            } else {
                1 + (first + n - 1) % turns
            };
            let yaw = RESEED_YAWS[k % RESEED_YAWS.len()].to_radians();
            let shift = RESEED_SHIFTS[k / RESEED_YAWS.len()];
            let turned = Translation3::new(shift, 0.0, 0.0)
                * predicted
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
            let mut e = self.estimator.clone();
            e.track_from(&self.reference_in_camera(&turned), 0.02, 0.02);
            let r = e.estimate(&self.image);
            if best.as_ref().is_none_or(|(_, b)| r.quality > b.quality) {
                best = Some((e, r));
            }
            if r.is_valid() {
                break;
            }
        }
        let (e, r) = best.expect("RESEEDS_PER_FRAME > 0");
        self.estimator = e;
        r
    }

    /// Σ_R in the camera (C_T_R) for a head at `head` (R_T_H).
    fn reference_in_camera(&self, head: &Isometry3<f64>) -> Isometry3<f64> {
        (head * self.mount.camera_in_head).inverse()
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

        let t = state.t_sim;
        let lost = self.last.is_none_or(|(t0, _)| t - t0 > 1e-9 + self.period);
        let est = if !self.started {
            let e = self.reseed(t);
            self.started = true;
            e
        } else {
            // Go on tracking; after a lost frame, if that fails, look for markers from
            // scratch, then try seeds around the prediction.
            let own = self.estimator.estimate(&self.image);
            if own.is_valid() || !lost {
                own
            } else if let Some(found) = self.relocate(t) {
                found
            } else {
                let kept = self.estimator.clone();
                let r = self.reseed(t);
                if r.quality >= own.quality {
                    r
                } else {
                    self.estimator = kept;
                    own
                }
            }
        };
        self.estimate = Some(est);
        // ψ = R_T_H = (C_T_R)⁻¹ · (H_T_C)⁻¹.
        let psi = est.pose.inverse() * self.mount.camera_in_head.inverse();
        let mut valid = est.valid.map_err(|r| match r {
            InvalidReason::OutOfView { .. } => WireReason::TargetNotVisible,
            InvalidReason::Occluded { .. } => WireReason::Occluded,
            InvalidReason::LowFitness { .. } => WireReason::NotConverged,
        });
        if valid.is_ok() {
            // Against the last valid ψ; an implausible one that the next frame confirms
            // replaces it (the last valid one was the outlier).
            let near = |p: Option<(f64, Isometry3<f64>)>| {
                p.filter(|(t0, _)| t - t0 <= PLAUSIBLE_WINDOW)
                    .is_none_or(|(t0, p0)| {
                        (psi.translation.vector - p0.translation.vector).norm()
                            <= PLAUSIBLE_JUMP + self.max_head_speed * (t - t0)
                    })
            };
            let confirmed = self.pending.is_some() && near(self.pending);
            if !near(self.last) && !confirmed {
                valid = Err(WireReason::Implausible);
                self.pending = Some((t, psi));
            } else {
                self.pending = None;
            }
        }
        if valid.is_ok() {
            self.track.push_back((t, psi.translation.vector));
            while self
                .track
                .front()
                .is_some_and(|(t0, _)| t - t0 > VELOCITY_WINDOW)
            {
                self.track.pop_front();
            }
            self.last = Some((t, psi));
            self.lost_frames = 0;
        } else {
            self.lost_frames += 1;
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

/// One row of `psi.csv`: a camera frame's ψ (in Σ_R), its validity, and the truth beside it
/// (evaluation only).
#[derive(Debug, Clone, Copy)]
pub struct PsiRecord(pub HeadPoseMsg);

impl common::csvlog::CsvRecord for PsiRecord {
    fn header() -> String {
        "t,valid,reason,quality,x,y,z,qw,qx,qy,qz,truth_x,truth_y,truth_z,truth_qw,truth_qx,truth_qy,truth_qz,position_error_mm,rotation_error_deg".into()
    }

    fn write_row(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        let m = &self.0;
        let (pe, re) = psi_error(m);
        let [x, y, z] = m.position;
        let [qw, qx, qy, qz] = m.orientation;
        let [tx, ty, tz] = m.truth_position;
        let [tw, ti, tj, tk] = m.truth_orientation;
        write!(
            w,
            "{},{},{},{},{x},{y},{z},{qw},{qx},{qy},{qz},{tx},{ty},{tz},{tw},{ti},{tj},{tk},{},{}",
            m.t_sim_capture,
            m.valid,
            m.invalid_reason,
            m.quality,
            pe * 1e3,
            re.to_degrees()
        )
    }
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

    /// Add one error sample of a valid ψ: position error (m) and rotation error (rad).
    pub fn add_error(&mut self, position_m: f64, rotation_rad: f64) {
        self.frames += 1;
        self.valid += 1;
        self.pos.push(position_m * 1e3);
        self.rot.push(rotation_rad.to_degrees());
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
            "{} frames, {} valid ({} not visible, {} occluded, {} not converged, {} implausible); {}",
            self.frames,
            self.valid,
            self.invalid_not_visible,
            self.invalid_occluded,
            self.invalid_not_converged,
            self.invalid_implausible,
            self.error_line()
        )
    }

    /// The errors alone, for a summary.
    pub fn error_line(&self) -> String {
        format!(
            "position error mean {:.2} / p95 {:.2} / max {:.2} mm, rotation mean {:.3} / max {:.3}°",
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
    /// The true head pose (`vision.source = "truth"`), in the scene's Σ_R, with optional
    /// white noise on the position: (σ per axis in m, seed) from `vision.truth_noise_mm`.
    Truth(common::Scene, Option<(f64, u64)>),
    /// The head camera and the estimator (`vision.source = "vision"`).
    Camera(Box<CameraSource>),
}

impl PsiSource {
    /// The source `cfg` asks for, with the reference target frame of `scene`.
    pub fn new(cfg: &VisionConfig, scene: &common::Scene) -> Result<Self, String> {
        Ok(match cfg.source {
            crate::Source::Truth => Self::Truth(
                scene.clone(),
                (cfg.truth_noise_mm > 0.0).then_some((cfg.truth_noise_mm * 1e-3, cfg.seed)),
            ),
            crate::Source::Vision => Self::Camera(Box::new(CameraSource::new(cfg, scene)?)),
        })
    }

    /// ψ for `state` (`seq` and wall-clock stamps are the caller's).
    pub fn capture(&mut self, state: &PlantState) -> HeadPoseMsg {
        match self {
            Self::Truth(scene, noise) => {
                let mut m = truth_psi(state, scene);
                if let Some((sigma, seed)) = *noise {
                    let mut r = common::SplitMix64::new(
                        seed ^ state.seq.wrapping_mul(0x9E37_79B9_7F4A_7C15),
                    );
                    for p in &mut m.position {
                        *p += r.normal() * sigma;
                    }
                }
                m
            }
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
