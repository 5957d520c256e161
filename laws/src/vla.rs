//! The Visual Lifting Approach of the paper, Section 4: τ = τh + τt + τw (Eq. (18)).
//!
//! - τh = J_h(q)ᵀ K_p δψ (Eq. (7)): a force on the head, proportional to the position part of
//!   δψ = ψd − ψ taken from ᴴT_Hd = ᴴT_R(ψ) · (ᴴᵈT_R(ψd))⁻¹ (Eq. (6)), mapped to the joints of the
//!   chain 1, 2, 3, 4, 8, 9, 10, 17 by the head Jacobian; τh1 = 0 (joint 1 is free).
//! - τt (Eqs. (8), (10)–(17)): feedback to set-points for t < 1.5 s, feed-forward after.
//! - τw8 (Eq. (9)): ±D sin(2π(t − t2)/1.85), + with the right foot supporting.
//! - τg: the gait terms of [`crate::gait`], all off unless configured (not in the paper).
//!
//! t in Eqs. (8)–(17) and in ψd is the law's own time: from its first observation (the run's
//! start when it drives the robot from t = 0; a controller started later walks as if its walk
//! started when it did, see [`Vla::torque`]'s clock), and t2 the last switch since then.
//!
//! Where the paper is silent (all configurable, see [`VlaConfig`]): K_p; how ψd(t) moves;
//! what "point contacting" means; the arms (joints 11–16) get no torque, as the paper says.

use common::config::BadValue;
use common::joints::{FREE_ANKLE, FREE_HIP, FREE_KNEE, SUPPORT_ANKLE, SUPPORT_KNEE, WAIST_TWIST};
use common::{ContactPhase, Scene, Side, N_JOINTS};
use model::{Data, Humanoid};
use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use crate::gait::{Gait, GaitConfig};
use crate::psi_gate::PsiGate;
use crate::{ControlLaw, Observation, Telemetry};

/// What "point contacting" in Eq. (17) means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PointContact {
    /// The free foot touches the floor with its toe or its heel edge only (not flat).
    Edge,
    /// The free foot touches the floor at all.
    Any,
}

/// How the desired head's forward position is set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HeadMode {
    /// Moves at `speed` from `start` (a clock: the printed law's reading).
    Time,
    /// Held `ahead` m in front of the support ankle (moves with the feet, step by step, so it
    /// never runs away from a robot that walks slower or faster than a clock). A gait choice.
    Support,
}

/// How the desired head position of ψd(t) moves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DesiredHead {
    /// Forward position: by the clock or from the support foot.
    pub mode: HeadMode,
    /// In `support` mode: the head's desired distance ahead of the support ankle, m.
    pub ahead: f64,
    /// Forward speed of the desired head position, m/s.
    pub speed: f64,
    /// Time it starts moving, s.
    pub start: f64,
    /// Offset of the desired head height from the initial head height, m.
    pub height_offset: f64,
}

impl Default for DesiredHead {
    fn default() -> Self {
        Self {
            mode: HeadMode::Time,
            ahead: 0.0,
            speed: 0.0,
            start: 1.5,
            height_offset: 0.0,
        }
    }
}

