//! Gait terms added to the printed law so that it walks: τ = τh + τt + τw + τg.
//!
//! The printed law (Eqs. (6)–(18)) stands but does not walk on our body (README, "The paper's
//! law exactly as printed"): position-only head control leaves the pelvis and trunk pitch
//! free, so the body folds at the hip; τt5 swings the free leg on a clock that is not the
//! gait's; nothing places the foot where the body's momentum needs it. Each term below fixes
//! one of these, is switched by its own `on` key and defaults OFF, so the `paper`
//! configuration is unchanged. They are SIMBICON's (Yin, Loken, van de Panne 2007) control
//! elements expressed on the paper's joints:
//!
//! - [`Posture`]: PD of the waist's (link 4) world pitch through the support hip (joint 4),
//!   of the upper body's world pitch through joint 10, of the lateral bend (joint 9) and of
//!   the head's world pitch through the neck (joint 17); the support hip also takes up the
//!   reaction of the free-hip torque so that the pelvis sees only the posture torque.
//! - [`Swing`]: the free thigh's world angle driven to θ0 + c_d·d + c_v·v, where d and v are
//!   the centre of mass's horizontal offset from the support ankle and its velocity (foot
//!   placement by COM feedback); the free knee flexes from lift-off (not from t2) for a while
//!   and then extends for landing; the free foot is kept at a world pitch for landing.
//! - [`Stance`]: PD of the support knee (joint 3) to a small flexion.
//! - [`Arms`]: viscous damping of the shoulders (joints 11, 14) on top of Table 1's d11 = d14;
//!   the arms still get no drive, they swing only through the coupling with the twist.
//!
//! Everything is computed from the [`Observation`] (q, q̇, support, t, t2, free-foot phase)
//! and the controller's own kinematic model (the tree rooted at the supporting foot, whose
//! root frame is parallel to the world's and sits on the support sole): no state of the
//! plant, no recorded trajectories. Pitch angles are about −y (positive counter-clockwise
//! seen with the robot walking to the right), as the joints are.

use common::joints::{
    FREE_ANKLE, FREE_HIP, FREE_KNEE, LATERAL_BEND, LEFT_SHOULDER, NECK, RIGHT_SHOULDER,
    SUPPORT_ANKLE, SUPPORT_HIP, SUPPORT_KNEE, SUPPORT_PIVOT, TRUNK_PITCH, WAIST_TWIST,
};
use common::{ContactPhase, Side, N_JOINTS};
use model::{Data, Humanoid};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::Observation;

/// Posture regulation of pelvis, trunk and head (the `[controller.vla.gait.posture]` section).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Posture {
    /// Include the term.
    pub on: bool,
    /// Desired world pitch of the waist (link 4), rad (+ leans back).
    pub pelvis_pitch: f64,
    /// Pelvis gains through the support hip: N·m/rad, N·m·s/rad.
    pub pelvis_kp: f64,
    /// See `pelvis_kp`.
    pub pelvis_kd: f64,
    /// The support hip also takes up the free hip's torque (SIMBICON), so that the pelvis sees
    /// only the posture torque.
    pub compensate_free_hip: bool,
    /// Desired world pitch of the upper body (link 10), rad (+ leans back).
    pub trunk_pitch: f64,
    /// Upper-body gains through joint 10: N·m/rad, N·m·s/rad.
    pub trunk_kp: f64,
    /// See `trunk_kp`.
    pub trunk_kd: f64,
    /// Lateral bend (joint 9) held at 0: N·m/rad, N·m·s/rad.
    pub bend_kp: f64,
    /// See `bend_kp`.
    pub bend_kd: f64,
    /// Head world pitch held at 0 through the neck (joint 17): N·m/rad, N·m·s/rad.
    pub neck_kp: f64,
    /// See `neck_kp`.
    pub neck_kd: f64,
    /// Twist drift: a spring on the low-passed trunk twist q8 (not on its swing), N·m/rad.
    /// τw8 starts every step's swing from wherever the last one left it and nothing restores
    /// q8, so its mean drifts to the ±1.2 rad limit; this pulls only the mean back.
    pub twist_center_kp: f64,
    /// Time constant of that low-pass, s.
    pub twist_center_tau: f64,
    /// Twist impedance: a PD of the trunk twist q8 itself to 0, N·m/rad and N·m·s/rad (added to
    /// Table 1's joint friction d8). Our body's twist, driven by τw8, swings about twice the
    /// paper's δq8 at the paper's cadence with any plausible trunk inertia (docs/section5.md);
    /// this is the impedance the paper's twist shows and our body lacks.
    pub twist_kp: f64,
    /// See `twist_kp`.
    pub twist_kd: f64,
}

