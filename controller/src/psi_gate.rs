//! Which ψ the head term uses, and the fallback when vision has none (shared by the
//! controller process and the in-process runner through [`crate::Vla`]).
//!
//! The controller is handed the newest ψ message if it is valid ([`Observation::psi`], with
//! its capture time). When the newest is invalid or missing:
//! - **hold**: the last valid ψ is used while it is at most `controller.psi_max_age` s old
//!   (simulated time since its capture);
//! - **drop**: beyond that, τh = 0 for the period (ψ treated as equal to ψd).
//!
//! **Prediction** (`controller.psi_predict`, on by default): a ψ captured at t_c and used at
//! t > t_c (every camera ψ is a few ms old when it arrives, a held one up to
//! `psi_max_age`) is carried forward by the head's motion over the support foot that the
//! joint angles measure, the way a robot compensates its camera's latency with its encoders:
//! with F the support foot's ground frame (the root of [`plant::Humanoid::fixed`]) and
//! F_T_H(q) the head's pose in it,
//!
//! ψ(t) = H(t)_T_R = F_T_H(q(t))⁻¹ · F_T_H(q(t_c)) · H(t_c)_T_R.
//!
//! It assumes the support foot did not slide between t_c and t, and keeps the point that
//! stays put in the foot's contact phase: its ground frame while it is flat, its heel or toe
//! edge while it pivots on them (then the simulation's ground frame slides with the pivot);
//! while the support foot is off the floor (a moment before a switch) the free foot's point
//! if that one is down.
//! Across a support switch the two feet are chained: at the last period before the switch
//! the joint angles give where the landing foot's point is relative to the old one (all
//! frames keep the world's axes), so the head's poses of all recent periods are kept in one
//! odometry frame.
//! While neither foot holds a point still (both in the air, or sliding) the joint angles do
//! not say where the head went: a ψ captured before such a period, or whose capture
//! period is no longer in the history (older than `psi_max_age` + 20 ms), is used as
//! captured (counted as `unpredicted`). The camera's image stays the only source of where the head is; the joint
//! angles only say how far it moved in the last few ms. At 0.5 m/s a 5 ms old ψ is 2.5 mm
//! behind, mostly along x_R, the axis the head-frame gains are most sensitive to through the
//! head's yaw.
//!
//! **Blending** (`controller.psi_blend` = k < 1, with prediction): each new camera frame
//! moves the estimate carried forward from the earlier frames only the fraction k of the way
//! to the new measurement (translation linearly, rotation by slerp), a complementary filter
//! whose prediction is the joint angles': the head's motion passes through unfiltered, the
//! camera's frame-to-frame errors are averaged over about 1/k frames, and a slow drift of the
//! kinematic prediction (a sliding foot) is corrected at the same rate. Where the prediction
//! cannot bridge (the foot in the air or sliding, or a gap longer than the history) the
//! estimate restarts from the measurement.
//!
//! Why not hold the last ψ for ever: the head moves about 0.5 m/s and bobs ±3 cm per step, so
//! a stale ψ soon pulls the head towards a place it no longer is, with K_p = 10⁴ N/m on y and
//! z (1 cm → 100 N). Zero τh is what the printed law does with δψ = 0; the feed-forward and
//! gait terms keep walking for a while without it (the ablation "without τh" walks 13–19
//! steps), so a short outage is survivable and a long one is at least not driven by a wrong
//! measurement. Every such period is counted ([`PsiStats`]).

use std::collections::VecDeque;

use common::{ContactPhase, Side};
use nalgebra::{Isometry3, Translation3, Vector3};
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
    /// Periods whose ψ could not be carried forward (its capture time is not in the recent
    /// history, or the support foot was in the air or sliding since) and was used as captured.
    pub unpredicted: u64,
    /// Largest head displacement applied by prediction, m.
    pub max_predicted_m: f64,
}

impl PsiStats {
    /// One line for logs: periods, fresh, fallbacks (held, τh = 0), ψ age max and mean.
    pub fn line(&self) -> String {
        format!(
            "{} periods, {} fresh, {} fallback ({} held, {} with τh = 0), age max {:.1} ms mean {:.2} ms, {} predicted (max {:.1} mm), {} not",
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
    /// (t, O_T_H, anchored) of the recent periods, oldest first, back to `max_age` + 20 ms:
    /// the head's pose in the odometry frame O (the first support foot's ground frame, moved
    /// on by each switch; world axes), and whether the support foot held a point still
    /// (flat, on its heel or toe; not in the air or sliding).
    history: VecDeque<(f64, Isometry3<f64>, bool)>,
    /// Where the current anchor (the point of the support foot that stays put, see
    /// [`HeadOverFoot::anchors`]) is in O, m.
    ground: Vector3<f64>,
    /// The last period's support, anchor and anchors.
    previous: Option<Previous>,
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
            ground: Vector3::zeros(),
            previous: None,
            last: None,
            used: None,
            stats: PsiStats::default(),
            age_sum: 0.0,
            seen: false,
        }
    }