/// The VLA law's configuration (the `[controller.vla]` section).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VlaConfig {
    /// K_p of Eq. (7): head-frame gains along x (forward), y (left), z (up), N/m.
    pub kp: [f64; 3],
    /// D of Eq. (9), N·m.
    pub d: f64,
    /// Not in the paper: a law started after the run's start (it finds the robot as the plant's
    /// fallback, the balance law or another walk left it, without the initial push of
    /// `plant.initial_speed` the run starts with) fades its twist drive τw8 (Eq. (9)) in over
    /// this many seconds of the law's time (its step clock starts at the law's start, so its
    /// phase is its own), raises ψd from the head's height to `desired_head.height_offset`
    /// above it over the same time (so that its head force starts from 0 whenever its first ψ
    /// comes), and ψd accelerates to its speed over the same time from the head's
    /// forward speed at the law's first observation (measured from the joint rates over a foot
    /// on the floor, as a fraction of `desired_head.speed`, 0..1): from rest when it finds the
    /// robot standing, at once when it finds it walking (a ψd started from rest under a
    /// moving head brakes it: walks taken over mid-step fell, docs/fallback.md).
    /// 0: at once. A law started at t = 0 is unaffected.
    pub restart_ramp: f64,
    /// ψd(t).
    pub desired_head: DesiredHead,
    /// Meaning of "point contacting" in Eq. (17).
    pub point_contact: PointContact,
    /// Include τt (Eqs. (8), (10)–(17)).
    pub feedforward: bool,
    /// Include τw (Eq. (9)).
    pub waist: bool,
    /// Include τh (Eq. (7)).
    pub head: bool,
    /// The gait terms added to the printed law (all off by default: the printed law).
    pub gait: GaitConfig,
    /// How long the last valid ψ is held when the newest is invalid or missing, s of
    /// simulated time; beyond it τh = 0 ([`crate::psi_gate`]).
    pub psi_max_age: f64,
    /// Carry each ψ forward from its capture to the period that uses it by the head's motion
    /// over the support foot measured by the joint angles ([`crate::psi_gate`]); off: ψ is
    /// used as captured.
    pub psi_predict: bool,
    /// With prediction: the fraction (0, 1] of the way each new ψ frame moves the estimate
    /// carried forward from the previous frames (1: the newest ψ alone; below 1 a filter
    /// whose prediction is the joint angles', so it smooths the camera's errors without the
    /// lag of a filter on ψ alone).
    pub psi_blend: f64,
}

impl Default for VlaConfig {
    fn default() -> Self {
        Self {
            kp: [10000.0; 3],
            d: 25.0,
            restart_ramp: 0.0,
            desired_head: DesiredHead::default(),
            point_contact: PointContact::Edge,
            feedforward: true,
            waist: true,
            head: true,
            gait: GaitConfig::default(),
            psi_max_age: 0.1,
            psi_predict: true,
            psi_blend: 1.0,
        }
    }
}

impl VlaConfig {
    /// Check every value; the first bad one is named.
    pub fn validate(&self) -> Result<(), BadValue> {
        let bad = |key: &str, v: f64, e: &str| {
            Err(BadValue {
                key: format!("controller.vla.{key}"),
                value: v.to_string(),
                expected: e.into(),
            })
        };
        for (i, k) in self.kp.iter().enumerate() {
            if !(k.is_finite() && *k >= 0.0) {
                return bad(&format!("kp[{i}]"), *k, "must be a finite gain >= 0 N/m");
            }
        }
        if !self.d.is_finite() {
            return bad("d", self.d, "must be finite");
        }
        if !(self.restart_ramp.is_finite() && self.restart_ramp >= 0.0) {
            return bad(
                "restart_ramp",
                self.restart_ramp,
                "must be a finite duration >= 0 s",
            );
        }
        if !(self.psi_max_age.is_finite() && self.psi_max_age >= 0.0) {
            return bad(
                "psi_max_age",
                self.psi_max_age,
                "must be a finite age >= 0 s",
            );
        }
        if !(self.psi_blend > 0.0 && self.psi_blend <= 1.0) {
            return bad("psi_blend", self.psi_blend, "must be in (0, 1]");
        }
        let h = &self.desired_head;
        for (k, v) in [
            ("desired_head.speed", h.speed),
            ("desired_head.start", h.start),
            ("desired_head.height_offset", h.height_offset),
            ("desired_head.ahead", h.ahead),
        ] {
            if !v.is_finite() {
                return bad(k, v, "must be finite");
            }
        }
        for (k, v) in self.gait.values() {
            if !v.is_finite() {
                return bad(&format!("gait.{k}"), v, "must be finite");
            }
        }
        for (k, v) in [
            ("gait.head_force_limit", self.gait.head_force_limit),
            ("gait.support_ankle_limit", self.gait.support_ankle_limit),
        ] {
            if v < 0.0 {
                return bad(k, v, "must be >= 0 (0: no cap)");
            }
        }
        if self.gait.arms.shoulder_kd < 0.0 {
            return bad(
                "gait.arms.shoulder_kd",
                self.gait.arms.shoulder_kd,
                "must be >= 0 N·m·s/rad (a damper)",
            );
        }
        Ok(())
    }
}

/// The three terms of the last torque, for logging.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Terms {
    /// τh, N·m.
    pub head: [f64; N_JOINTS],
    /// τt, N·m.
    pub feedforward: [f64; N_JOINTS],
    /// τw, N·m.
    pub waist: [f64; N_JOINTS],
    /// τg, the gait terms added to the printed law ([`crate::gait`]), N·m.
    pub gait: [f64; N_JOINTS],
    /// δψ, position part in the head frame, m.
    pub delta_psi: [f64; 3],
}