impl Default for Posture {
    fn default() -> Self {
        Self {
            on: false,
            pelvis_pitch: 0.0,
            pelvis_kp: 600.0,
            pelvis_kd: 60.0,
            compensate_free_hip: true,
            trunk_pitch: 0.0,
            trunk_kp: 400.0,
            trunk_kd: 40.0,
            bend_kp: 200.0,
            bend_kd: 20.0,
            neck_kp: 30.0,
            neck_kd: 3.0,
            twist_center_kp: 0.0,
            twist_center_tau: 1.0,
            twist_kp: 0.0,
            twist_kd: 0.0,
        }
    }
}

/// Where the swing phase's clock starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SwingClock {
    /// When the free foot leaves the floor after the last support switch.
    Liftoff,
    /// At the support switch, t2 (the paper's clock).
    Switch,
}

/// The free leg: foot placement from the centre of mass, knee and ankle for clearance and
/// landing (the `[controller.vla.gait.swing]` section).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Swing {
    /// Include the term.
    pub on: bool,
    /// θ0: base world angle of the free thigh, rad (+ foot ahead of the hip).
    pub hip_angle: f64,
    /// c_d: gain on the COM's horizontal offset ahead of the support ankle, rad/m.
    pub cd: f64,
    /// c_v: gain on the COM's forward velocity, rad/(m/s).
    pub cv: f64,
    /// Free-thigh gains through joint 5: N·m/rad, N·m·s/rad.
    pub hip_kp: f64,
    /// See `hip_kp`.
    pub hip_kd: f64,
    /// Free knee angle while clearing the floor, rad (negative flexes).
    pub knee_clear: f64,
    /// Free knee angle for landing, rad.
    pub knee_land: f64,
    /// How long after the clock starts the knee stays at `knee_clear`, s.
    pub clear_time: f64,
    /// Free-knee gains through joint 6: N·m/rad, N·m·s/rad.
    pub knee_kp: f64,
    /// See `knee_kp`.
    pub knee_kd: f64,
    /// Desired world pitch of the free foot, rad (+ toes up).
    pub foot_pitch: f64,
    /// Free-foot gains through joint 7: N·m/rad, N·m·s/rad.
    pub ankle_kp: f64,
    /// See `ankle_kp`.
    pub ankle_kd: f64,
    /// Where the swing clock starts.
    pub clock: SwingClock,
    /// Double support: for this long after a support switch (s) the free leg does not swing —
    /// its knee is held at `knee_land`, its foot at `foot_pitch`, no thigh target — so the
    /// trailing foot stays on the floor while the body moves over the new support foot. It
    /// sets the cadence: a step takes this plus the swing. 0: the swing starts at the switch.
    pub double_support: f64,
}

impl Default for Swing {
    fn default() -> Self {
        Self {
            on: false,
            hip_angle: 0.35,
            cd: 0.5,
            cv: 0.2,
            hip_kp: 400.0,
            hip_kd: 40.0,
            knee_clear: -1.0,
            knee_land: -0.1,
            clear_time: 0.25,
            knee_kp: 200.0,
            knee_kd: 20.0,
            foot_pitch: 0.0,
            ankle_kp: 60.0,
            ankle_kd: 6.0,
            clock: SwingClock::Liftoff,
            double_support: 0.0,
        }
    }
}

/// The support leg's knee (the `[controller.vla.gait.stance]` section).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Stance {
    /// Include the term.
    pub on: bool,
    /// Desired support-knee angle q3, rad (+ flexes).
    pub knee: f64,
    /// Gains through joint 3: N·m/rad, N·m·s/rad.
    pub knee_kp: f64,
    /// See `knee_kp`.
    pub knee_kd: f64,
    /// Support foot held flat: PD of the foot's pitch q1 to 0 through the support ankle
    /// (joint 2), N·m/rad, N·m·s/rad. Only while the foot pivots on its heel (q1 > 0, toes up)
    /// unless `foot_both_ways`.
    pub foot_kp: f64,
    /// See `foot_kp`.
    pub foot_kd: f64,
    /// Hold the foot flat also while it pivots on its toe (q1 < 0), which resists toe-off.
    pub foot_both_ways: bool,
}

