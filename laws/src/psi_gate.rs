//! Which ψ the head term uses, and the fallback when vision has none (shared by the
//! controller process and the in-process runner through [`crate::Vla`]).
//!
//! The controller is handed the newest ψ message if it is valid ([`Observation::psi`], with
//! its capture time). When the newest is invalid or missing:
//! - **hold**: the last valid ψ is used while it is at most `controller.vla.psi_max_age` s old
//!   (simulated time since its capture);
//! - **drop**: beyond that, τh = 0 for the period (ψ treated as equal to ψd).
//!
//! **Prediction** (`controller.vla.psi_predict`, on by default): a ψ captured at t_c and used at
//! t > t_c (every camera ψ is a few ms old when it arrives, a held one up to
//! `psi_max_age`) is carried forward by the head's motion over the support foot that the
//! joint angles measure, the way a robot compensates its camera's latency with its encoders:
//! with F the support foot's ground frame (the root of [`model::Humanoid::fixed`]) and
//! F_T_H(q) the head's pose in it,
//!
//! ψ(t) = H(t)_T_R = F_T_H(q(t))⁻¹ · F_T_H(q(t_c)) · H(t_c)_T_R.
//!
//! It assumes the support foot did not slide between t_c and t, and needs the same support
//! foot at both times: across a support switch the ψ is used as captured (counted as
//! `unpredicted`), and a blended estimate restarts from the measurement. A carried motion
//! faster than [`MAX_HEAD_SPEED`] is refused the same way (counted `implausible`): the
//! "support" foot is then off the floor, the robot standing on the other one just before
//! the switch, and the joint angles measure the legs' scissoring, not the head's motion (an
//! unchecked one moved ψ by 0.5 m during a 0.1 s hold). The camera's image stays the only
//! source of where the head is; the joint angles only say how far it moved in the last few
//! ms. At 0.5 m/s a 5 ms old ψ is 2.5 mm behind, mostly along x_R, the axis the head-frame
//! gains are most sensitive to through the head's yaw.
//!
//! Tried and dropped: chaining the two feet's frames across the switch and anchoring on the
//! heel or toe edge while the foot pivots makes the prediction itself more exact (true ψ at
//! 20 Hz carried within 0.6 mm instead of 10 mm), but with the camera in the loop it walked
//! worse, 8 of 12 seeded runs against 11 of 12, and not bridging the moments when no foot is
//! down made the default seed fall at D = 50: the estimate then carries the prediction's
//! errors across steps, or restarts from a raw frame more often than once per step (README,
//! "Vision in the loop").
//!
//! **Blending** (`controller.vla.psi_blend` = k < 1, with prediction): each new camera frame
//! moves the estimate carried forward from the earlier frames only the fraction k of the way
//! to the new measurement (translation linearly, rotation by slerp), a complementary filter
//! whose prediction is the joint angles': the head's motion passes through unfiltered, the
//! camera's frame-to-frame errors are averaged over about 1/k frames, and a slow drift of the
//! kinematic prediction (a sliding foot) is corrected at the same rate. Where the prediction
//! cannot bridge (a support switch since the last frame, or a gap longer than the history)
//! the estimate restarts from the measurement.
//!
//! Why not hold the last ψ for ever: the head moves about 0.5 m/s and bobs ±3 cm per step, so
//! a stale ψ soon pulls the head towards a place it no longer is, with K_p = 10⁴ N/m on y and
//! z (1 cm → 100 N). Zero τh is what the printed law does with δψ = 0; the feed-forward and
//! gait terms keep walking for a while without it (the ablation "without τh" walks 13–19
//! steps), so a short outage is survivable and a long one is at least not driven by a wrong
//! measurement. Every such period is counted ([`PsiStats`]).

use std::collections::VecDeque;

use common::Side;
use nalgebra::Isometry3;
use serde::Serialize;

use crate::Observation;