/// Where a law's own clock starts: its first observation.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Start {
    /// Time, s.
    t: f64,
    /// Support switches then.
    switches: u32,
    /// A law started after the run's start with a restart ramp: the fraction of ψd's speed
    /// the head already had, 0..1, where ψd's speed starts ([`VlaConfig::restart_ramp`]);
    /// `None`: no ramp.
    head_from: Option<f64>,
}

/// The VLA controller.
#[derive(Debug, Clone)]
pub struct Vla {
    cfg: VlaConfig,
    humanoid: Humanoid,
    data: [Data; 2],
    jac: Vec<f64>,
    target: Isometry3<f64>,
    /// Desired head pose in the world at t = 0 (the first valid ψ).
    head0: Option<Isometry3<f64>>,
    /// The newest valid ψ within the age limit, and the fallback counts.
    psi: PsiGate,
    /// The gait terms.
    gait: Gait,
    /// The law's own start (its first observation).
    start: Option<Start>,
    /// The terms of the last call.
    pub terms: Terms,
}

impl Vla {
    /// A controller for `humanoid` (its kinematics give J_h) looking at `scene`'s target.
    pub fn new(humanoid: Humanoid, cfg: VlaConfig, scene: &Scene) -> Result<Self, BadValue> {
        cfg.validate()?;
        let data = [
            Data::new(humanoid.fixed(Side::Right)),
            Data::new(humanoid.fixed(Side::Left)),
        ];
        Ok(Self {
            psi: PsiGate::new(cfg.psi_max_age, cfg.psi_predict, cfg.psi_blend),
            gait: Gait::new(humanoid.clone(), cfg.gait.clone()),
            cfg,
            humanoid,
            data,
            jac: vec![0.0; 3 * N_JOINTS],
            target: scene.target_pose(),
            head0: None,
            start: None,
            terms: Terms::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &VlaConfig {
        &self.cfg
    }

    fn head_torque(&mut self, obs: &Observation, out: &mut [f64; N_JOINTS]) {
        // J_h of the tree rooted at the supporting foot (root frame parallel to the world's).
        let s = obs.support.index();
        let model = self.humanoid.fixed(obs.support);
        let (link, p) = self.humanoid.head_point(obs.support);
        // A restarted law raises ψd to its height offset over its ramp: its head force starts
        // from 0 whenever its first ψ comes (a new controller's first states may have none).
        let lift = self.restart_scale(obs.t).unwrap_or(1.0);
        let data = &mut self.data[s];
        if model::forward_kinematics(model, data, &obs.q).is_err() {
            return;
        }
        let ph = model::point_position(data, link, &p);
        // The head's pose over the support foot (F_T_H), for carrying ψ forward to now.
        let f_t_h = Isometry3::from_parts(
            Translation3::from(ph),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                data.world_rot[link],
            )),
        );
        let Some(psi) = self.psi.select(obs, &f_t_h) else {
            return; // τh = 0: no valid ψ within the age limit
        };
        // Head pose in the world from ψ: W_T_H = W_T_R · (H_T_R)⁻¹.
        let head = self.target * psi.inverse();
        // ψd's origin: where the head is when this controller starts, shifted back by how far
        // ψd would have moved by now, so a controller started mid-walk takes over bumplessly.
        let moved = head_travel(&self.cfg, self.start.as_ref(), obs.t);
        let head0 = *self
            .head0
            .get_or_insert(Translation3::new(-moved, 0.0, 0.0) * head);
        let h = &self.cfg.desired_head;
        let mut desired = Translation3::new(moved, 0.0, lift * h.height_offset) * head0;
        if self.cfg.desired_head.mode == HeadMode::Support {
            // The head held `ahead` m in front of the support ankle: the support ankle's world x
            // is the head's (from ψ) minus the head's offset from it (from q).
            let ankle = data.world_pos[SUPPORT_ANKLE];
            desired.translation.x =
                head.translation.x - (ph.x - ankle.x) + self.cfg.desired_head.ahead;
        }
        // Eq. (6): H_T_Hd = H_T_R(ψ) · (Hd_T_R(ψd))⁻¹, with Hd_T_R = (W_T_Hd)⁻¹ W_T_R.
        let hd_t_r = desired.inverse() * self.target;
        let h_t_hd = psi * hd_t_r.inverse();
        let dpsi = h_t_hd.translation.vector;
        let mut f_head = Vector3::new(
            self.cfg.kp[0] * dpsi.x,
            self.cfg.kp[1] * dpsi.y,
            self.cfg.kp[2] * dpsi.z,
        );
        // Saturation of τh (a gait term): cap the head force's magnitude.
        let cap = self.cfg.gait.head_force_limit;
        if cap > 0.0 && f_head.norm() > cap {
            f_head *= cap / f_head.norm();
        }
        let f_world = head.rotation * f_head;
        model::point_jacobian(model, data, link, &ph, &mut self.jac);
        for (k, o) in out.iter_mut().enumerate().skip(1) {
            *o = self.jac[3 * k] * f_world.x
                + self.jac[3 * k + 1] * f_world.y
                + self.jac[3 * k + 2] * f_world.z;
        }
        out[0] = 0.0; // τh1 = 0: joint 1 is free.
        self.terms.delta_psi = [dpsi.x, dpsi.y, dpsi.z];
    }

    fn feedforward_torque(&self, obs: &Observation, out: &mut [f64; N_JOINTS]) {
        let (t, tr) = (obs.t, obs.t - obs.t_switch);
        let q = &obs.q;
        // Eq. (8).
        out[FREE_HIP] = if t < 1.0 {
            20.0 * (2.0 * PI * tr / 1.45).cos()
        } else {
            15.0 * (2.0 * PI * tr / 1.85).cos()
        };
        if t < 1.5 {
            // Eqs. (10)–(13): feedback to set-points.
            out[SUPPORT_ANKLE] = 40.0 * (-0.2 - q[SUPPORT_ANKLE]);
            out[SUPPORT_KNEE] = 50.0 * (0.3 - q[SUPPORT_KNEE]);
            out[FREE_KNEE] = 100.0 * (-0.4 - q[FREE_KNEE]);
            out[FREE_ANKLE] = if obs.switches == 0 {
                60.0 * (0.6 - q[FREE_ANKLE])
            } else {
                20.0 * (0.35 - q[FREE_ANKLE])
            };
        } else {
            // Eqs. (14)–(17): feed-forward.
            out[SUPPORT_ANKLE] = 10.0 * (2.0 * PI * tr).sin();
            out[SUPPORT_KNEE] = -10.0 + 10.0 * (2.0 * PI * tr).sin();
            out[FREE_KNEE] = -20.0 + 20.0 * (PI * tr).sin();
            let floating = obs.free_foot == ContactPhase::Swing;
            let point = match self.cfg.point_contact {
                PointContact::Edge => {
                    matches!(obs.free_foot, ContactPhase::Toe | ContactPhase::Heel)
                }
                PointContact::Any => obs.free_foot.touching(),
            };
            let q7 = q[FREE_ANKLE];
            out[FREE_ANKLE] = if floating && q7 <= 0.6 {
                60.0
            } else if point && q7 >= 0.35 {
                -40.0
            } else {
                0.0
            };
        }
    }
}

impl Vla {
    /// The factor on D while a law started after the run's start fades τw8 in
    /// ([`VlaConfig::restart_ramp`]), at its own time `t` (s); `None` when it does not (started
    /// at t = 0, no ramp, or the ramp is over).
    fn restart_scale(&self, t: f64) -> Option<f64> {
        let ramp = self.cfg.restart_ramp;
        self.start?.head_from?;
        (t < ramp).then(|| (t / ramp).max(0.0))
    }