impl Default for Stance {
    fn default() -> Self {
        Self {
            on: false,
            knee: 0.1,
            knee_kp: 300.0,
            knee_kd: 30.0,
            foot_kp: 0.0,
            foot_kd: 0.0,
            foot_both_ways: false,
        }
    }
}

/// The shoulders (the `[controller.vla.gait.arms]` section): a damper, no drive.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Arms {
    /// Include the term.
    pub on: bool,
    /// Viscous damping of each shoulder (joints 11 and 14), N·m·s/rad, added to Table 1's
    /// d11 = d14 = 0.03: τ = −kd q̇. The arm hanging from the shoulder is a pendulum of its own
    /// frequency ≈ 4.85 rad/s, swung by the twist below it; with Table 1's damping alone it
    /// has a second, over-the-head swing at the paper's cadence (docs/section5.md).
    pub shoulder_kd: f64,
}

impl Default for Arms {
    fn default() -> Self {
        Self {
            on: false,
            shoulder_kd: 0.0,
        }
    }
}

/// The gait terms (the `[controller.vla.gait]` section). All OFF by default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct GaitConfig {
    /// Saturation of τh: the head force |K_p δψ| is capped at this, N (0 = no cap).
    pub head_force_limit: f64,
    /// Saturation of the total support-ankle torque τ2 at ± this, N·m (0 = no cap): a flat foot
    /// can only hold about its load times the heel or toe lever; more rolls it onto an edge.
    pub support_ankle_limit: f64,
    /// Posture regulation.
    pub posture: Posture,
    /// Swing leg and foot placement.
    pub swing: Swing,
    /// Support knee.
    pub stance: Stance,
    /// Shoulder damping.
    pub arms: Arms,
}

impl GaitConfig {
    /// Every gain and set-point, by key, for validation.
    pub fn values(&self) -> Vec<(&'static str, f64)> {
        let (p, s, t) = (&self.posture, &self.swing, &self.stance);
        vec![
            ("head_force_limit", self.head_force_limit),
            ("support_ankle_limit", self.support_ankle_limit),
            ("posture.pelvis_pitch", p.pelvis_pitch),
            ("posture.pelvis_kp", p.pelvis_kp),
            ("posture.pelvis_kd", p.pelvis_kd),
            ("posture.trunk_pitch", p.trunk_pitch),
            ("posture.trunk_kp", p.trunk_kp),
            ("posture.trunk_kd", p.trunk_kd),
            ("posture.bend_kp", p.bend_kp),
            ("posture.bend_kd", p.bend_kd),
            ("posture.neck_kp", p.neck_kp),
            ("posture.neck_kd", p.neck_kd),
            ("posture.twist_center_kp", p.twist_center_kp),
            ("posture.twist_center_tau", p.twist_center_tau),
            ("posture.twist_kp", p.twist_kp),
            ("posture.twist_kd", p.twist_kd),
            ("swing.hip_angle", s.hip_angle),
            ("swing.cd", s.cd),
            ("swing.cv", s.cv),
            ("swing.hip_kp", s.hip_kp),
            ("swing.hip_kd", s.hip_kd),
            ("swing.knee_clear", s.knee_clear),
            ("swing.knee_land", s.knee_land),
            ("swing.clear_time", s.clear_time),
            ("swing.knee_kp", s.knee_kp),
            ("swing.knee_kd", s.knee_kd),
            ("swing.foot_pitch", s.foot_pitch),
            ("swing.ankle_kp", s.ankle_kp),
            ("swing.ankle_kd", s.ankle_kd),
            ("swing.double_support", s.double_support),
            ("stance.knee", t.knee),
            ("stance.knee_kp", t.knee_kp),
            ("stance.knee_kd", t.knee_kd),
            ("stance.foot_kp", t.foot_kp),
            ("stance.foot_kd", t.foot_kd),
            ("arms.shoulder_kd", self.arms.shoulder_kd),
        ]
    }

    /// Whether any term is on.
    pub fn any(&self) -> bool {
        self.head_force_limit > 0.0
            || self.support_ankle_limit > 0.0
            || self.posture.on
            || self.swing.on
            || self.stance.on
            || self.arms.on
    }
}

