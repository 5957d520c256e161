//! ψ from the image alone: the [`Tracker`] estimates the pose of the course (all its markers as
//! one model in Σ_R) in the camera from each frame, and inverts it into the head's pose in
//! Σ_R. The vision process and the in-process runner both use it, so both produce the same
//! ψ for the same frames.
//!
//! What the tracker knows: the image and its header (time, sequence numbers), the camera
//! model and nominal mount, the marker model and the surveyed course map, and, for the very
//! first frame, the configured starting place `estimator.start_head` (or, started mid-run, the
//! last ψ a predecessor saved: [`Tracker::start_from`]). It never sees the true
//! head pose: rendering is the simulated world's ([`camera::HeadCamera`], in the plant).

use common::msg::{FrameHeader, HeadPose, PoseSource, PsiInvalid, NO_SEQ};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use camera::course::{Course, CourseConfig};
use camera::image::ImageView;
use camera::pinhole::{Camera, Mount};
use camera::CameraConfig;

use crate::config::EstimatorSection;
use crate::estimate::acquire::find_markers;
use crate::estimate::{InvalidReason, CHROMA_RAMP, CHROMA_THRESHOLD};
use crate::estimator::PoseEstimator;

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

/// What the tracker has spent, counted since it was made (diagnosis and benchmarks; the counts
/// do not change ψ). Evaluations are of the estimator's fitness, each over the frame's
/// active spheres.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct TrackerWork {
    /// Frames tracked.
    pub frames: u64,
    /// Fitness evaluations of the tracking estimate (every frame's first search).
    pub evaluations: u64,
    /// Of the tracking estimates: frames that ran further GA rounds, and the rounds.
    pub retried_frames: u64,
    /// See `retried_frames`.
    pub retry_rounds: u64,
    /// Relocalisations: the image searched for markers by colour after a lost frame.
    pub relocations: u64,
    /// Estimates from a relocalised marker (at most two per relocalisation).
    pub relocation_tries: u64,
    /// Estimates from a re-seed around the prediction (the first frame, lost frames).
    pub reseed_tries: u64,
    /// Fitness evaluations of the relocalisation and re-seed estimates.
    pub extra_evaluations: u64,
}

/// ψ from frame after frame. Deterministic: the same frames give the same messages, bit for
/// bit.
#[derive(Debug, Clone)]
pub struct Tracker {
    camera: Camera,
    /// The mount the estimator assumes.
    mount: Mount,
    max_head_speed: f64,
    course: Course,
    /// The estimator (`estimator.kind`), matching the whole course ([`Course::model`]) as one
    /// rigid model in Σ_R.
    estimator: Box<dyn PoseEstimator>,
    /// The last frame's estimate.
    estimate: Option<crate::Estimate>,
    /// Last valid ψ (R_T_H) and its capture time, s.
    last: Option<(f64, Isometry3<f64>)>,
    /// Recent valid head positions in Σ_R with their times, oldest first (for the velocity).
    track: std::collections::VecDeque<(f64, Vector3<f64>)>,
    /// Camera period, s: the shortest time between two frames seen (∞ before the second).
    period: f64,
    /// The time of the last frame, s.
    last_frame_t: Option<f64>,
    /// The prior head pose in Σ_R for the first frame.
    start: Isometry3<f64>,
    /// An implausible ψ and its time, kept to see whether the next frame confirms it.
    pending: Option<(f64, Isometry3<f64>)>,
    /// Frames since the last valid one (0 while tracking); picks the re-seed yaws.
    lost_frames: usize,
    started: bool,
    work: TrackerWork,
}

impl Tracker {
    /// A tracker with the estimator of `cfg` for the frames of the camera calibrated as
    /// `calibration` (its model and nominal mount, as its frame headers carry them:
    /// [`camera::Calibration::of_frame`]; never its mount error) and the surveyed `course`,
    /// placed in the reference target frame Σ_R of `scene` (for the starting place only).
    pub fn new(
        cfg: &EstimatorSection,
        calibration: &camera::Calibration,
        course: &CourseConfig,
        scene: &common::Scene,
    ) -> Result<Self, String> {
        cfg.validate()?;
        course.validate()?;
        let camera = calibration.camera;
        let mount = calibration.mount;
        let course = Course::new(course);
        let w_t_r = scene.target_pose();
        let estimator = crate::estimator::make(cfg, camera, &course);
        let s = cfg.start_head;
        let start = w_t_r.inverse()
            * Isometry3::from_parts(
                Translation3::new(s[0], s[1], s[2]),
                UnitQuaternion::identity(),
            );
        Ok(Self {
            camera,
            mount,
            max_head_speed: cfg.max_head_speed,
            course,
            estimator,
            estimate: None,
            last: None,
            track: std::collections::VecDeque::new(),
            period: f64::INFINITY,
            last_frame_t: None,
            start,
            pending: None,
            lost_frames: 0,
            started: false,
            work: TrackerWork::default(),
        })
    }