    /// ψ (H_T_R) to use this period, or `None` for τh = 0. `feet` is what this period's
    /// joint angles say about the head and the feet.
    pub fn select(&mut self, obs: &Observation, feet: &HeadOverFoot) -> Option<Isometry3<f64>> {
        self.used = self.choose(obs, feet);
        self.used
    }

    /// The ψ returned by the last [`Self::select`] (H_T_R), `None` if τh was 0.
    pub fn used(&self) -> Option<Isometry3<f64>> {
        self.used
    }

    fn choose(&mut self, obs: &Observation, feet: &HeadOverFoot) -> Option<Isometry3<f64>> {
        self.stats.periods += 1;
        if self.predict {
            // The point that stays put: on the support foot, else on the free foot (the
            // support foot lifts a moment before the switch), else none.
            let anchor = anchor_of(obs.support_foot)
                .map(|k| (0, k))
                .or_else(|| anchor_of(obs.free_foot).map(|k| (1, k)));
            if let (
                Some(Previous {
                    support,
                    anchor: Some(was),
                    anchors: before,
                }),
                Some(now),
            ) = (self.previous, anchor)
            {
                if support != obs.support {
                    // The other foot became the support: where the joint angles put its point
                    // relative to the old one at the last period before the switch (the new
                    // tree's support foot is the old tree's other foot, and vice versa).
                    self.ground += before[1 - now.0][now.1] - before[was.0][was.1];
                } else if now != was {
                    // Rolled onto the heel, toe or sole, or onto the other foot: hand over
                    // between two points, both seen at this period.
                    self.ground += feet.anchors[now.0][now.1] - feet.anchors[was.0][was.1];
                }
            }
            self.previous = Some(Previous {
                support: obs.support,
                anchor,
                anchors: feet.anchors,
            });
            let keep = self.max_age + 0.02;
            while self.history.front().is_some_and(|h| h.0 < obs.t - keep) {
                self.history.pop_front();
            }
            let (f, k) = anchor.unwrap_or((0, 0));
            let o_t_f = Translation3::from(self.ground - feet.anchors[f][k]);
            self.history
                .push_back((obs.t, o_t_f * feet.head, anchor.is_some()));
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

    /// How the head moved from time `from` to time `to` (both periods in the history, a foot
    /// holding a point still in every period from `from` to `to`),
    /// H(to)_T_H(from) = O_T_H(to)⁻¹ · O_T_H(from), so that a ψ of `from` carried to `to` is
    /// H(to)_T_R = H(to)_T_H(from) · H(from)_T_R. `None` if the foot was in the air or
    /// sliding in between: the joint angles then do not say where the head went.
    fn moved(&self, from: f64, to: f64) -> Option<Isometry3<f64>> {
        let (mut then, mut now) = (None, None);
        for &(ht, pose, anchored) in self.history.iter().rev() {
            if ht > to + 5e-4 {
                continue;
            }
            if !anchored && ht >= from - 5e-4 {
                // No point held still at this period: its pose is not on the chain.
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

/// What one period's joint angles say, in the support foot's ground frame F (the root of
/// [`plant::Humanoid::fixed`], world axes), m.
#[derive(Debug, Clone, Copy)]
pub struct HeadOverFoot {
    /// The head's pose, F_T_H.
    pub head: Isometry3<f64>,
    /// The points of each foot that stay put on the floor, in F
    /// ([`plant::Humanoid::foot_anchors`]): `[support, other]` × `[ground-frame origin (flat),
    /// heel edge, toe edge]`. A foot pivoting on its heel moves its ground frame (the
    /// simulation's base slides with the pivot) but not its heel.
    pub anchors: Anchors,
}

/// `[support foot, other foot]` × `[ground-frame origin, heel edge, toe edge]`, m.
pub type Anchors = [[Vector3<f64>; 3]; 2];

/// One period's support foot, the point held still (foot: 0 support / 1 other, index into
/// [`Anchors`]) if any, and the anchors.
#[derive(Debug, Clone, Copy)]
struct Previous {
    support: Side,
    anchor: Option<(usize, usize)>,
    anchors: Anchors,
}

/// Which point of a foot (index into [`HeadOverFoot::anchors`]) stays put in a contact
/// phase: none in the air or sliding.
fn anchor_of(phase: ContactPhase) -> Option<usize> {
    match phase {
        ContactPhase::Flat => Some(0),
        ContactPhase::Heel => Some(1),
        ContactPhase::Toe => Some(2),
        ContactPhase::Swing | ContactPhase::Slipping => None,
    }
}

/// `a` moved the fraction `k` of the way to `b` (translation linearly, rotation by slerp).
fn blend(a: &Isometry3<f64>, b: &Isometry3<f64>, k: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        a.translation.vector.lerp(&b.translation.vector, k).into(),
        a.rotation.slerp(&b.rotation, k),
    )
}