/// What the gait terms measured this period, for logging and tests.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GaitState {
    /// Centre of mass ahead of the support ankle, m.
    pub com_offset: f64,
    /// Forward velocity of the centre of mass, m/s.
    pub com_velocity: f64,
    /// Desired free-thigh world angle θ0 + c_d d + c_v v, rad.
    pub swing_target: f64,
    /// World pitch of the waist (link 4), rad.
    pub pelvis_pitch: f64,
    /// World pitch of the upper body (link 10), rad.
    pub trunk_pitch: f64,
    /// Head reference point ahead of the support ankle, m.
    pub head_ahead: f64,
}

/// The gait terms' controller: kinematic model, scratch, and the swing clock.
#[derive(Debug, Clone)]
pub struct Gait {
    cfg: GaitConfig,
    humanoid: Humanoid,
    data: [Data; 2],
    /// Support switches seen at the last call, and the time the free foot left the floor
    /// since then (None while it has not).
    switches: u32,
    liftoff: Option<f64>,
    /// Low-passed q8, rad, and the time of the last call, s.
    twist_mean: f64,
    last_t: Option<f64>,
    /// What the last call measured.
    pub state: GaitState,
}

/// World pitch of a link whose long axis is its z axis (about −y, + counter-clockwise).
pub(crate) fn pitch(r: &Matrix3<f64>) -> f64 {
    (-r[(0, 2)]).atan2(r[(2, 2)])
}

/// Pitch rate about −y, rad/s.
pub(crate) fn pitch_rate(w: &Vector3<f64>) -> f64 {
    -w.y
}

pub(crate) fn pd(kp: f64, kd: f64, target: f64, x: f64, xd: f64) -> f64 {
    kp * (target - x) - kd * xd
}

use model::links::{FREE_FOOT, FREE_THIGH, HEAD, SUPPORT_SHANK, UPPER_BODY, WAIST};