    /// Start the search at `head` (ψ, R_T_H in Σ_R) instead of `estimator.start_head`: a
    /// tracker started mid-run resumes from the last ψ its predecessor saved
    /// ([`crate::resume`]). Only before the first frame; after it, the tracker's own ψ lead.
    pub fn start_from(&mut self, head: Isometry3<f64>) {
        if !self.started {
            self.start = head;
        }
    }

    /// What the tracker has spent so far.
    pub fn work(&self) -> TrackerWork {
        self.work
    }

    /// `e`'s estimate of `image`, its fitness evaluations counted as extra work (a
    /// relocalisation or re-seed).
    fn extra_estimate(&mut self, e: &mut dyn PoseEstimator, image: &ImageView) -> crate::Estimate {
        let before = e.work().evaluations;
        let r = e.estimate(image);
        self.work.extra_evaluations += e.work().evaluations - before;
        r
    }

    /// The estimate of the last frame (pose of Σ_R in the camera), for diagnosis.
    pub fn last_estimate(&self) -> Option<&crate::Estimate> {
        self.estimate.as_ref()
    }

    /// Which estimator the tracker runs.
    pub fn estimator_kind(&self) -> crate::config::EstimatorKind {
        self.estimator.kind()
    }

    /// The camera model the tracker assumes (from `[camera]`).
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Checks that a frame is what this tracker expects: RGB8 of the configured size, rows
    /// packed or padded, `len` pixel bytes enough for them, and the intrinsics and nominal
    /// mount the estimator was made for (the camera model of `[camera]`; the header carries
    /// those the frame was rendered with). The error names both sides.
    pub fn check_frame(&self, header: &FrameHeader, len: usize) -> Result<(), String> {
        let c = &self.camera;
        if header.encoding != common::msg::encoding::RGB8 {
            return Err(format!(
                "frame {} is {}, but the estimator takes rgb8",
                header.seq,
                common::msg::encoding::name(header.encoding)
            ));
        }
        if (header.width, header.height) != (c.width, c.height) {
            return Err(format!(
                "frame {} is {}×{}, but `camera.width` × `camera.height` is {}×{}",
                header.seq, header.width, header.height, c.width, c.height
            ));
        }
        let need = header.stride as usize * (header.height as usize - 1) + 3 * c.width as usize;
        if (header.stride as usize) < 3 * c.width as usize || len < need {
            return Err(format!(
                "frame {} has {len} bytes with a stride of {} for {}×{} rgb8 (needs {need})",
                header.seq, header.stride, c.width, c.height
            ));
        }
        let near = |a: &[f64], b: &[f64]| {
            a.iter()
                .zip(b)
                .all(|(x, y)| (x - y).abs() <= 1e-9 * y.abs().max(1.0))
        };
        let ours = [c.fx, c.fy, c.cx, c.cy];
        if !near(&header.intrinsics, &ours) {
            return Err(format!(
                "frame {} has the intrinsics fx, fy, cx, cy = {:?} px, but the estimator's camera \
                 (`camera.width`, `camera.height`, `camera.hfov_deg`) has {ours:?} px",
                header.seq, header.intrinsics
            ));
        }
        let m = &self.mount.camera_in_head;
        let q = m.rotation.quaternion();
        let (p, r): ([f64; 3], [f64; 4]) = (m.translation.vector.into(), [q.w, q.i, q.j, q.k]);
        if !near(&header.mount_position, &p) || !near(&header.mount_orientation, &r) {
            return Err(format!(
                "frame {} has the nominal mount at {:?} m, turned by {:?} (w, x, y, z), but the \
                 estimator's (`camera.offset`, `camera.tilt_down_deg`) is at {p:?} m, turned by {r:?}",
                header.seq, header.mount_position, header.mount_orientation
            ));
        }
        Ok(())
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
    fn relocate(&mut self, image: &ImageView, t: f64) -> Option<crate::Estimate> {
        let codes = &self.course.targets[..self.course.targets.len().min(6)];
        let found = find_markers(image, &self.camera, codes, CHROMA_THRESHOLD, CHROMA_RAMP);
        self.work.relocations += 1;
        let n_codes = codes.len();
        let predicted = self.predict(t).translation.vector;
        let cam_in_head = self.mount.camera_in_head;
        for sight in found.iter().take(2) {
            // C_T_R = C_T_Mk · (R_T_Mk)⁻¹ for the marker k of this code nearest the prediction.
            let best = (sight.code..self.course.markers.len())
                .step_by(n_codes)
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
            self.work.relocation_tries += 1;
            let r = self.extra_estimate(e.as_mut(), image);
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
    fn reseed(&mut self, image: &ImageView, t: f64) -> crate::Estimate {
        let predicted = self.predict(t);
        let turns = RESEED_YAWS.len() * RESEED_SHIFTS.len() - 1;
        let first = (self.lost_frames * (RESEEDS_PER_FRAME - 1)) % turns;
        let mut best: Option<(Box<dyn PoseEstimator>, crate::Estimate)> = None;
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
            self.work.reseed_tries += 1;
            let r = self.extra_estimate(e.as_mut(), image);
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

    /// ψ from one frame: `image` with its `header` (which must pass [`Tracker::check_frame`]).
    /// The message has `frame_seq`, `state_seq`, `stamp_capture_ns`, `t_sim_capture`, the
    /// estimate, quality, validity and reason, `source = Vision`; `seq` and the publish stamp
    /// are the caller's.
    pub fn track(&mut self, image: &ImageView, header: &FrameHeader) -> HeadPose {
        let t = header.t_sim;
        self.work.frames += 1;
        if let Some(dt) = self.last_frame_t.map(|t0| t - t0).filter(|dt| *dt > 0.0) {
            self.period = self.period.min(dt);
        }
        self.last_frame_t = Some(t);
        let lost = self.last.is_none_or(|(t0, _)| t - t0 > 1e-9 + self.period);
        let est = if !self.started {
            let e = self.reseed(image, t);
            self.started = true;
            e
        } else {
            // Go on tracking; after a lost frame, if that fails, look for markers from
            // scratch, then try seeds around the prediction.
            let before = self.estimator.work();
            let own = self.estimator.estimate(image);
            let after = self.estimator.work();
            self.work.evaluations += after.evaluations - before.evaluations;
            self.work.retried_frames += after.retried_frames - before.retried_frames;
            self.work.retry_rounds += after.retry_rounds - before.retry_rounds;
            if own.is_valid() || !lost {
                own
            } else if let Some(found) = self.relocate(image, t) {
                found
            } else {
                let kept = self.estimator.clone();
                let r = self.reseed(image, t);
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
            InvalidReason::OutOfView { .. } => PsiInvalid::TargetNotVisible,
            InvalidReason::Occluded { .. } => PsiInvalid::Occluded,
            InvalidReason::LowFitness { .. } | InvalidReason::Image(_) => PsiInvalid::NotConverged,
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
                valid = Err(PsiInvalid::Implausible);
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
        HeadPose {
            frame_seq: header.seq,
            state_seq: header.state_seq,
            stamp_capture_ns: header.stamp_capture_ns,
            t_sim_capture: header.t_sim,
            position: psi.translation.vector.into(),
            orientation: [q.w, q.i, q.j, q.k],
            quality: est.quality as f32,
            valid: u8::from(valid.is_ok()),
            invalid_reason: valid.err().map_or(PsiInvalid::None, |r| r) as u8,
            source: PoseSource::Vision as u8,
            ..HeadPose::default()
        }
    }
}

/// Render and track in one process: the simulated world's head camera
/// ([`camera::HeadCamera`]) and a [`Tracker`], for the in-process runner, tests and benchmarks.
/// The true head pose goes to the renderer only; the tracker sees the image and its header, as
/// in the vision process.
#[derive(Debug, Clone)]
pub struct InProcessCamera {
    /// The world's camera (what the plant process renders with).
    pub head: camera::HeadCamera,
    /// The estimator's side.
    pub tracker: Tracker,
    frames: u64,
    /// Wall time spent rendering so far, s.
    pub render_s: f64,
    /// Wall time spent estimating so far, s.
    pub estimate_s: f64,
}

impl InProcessCamera {
    /// The camera `cam` looking at `course` in the world of `scene`, and a tracker with the
    /// estimator of `cfg`.
    pub fn new(
        cfg: &EstimatorSection,
        cam: &CameraConfig,
        course: &CourseConfig,
        scene: &common::Scene,
    ) -> Result<Self, String> {
        cam.validate()?;
        cam.check_course(course)?;
        let head = camera::HeadCamera::new(cam, course, &scene.target_pose());
        // The estimator knows of the camera what its frames say, as in the vision process.
        let calibration = camera::Calibration::of_frame(&head.header())?;
        Ok(Self {
            tracker: Tracker::new(cfg, &calibration, course, scene)?,
            head,
            frames: 0,
            render_s: 0.0,
            estimate_s: 0.0,
        })
    }

    /// Renders the view from the head at `head_in_world` (W_T_H) for state `state_seq` at
    /// `t_sim` and estimates ψ from it (`seq`, `run_id` and the stamps are the caller's).
    pub fn capture(
        &mut self,
        head_in_world: &Isometry3<f64>,
        state_seq: u64,
        t_sim: f64,
    ) -> HeadPose {
        let header = FrameHeader {
            seq: self.frames,
            state_seq,
            t_sim,
            ..self.head.header()
        };
        self.frames += 1;
        let t0 = std::time::Instant::now();
        let image = self.head.render(head_in_world, state_seq);
        let t1 = std::time::Instant::now();
        let psi = self.tracker.track(&image.view(), &header);
        self.render_s += (t1 - t0).as_secs_f64();
        self.estimate_s += t1.elapsed().as_secs_f64();
        psi
    }
}

/// Position error (m) and rotation error (rad) of a message's estimate against the true head
/// pose in Σ_R, `truth` = R_T_H (evaluation only).
pub fn psi_error(msg: &HeadPose, truth: &Isometry3<f64>) -> (f64, f64) {
    let est = msg.pose();
    (
        (est.translation.vector - truth.translation.vector).norm(),
        est.rotation.angle_to(&truth.rotation),
    )
}

/// One row of `psi.csv`: a frame's ψ (in Σ_R) and its validity, as the estimator published it.
#[derive(Debug, Clone, Copy)]
pub struct PsiRecord(pub HeadPose);

impl common::csvlog::CsvRecord for PsiRecord {
    fn header() -> String {
        "t,state_seq,frame_seq,valid,reason,quality,x,y,z,qw,qx,qy,qz".into()
    }

    fn write_row(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        let m = &self.0;
        let [x, y, z] = m.position;
        let [qw, qx, qy, qz] = m.orientation;
        let frame = if m.frame_seq == NO_SEQ {
            String::new()
        } else {
            m.frame_seq.to_string()
        };
        write!(
            w,
            "{},{},{frame},{},{},{},{x},{y},{z},{qw},{qx},{qy},{qz}",
            m.t_sim_capture, m.state_seq, m.valid, m.invalid_reason, m.quality,
        )
    }
}

/// Error statistics of ψ against the truth over a run (evaluation only: the caller supplies
/// the truth of each message).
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
    /// 95th percentile rotation error, degrees.
    pub rotation_p95_deg: f64,
    /// Largest rotation error, degrees.
    pub rotation_max_deg: f64,
    /// Frames captured for which no ψ arrived (a three-process run: frames the camera
    /// published that the estimator dropped or answered too late for the log); 0 in process.
    pub frames_lost: u64,
    #[serde(skip)]
    pos: Vec<f64>,
    #[serde(skip)]
    rot: Vec<f64>,
}

impl PsiErrorStats {
    /// Add one message with the true head pose in Σ_R at its capture (R_T_H).
    pub fn add(&mut self, msg: &HeadPose, truth: &Isometry3<f64>) {
        if msg.valid != 0 {
            let (p, r) = psi_error(msg, truth);
            self.add_error(p, r);
            return;
        }
        self.frames += 1;
        match PsiInvalid::try_from(msg.invalid_reason) {
            Ok(PsiInvalid::Occluded) => self.invalid_occluded += 1,
            Ok(PsiInvalid::NotConverged) => self.invalid_not_converged += 1,
            Ok(PsiInvalid::Implausible) => self.invalid_implausible += 1,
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
        let p95 = |v: &[f64]| {
            let mut s = v.to_vec();
            s.sort_by(f64::total_cmp);
            s.get(((s.len() as f64 - 1.0) * 0.95).round().max(0.0) as usize)
                .copied()
                .unwrap_or(0.0)
        };
        self.position_p95_mm = p95(&self.pos);
        self.rotation_p95_deg = p95(&self.rot);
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
            "position error mean {:.2} / p95 {:.2} / max {:.2} mm, rotation mean {:.3} / p95 {:.3} / max {:.3}°",
            self.position_mean_mm,
            self.position_p95_mm,
            self.position_max_mm,
            self.rotation_mean_deg,
            self.rotation_p95_deg,
            self.rotation_max_deg
        )
    }
}