/// Counts of how ψ was used, per control period.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct PsiStats {
    /// Periods seen by the head term.
    pub periods: u64,
    /// Periods with the newest ψ valid (used as is).
    pub fresh: u64,
    /// Fallback periods: newest ψ invalid or missing, the last valid one held (within the age
    /// limit).
    pub held: u64,
    /// Fallback periods: no valid ψ within the age limit, τh = 0.
    pub dropped: u64,
    /// Largest age of a ψ used, s of simulated time.
    pub max_age_s: f64,
    /// Mean age of the ψ used, s.
    pub mean_age_s: f64,
    /// Periods whose ψ (older than this period) was carried forward by the joint angles.
    pub predicted: u64,
    /// Periods whose ψ could not be carried forward (the support foot changed since its
    /// capture, or its capture time is not in the recent history) and was used as captured.
    pub unpredicted: u64,
    /// Largest head displacement applied by prediction, m.
    pub max_predicted_m: f64,
    /// Carried motions refused as faster than [`MAX_HEAD_SPEED`] (for a period's ψ: used as
    /// captured, counted in `unpredicted` too; for blending: the estimate restarts from the
    /// frame).
    pub implausible: u64,
}

/// Fastest head motion a prediction may report, m/s (the `walk` gait's head moves at about
/// 0.5 m/s; the same bound as `estimator.max_head_speed`'s default).
pub const MAX_HEAD_SPEED: f64 = 2.0;

impl PsiStats {
    /// One line for logs: periods, fresh, fallbacks (held, τh = 0), ψ age max and mean.
    pub fn line(&self) -> String {
        format!(
            "{} periods, {} fresh, {} fallback ({} held, {} with τh = 0), age max {:.1} ms mean {:.2} ms, {} predicted (max {:.1} mm), {} not ({} implausible)",
            self.periods,
            self.fresh,
            self.fallback(),
            self.held,
            self.dropped,
            self.max_age_s * 1e3,
            self.mean_age_s * 1e3,
            self.predicted,
            self.max_predicted_m * 1e3,
            self.unpredicted,
            self.implausible,
        )
    }

    /// Fallback periods (held + dropped).
    pub fn fallback(&self) -> u64 {
        self.held + self.dropped
    }
}

/// The newest valid ψ within an age limit, optionally carried forward to now.
#[derive(Debug, Clone)]
pub struct PsiGate {
    max_age: f64,
    predict: bool,
    blend: f64,
    /// (t, support, F_T_H) of the recent periods, oldest first, back to `max_age` + 20 ms.
    history: VecDeque<(f64, Side, Isometry3<f64>)>,
    last: Option<(f64, Isometry3<f64>)>,
    /// The ψ returned by the last `select`.
    used: Option<Isometry3<f64>>,
    stats: PsiStats,
    age_sum: f64,
    /// Whether a valid ψ has been seen at all (periods before it are not fallbacks: nothing
    /// has been measured yet, the head term waits).
    seen: bool,
}

impl PsiGate {
    /// A gate holding a ψ for at most `max_age` s; with `predict`, carrying it forward by
    /// the joint angles; with `blend` < 1 (and `predict`), each new frame moves the carried
    /// estimate only that fraction of the way to the measurement.
    pub fn new(max_age: f64, predict: bool, blend: f64) -> Self {
        Self {
            max_age,
            predict,
            blend: if predict { blend.clamp(0.0, 1.0) } else { 1.0 },
            history: VecDeque::new(),
            last: None,
            used: None,
            stats: PsiStats::default(),
            age_sum: 0.0,
            seen: false,
        }
    }

    /// ψ (H_T_R) to use this period, or `None` for τh = 0. `head` is F_T_H at this
    /// period's joint angles: the head's pose in the ground frame of `obs.support` (m).
    pub fn select(&mut self, obs: &Observation, head: &Isometry3<f64>) -> Option<Isometry3<f64>> {
        self.used = self.choose(obs, head);
        self.used
    }

    /// The ψ returned by the last [`Self::select`] (H_T_R), `None` if τh was 0.
    pub fn used(&self) -> Option<Isometry3<f64>> {
        self.used
    }