    /// `obs` on the law's own clock: time from its first observation, the last switch no
    /// earlier than that, switches counted from there. A law started mid-run behaves as if its
    /// walk started then (Eqs. (8), (10)–(13) and ψd read t from the law's start); one started
    /// at t = 0 sees `obs` unchanged, bit for bit (x − 0 = x).
    fn own_clock(&mut self, obs: &Observation) -> Observation {
        let (t0, s0) = match self.start {
            Some(s) => (s.t, s.switches),
            None => {
                let ramped = obs.t > 0.0 && self.cfg.restart_ramp > 0.0;
                self.start = Some(Start {
                    t: obs.t,
                    switches: obs.switches,
                    head_from: ramped.then(|| self.head_speed_found(obs)),
                });
                (obs.t, obs.switches)
            }
        };
        Observation {
            t: obs.t - t0,
            t_switch: obs.t_switch.max(t0) - t0,
            switches: obs.switches.saturating_sub(s0),
            psi_captured: obs.psi_captured - t0,
            ..*obs
        }
    }

    /// The fraction of ψd's speed the head has in `obs`, 0..1: its forward speed over
    /// `desired_head.speed` (0 if that is not positive or the kinematics refuse q or q̇).
    /// The speed is the head's over a foot that stands, from the joint rates and the foot
    /// switches (what the robot senses): over the free foot while that is on the floor and not
    /// sliding (its sole centre, or the edge it pivots on, held still), else over the support
    /// foot. Just after a support switch the new support foot may still be landing, or off the
    /// floor again, while the old one carries the robot; over it the head's speed reads wrong
    /// by as much as that foot's own motion (backwards, for a head moving forward).
    fn head_speed_found(&mut self, obs: &Observation) -> f64 {
        let speed = self.cfg.desired_head.speed;
        let model = self.humanoid.fixed(obs.support);
        let (link, p) = self.humanoid.head_point(obs.support);
        let data = &mut self.data[obs.support.index()];
        if speed <= 0.0
            || model::forward_kinematics(model, data, &obs.q).is_err()
            || model::world_velocities(model, data, &obs.qd).is_err()
        {
            return 0.0;
        }
        let velocity = |link: usize, local: &Vector3<f64>| {
            let r = data.world_rot[link] * local;
            data.vel[link] + data.omega[link].cross(&r)
        };
        let [heel, toe] = self.humanoid.sole_edges(obs.support)[1];
        let anchor = match obs.free_foot {
            ContactPhase::Flat => Some(0.5 * (heel + toe)),
            ContactPhase::Heel => Some(heel),
            ContactPhase::Toe => Some(toe),
            ContactPhase::Swing | ContactPhase::Slipping => None,
        };
        let mut v = velocity(link, &p);
        if let Some(a) = anchor {
            v -= velocity(model::links::FREE_FOOT, &a);
        }
        (v.x / speed).clamp(0.0, 1.0)
    }
}

/// How far ψd's head position has moved forward by the law's time `t` (s), m: at
/// `desired_head.speed` from `desired_head.start`; a law started after the run's start with a
/// restart ramp (`start`) accelerates to that speed over [`VlaConfig::restart_ramp`], from the
/// fraction of it the robot had when the law started.
fn head_travel(cfg: &VlaConfig, start: Option<&Start>, t: f64) -> f64 {
    let h = &cfg.desired_head;
    let ramp = cfg.restart_ramp;
    let s = (t - h.start).max(0.0);
    match start.and_then(|st| st.head_from) {
        // Speed f0 + (1 − f0) s / ramp over the ramp, integrated.
        Some(f0) if ramp > 0.0 => {
            h.speed
                * if s < ramp {
                    f0 * s + (1.0 - f0) * s * s / (2.0 * ramp)
                } else {
                    s - (1.0 - f0) * 0.5 * ramp
                }
        }
        _ => h.speed * s,
    }
}

impl ControlLaw for Vla {
    fn torque(&mut self, obs: &Observation) -> [f64; N_JOINTS] {
        let obs = &self.own_clock(obs);
        let mut terms = Terms::default();
        if self.cfg.head {
            self.head_torque(obs, &mut terms.head);
            terms.delta_psi = self.terms.delta_psi;
        }
        if self.cfg.feedforward {
            self.feedforward_torque(obs, &mut terms.feedforward);
        }
        if self.cfg.waist {
            // Eq. (9).
            let sign = match obs.support {
                Side::Right => 1.0,
                Side::Left => -1.0,
            };
            let mut d = self.cfg.d;
            if let Some(s) = self.restart_scale(obs.t) {
                d *= s;
            }
            terms.waist[WAIST_TWIST] = sign * d * (2.0 * PI * (obs.t - obs.t_switch) / 1.85).sin();
        }
        self.gait
            .torque(obs, terms.feedforward[FREE_HIP], &mut terms.gait);
        self.terms = terms;
        let mut tau = [0.0; N_JOINTS];
        for (k, t) in tau.iter_mut().enumerate() {
            *t = terms.head[k] + terms.feedforward[k] + terms.waist[k] + terms.gait[k];
        }
        // Saturation of the support ankle (a gait term); the excess is booked to τg.
        let cap = self.cfg.gait.support_ankle_limit;
        if cap > 0.0 && tau[SUPPORT_ANKLE].abs() > cap {
            let c = tau[SUPPORT_ANKLE].clamp(-cap, cap);
            self.terms.gait[SUPPORT_ANKLE] += c - tau[SUPPORT_ANKLE];
            tau[SUPPORT_ANKLE] = c;
        }
        tau[0] = 0.0;
        tau
    }