impl Gait {
    /// The gait terms for `humanoid` (the controller's own model).
    pub fn new(humanoid: Humanoid, cfg: GaitConfig) -> Self {
        let data = [
            Data::new(humanoid.fixed(Side::Right)),
            Data::new(humanoid.fixed(Side::Left)),
        ];
        Self {
            cfg,
            humanoid,
            data,
            switches: 0,
            liftoff: None,
            twist_mean: 0.0,
            last_t: None,
            state: GaitState::default(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &GaitConfig {
        &self.cfg
    }

    /// Add the gait terms for `obs` to `out` (N·m, paper joint order). `paper_free_hip` is the
    /// free-hip torque the rest of the law applies (τt5), which the support hip compensates
    /// when `posture.compensate_free_hip` is set.
    pub fn torque(&mut self, obs: &Observation, paper_free_hip: f64, out: &mut [f64; N_JOINTS]) {
        if obs.switches != self.switches {
            self.switches = obs.switches;
            self.liftoff = None;
        }
        if self.liftoff.is_none() && obs.free_foot == ContactPhase::Swing {
            self.liftoff = Some(obs.t);
        }
        let dt = self.last_t.map_or(0.0, |t0| (obs.t - t0).max(0.0));
        self.last_t = Some(obs.t);
        let tau = self.cfg.posture.twist_center_tau.max(1e-3);
        self.twist_mean += (obs.q[WAIST_TWIST] - self.twist_mean) * (dt / tau).min(1.0);
        let a = &self.cfg.arms;
        if a.on {
            for j in [RIGHT_SHOULDER, LEFT_SHOULDER] {
                out[j] -= a.shoulder_kd * obs.qd[j];
            }
        }
        if !(self.cfg.posture.on || self.cfg.swing.on || self.cfg.stance.on) {
            return;
        }
        let s = obs.support.index();
        let model = self.humanoid.fixed(obs.support);
        let d = &mut self.data[s];
        if model::forward_kinematics(model, d, &obs.q).is_err()
            || model::world_velocities(model, d, &obs.qd).is_err()
        {
            return;
        }
        // Centre of mass and its velocity in the support-rooted frame.
        let (mut m, mut c, mut v) = (0.0, Vector3::zeros(), Vector3::zeros());
        for (i, l) in model.links.iter().enumerate() {
            let r = d.world_rot[i] * l.com;
            m += l.mass;
            c += l.mass * (d.world_pos[i] + r);
            v += l.mass * (d.vel[i] + d.omega[i].cross(&r));
        }
        let (c, v) = (c / m, v / m);
        let ankle = d.world_pos[SUPPORT_SHANK];
        let st = &mut self.state;
        st.com_offset = c.x - ankle.x;
        st.com_velocity = v.x;
        st.pelvis_pitch = pitch(&d.world_rot[WAIST]);
        st.trunk_pitch = pitch(&d.world_rot[UPPER_BODY]);
        let (hl, hp) = self.humanoid.head_point(obs.support);
        st.head_ahead = model::point_position(d, hl, &hp).x - ankle.x;

        let mut free_hip = paper_free_hip;
        let sw = &self.cfg.swing;
        if sw.on {
            st.swing_target = sw.hip_angle + sw.cd * st.com_offset + sw.cv * st.com_velocity;
            let fp = pitch(&d.world_rot[FREE_FOOT]);
            let fpd = pitch_rate(&d.omega[FREE_FOOT]);
            out[FREE_ANKLE] += pd(sw.ankle_kp, sw.ankle_kd, sw.foot_pitch, fp, fpd);
            if obs.t - obs.t_switch < sw.double_support {
                // The trailing foot stays down: knee extended, no thigh target.
                out[FREE_KNEE] += pd(
                    sw.knee_kp,
                    sw.knee_kd,
                    sw.knee_land,
                    obs.q[FREE_KNEE],
                    obs.qd[FREE_KNEE],
                );
            } else {
                // Thigh hangs along −z; its world angle is the pitch of its frame.
                let th = pitch(&d.world_rot[FREE_THIGH]);
                let thd = pitch_rate(&d.omega[FREE_THIGH]);
                let t5 = pd(sw.hip_kp, sw.hip_kd, st.swing_target, th, thd);
                out[FREE_HIP] += t5;
                free_hip += t5;
                let start = match sw.clock {
                    SwingClock::Liftoff => self.liftoff,
                    SwingClock::Switch => Some(obs.t_switch + sw.double_support),
                };
                let knee = match start {
                    Some(t0) if obs.t - t0 >= sw.clear_time => sw.knee_land,
                    _ => sw.knee_clear,
                };
                out[FREE_KNEE] += pd(
                    sw.knee_kp,
                    sw.knee_kd,
                    knee,
                    obs.q[FREE_KNEE],
                    obs.qd[FREE_KNEE],
                );
            }
        }
        let p = &self.cfg.posture;
        if p.on {
            let w = pitch_rate(&d.omega[WAIST]);
            let mut t4 = pd(p.pelvis_kp, p.pelvis_kd, p.pelvis_pitch, st.pelvis_pitch, w);
            if p.compensate_free_hip {
                t4 += free_hip;
            }
            out[SUPPORT_HIP] += t4;
            let wt = pitch_rate(&d.omega[UPPER_BODY]);
            out[TRUNK_PITCH] += pd(p.trunk_kp, p.trunk_kd, p.trunk_pitch, st.trunk_pitch, wt);
            out[LATERAL_BEND] += pd(
                p.bend_kp,
                p.bend_kd,
                0.0,
                obs.q[LATERAL_BEND],
                obs.qd[LATERAL_BEND],
            );
            let hp = pitch(&d.world_rot[HEAD]);
            let hw = pitch_rate(&d.omega[HEAD]);
            out[NECK] += pd(p.neck_kp, p.neck_kd, 0.0, hp, hw);
            out[WAIST_TWIST] -= p.twist_center_kp * self.twist_mean;
            out[WAIST_TWIST] += pd(
                p.twist_kp,
                p.twist_kd,
                0.0,
                obs.q[WAIST_TWIST],
                obs.qd[WAIST_TWIST],
            );
        }
        let k = &self.cfg.stance;
        if k.on {
            out[SUPPORT_KNEE] += pd(
                k.knee_kp,
                k.knee_kd,
                k.knee,
                obs.q[SUPPORT_KNEE],
                obs.qd[SUPPORT_KNEE],
            );
            // A positive τ2 turns the foot toes-down (its reaction), so τ2 = kp q1 + kd q̇1.
            let q1 = obs.q[SUPPORT_PIVOT];
            if q1 > 0.0 || k.foot_both_ways {
                out[SUPPORT_ANKLE] += k.foot_kp * q1 + k.foot_kd * obs.qd[SUPPORT_PIVOT];
            }
        }
    }
}