    fn choose(&mut self, obs: &Observation, head: &Isometry3<f64>) -> Option<Isometry3<f64>> {
        self.stats.periods += 1;
        if self.predict {
            let keep = self.max_age + 0.02;
            while self.history.front().is_some_and(|h| h.0 < obs.t - keep) {
                self.history.pop_front();
            }
            self.history.push_back((obs.t, obs.support, *head));
        }
        if let Some(p) = obs.psi {
            let (tc, measured) = (obs.psi_captured, p.to_isometry());
            let new_frame = self.last.is_none_or(|(t, _)| t != tc);
            if new_frame {
                // With blending, the estimate carried from the last frame to this capture
                // moves a fraction `blend` of the way to the new measurement.
                let prior = match self.last {
                    Some((t, psi)) if self.blend < 1.0 => self.moved(t, tc).map(|m| m * psi),
                    _ => None,
                };
                let psi = match prior {
                    Some(prior) => blend(&prior, &measured, self.blend),
                    None => measured,
                };
                self.last = Some((tc, psi));
            }
            self.seen = true;
            self.stats.fresh += 1;
        } else if !self.seen {
            return None;
        }
        let (t, psi) = self.last?;
        let age = (obs.t - t).max(0.0);
        if obs.psi.is_none() {
            if age > self.max_age {
                self.stats.dropped += 1;
                return None;
            }
            self.stats.held += 1;
        }
        self.stats.max_age_s = self.stats.max_age_s.max(age);
        self.age_sum += age;
        let used = self.stats.fresh + self.stats.held;
        self.stats.mean_age_s = self.age_sum / used.max(1) as f64;
        if !self.predict || t >= obs.t {
            return Some(psi);
        }
        match self.moved(t, obs.t) {
            Some(moved) => {
                self.stats.predicted += 1;
                let d = moved.translation.vector.norm();
                self.stats.max_predicted_m = self.stats.max_predicted_m.max(d);
                Some(moved * psi)
            }
            None => {
                self.stats.unpredicted += 1;
                Some(psi)
            }
        }
    }

    /// How the head moved from time `from` to time `to` (both periods in the history, on the
    /// same support foot throughout), H(to)_T_H(from) = F_T_H(to)⁻¹ · F_T_H(from), so that
    /// a ψ of `from` carried to `to` is H(to)_T_R = H(to)_T_H(from) · H(from)_T_R. `None`
    /// also when the motion is implausible (faster than [`MAX_HEAD_SPEED`], plus 2 cm): the
    /// "support" foot was then not on the floor (the robot stood on the other one before the
    /// switch), and the joint angles do not say where the head went.
    fn moved(&mut self, from: f64, to: f64) -> Option<Isometry3<f64>> {
        let m = self.relative(from, to)?;
        if m.translation.vector.norm() > 0.02 + MAX_HEAD_SPEED * (to - from).abs() {
            self.stats.implausible += 1;
            return None;
        }
        Some(m)
    }

    fn relative(&self, from: f64, to: f64) -> Option<Isometry3<f64>> {
        let (mut then, mut now, mut support) = (None, None, None);
        for &(ht, side, pose) in self.history.iter().rev() {
            if ht > to + 5e-4 {
                continue;
            }
            if *support.get_or_insert(side) != side {
                return None;
            }
            if now.is_none() && (ht - to).abs() <= 5e-4 {
                now = Some(pose);
            }
            if (ht - from).abs() <= 5e-4 {
                then = Some(pose);
                break;
            }
            if ht < from {
                return None;
            }
        }
        Some(now?.inverse() * then?)
    }

    /// The counts so far.
    pub fn stats(&self) -> PsiStats {
        self.stats
    }
}

/// `a` moved the fraction `k` of the way to `b` (translation linearly, rotation by slerp).
fn blend(a: &Isometry3<f64>, b: &Isometry3<f64>, k: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        a.translation.vector.lerp(&b.translation.vector, k).into(),
        a.rotation.slerp(&b.rotation, k),
    )
}