    fn telemetry(&self) -> Telemetry {
        Telemetry {
            terms: Some(self.terms),
            psi_stats: Some(self.psi.stats()),
            psi_used: self.psi.used(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::joints::SUPPORT_PIVOT;

    fn law() -> Vla {
        let cfg = VlaConfig {
            restart_ramp: 0.75,
            desired_head: DesiredHead {
                speed: 0.25,
                start: 0.0,
                ..DesiredHead::default()
            },
            ..VlaConfig::default()
        };
        let humanoid = Humanoid::default_model().expect("model");
        Vla::new(humanoid, cfg, &Scene::default()).expect("law")
    }

    /// Upright, the support foot turning at `w` (rad/s, its pitch q1) under a body that does
    /// not turn (the support ankle turning back, −w): the support foot flaps, off the floor,
    /// and in the tree rooted at it the whole body moves with its ankle. The free foot in
    /// `free`.
    fn obs(w: f64, free: ContactPhase) -> Observation {
        let mut qd = [0.0; N_JOINTS];
        qd[SUPPORT_PIVOT] = w;
        qd[SUPPORT_ANKLE] = -w;
        Observation {
            t: 5.0,
            t_switch: 4.5,
            support: Side::Right,
            switches: 6,
            q: [0.0; N_JOINTS],
            qd,
            free_foot: free,
            support_foot: ContactPhase::Flat,
            psi: None,
            psi_captured: f64::NAN,
        }
    }

    #[test]
    fn the_head_speed_found_is_taken_over_a_foot_that_stands() {
        let mut law = law();
        assert_eq!(law.head_speed_found(&obs(0.0, ContactPhase::Swing)), 0.0);
        // Over the support foot the head moves (forward for one sign) ...
        let forward = [5.0, -5.0]
            .into_iter()
            .find(|&w| law.head_speed_found(&obs(w, ContactPhase::Swing)) > 0.99)
            .expect("one sign moves the head forward at ≥ ψd's speed");
        // ... but not over the free foot, when that stands on the floor: the support foot is
        // the one moving.
        for phase in [ContactPhase::Flat, ContactPhase::Heel, ContactPhase::Toe] {
            let f = law.head_speed_found(&obs(forward, phase));
            assert!(f.abs() < 1e-9, "{phase:?}: {f}");
        }
        let f = law.head_speed_found(&obs(forward, ContactPhase::Slipping));
        assert!(f > 0.99, "a sliding free foot is no anchor: {f}");
    }

    #[test]
    fn a_restarted_psi_d_starts_from_the_head_speed_found() {
        let cfg = law().cfg;
        let start = |f0| Start {
            t: 4.0,
            switches: 5,
            head_from: Some(f0),
        };
        let speed = cfg.desired_head.speed;
        for s in [0.1, 0.3, 0.6, 0.75, 2.0] {
            // Found at speed: ψd moves at its speed at once, as if never restarted.
            let full = head_travel(&cfg, Some(&start(1.0)), s);
            assert!((full - speed * s).abs() < 1e-12, "{s}: {full}");
            // Found at rest: ψd accelerates from 0 over the ramp.
            let rest = head_travel(&cfg, Some(&start(0.0)), s);
            let ramp = cfg.restart_ramp;
            let expect = if s < ramp {
                speed * s * s / (2.0 * ramp)
            } else {
                speed * (s - 0.5 * ramp)
            };
            assert!((rest - expect).abs() < 1e-12, "{s}: {rest} vs {expect}");
            // Half way: in between, and continuous in the speed found.
            let half = head_travel(&cfg, Some(&start(0.5)), s);
            assert!((half - 0.5 * (full + rest)).abs() < 1e-12, "{s}: {half}");
        }
        // Not restarted: no ramp.
        assert_eq!(head_travel(&cfg, None, 0.3), speed * 0.3);
    }
}
