//! The balance law: a controller that keeps the robot up from any instant of the gait with
//! what the robot's own sensors give — the joint encoders (q2..q17 and their rates), the
//! support foot's pitch q1 (an IMU on the foot), which foot supports and the free foot's
//! contact phase (foot switches): the [`Observation`] without ψ. It does not use vision, nor
//! anything of the simulator; it uses its own model of the robot ([`Humanoid`]: kinematics and
//! gravity torques), as a robot's own controller would.
//!
//! It lands the free foot where the body's momentum can be stopped, comes to rest in double
//! support, brings the feet side by side and stands for as long as it runs. It is the plant's
//! fallback while no controller answers, and, started at t = 0, the `stand` law.
//!
//! # What it measures
//!
//! Everything in the frame F of the tree rooted at the supporting foot: origin at joint 1 (the
//! sole point under the support ankle), axes parallel to the world's (x forward, z up; the floor
//! is level), from the model's kinematics at the measured q, q̇:
//!
//! - the centre of mass c and its velocity ċ;
//! - the floor: the lowest sole point of the support foot (it is on the floor);
//! - the capture point ξ = c_x + ċ_x / ω, ω = √(g / (c_z − floor)): where the centre of mass of
//!   a linear inverted pendulum comes to rest over a point foot (Pratt et al. 2006, "Capture
//!   point"). A foot whose sole covers ξ can stop the body;
//! - the support polygon: rearmost heel to foremost toe of the feet on the floor.
//!
//! # Modes
//!
//! - **Step**, while the free foot is in the air, or when ξ has left the polygon (by more than
//!   `capture_margin`) on the side the free foot can step to, or to close the stance: the free
//!   foot's sole centre is driven to `step_lead` beyond ξ (away from the support foot), or beside
//!   the support foot for a closing step; its ankle `clearance` above the floor until the sole
//!   centre is within `land_window` of that point, coming down as it nears it and pressed
//!   `land_press` into the floor at it (a step begun on the floor first rises `lift_clear`). The
//!   target follows ξ every period. The leg is solved as two links (the model's thigh and
//!   shank) for the thigh's world pitch and the knee angle, each held by a PD; the free foot is
//!   held flat; the support knee bends to `step_knee` (a lower hip reaches further); the weight
//!   leaves the free foot at `share_rate`.
//! - **Stand**, when the free foot is on the floor and ξ inside the polygon: a spring–damper
//!   force F on the centre of mass towards `stand_com` ahead of the ankles' midpoint (`com_kp`,
//!   `com_kd`, capped at `force_limit`), damping of the hip's vertical motion (`height_kd`),
//!   the support knee held at `stand_knee` (the height; the free leg follows, damped by
//!   `free_leg_kd`: a second knee PD would fight the first through the floor and move the weight
//!   between the feet). F acts at the support hip through the support
//!   ankle and knee (J_hipᵀ F: virtual model control, Pratt et al. 2001), and the free foot takes
//!   its share of the weight and of F (−J_footᵀ f at its centre of pressure): the share that
//!   puts the two feet's centres of pressure where their sum makes F (the zero-moment point
//!   x_z = c_x − F_x h / (m g + F_z)), each foot at its sole's centre when x_z lies between them,
//!   at least `min_share` on each (the support foot, the law's root, is never unloaded), changing
//!   at `share_rate`. Once still (`settle_speed`) with the ankles more than `feet_apart` apart,
//!   the centre of mass moves over the support foot, the free foot's share following the centre
//!   of pressure down to 0, and a closing step brings the free foot beside it: the robot ends in
//!   a stance like the initial one (standing staggered failed more often, docs/fallback.md).
//!
//! # In both modes
//!
//! - Gravity compensation g(q) of the tree rooted at the support foot (the model's Newton–Euler
//!   passes with q̇ = q̈ = 0), so that the PD terms only correct errors and need no large gains.
//! - Posture: the waist's world pitch held level through the support hip (which also takes up
//!   the reactions of the free hip's and the trunk pitch's corrections, so that the waist sees
//!   only its own PD: SIMBICON's stance-hip rule), the upper body's world pitch through joint
//!   10, the lateral bend and the trunk twist at 0 (the twist's swing stopped), the arms at 0,
//!   the head level.
//! - The support ankle's torque kept within what the support foot can hold without rolling onto
//!   its toe or heel (its load times the lever to the toe or heel, less `ankle_margin`), plus a
//!   PD turning a support foot that pivots (q1 ≠ 0) back flat.
//! - The knees' set-point moves between `step_knee` and `stand_knee` at `knee_rate`.
//!
//! Gains are N·m/rad and N·m·s/rad on angles (pitch angles about −y, as the joints), N/m and
//! N·s/m on positions. The body's loops are slow (the centre of mass: √(2500 / 64) ≈ 6 rad/s,
//! about critically damped), the swing leg's a few Hz, all far below the 1 kHz control rate,
//! with gravity compensated by the model, so the law does not hinge on their values: ±10 %
//! trunk mass and ±10 % friction are measured (docs/fallback.md).
//!
//! The law keeps a little memory: whether a step is under way (whether its foot has left the
//! floor and risen, whether it closes the stance), the weight share and the knees' set-point
//! (rate-limited), all reset or carried over at a support switch. It knows nothing of the law
//! that ran before it.

use common::joints::{
    FREE_ANKLE, FREE_HIP, FREE_KNEE, LATERAL_BEND, NECK, SUPPORT_ANKLE, SUPPORT_HIP, SUPPORT_KNEE,
    SUPPORT_PIVOT, TRUNK_PITCH, WAIST_TWIST,
};
use common::{ContactPhase, Side, N_JOINTS};
use model::{Data, Humanoid};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::gait::{pd, pitch, pitch_rate};
use crate::{ControlLaw, Observation};
use common::config::BadValue;

/// Gains and set-points of the balance law (the module docs say what each term does).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BalanceConfig {
    /// Standing: horizontal spring on the centre of mass, N/m.
    pub com_kp: f64,
    /// Standing: damping of the centre of mass's horizontal velocity, N·s/m.
    pub com_kd: f64,
    /// Standing: damping of the support hip's vertical velocity, N·s/m.
    pub height_kd: f64,
    /// Standing: the spring–damper force is capped at this, each of x and z, N.
    pub force_limit: f64,
    /// Standing: the centre of mass this far ahead of the midpoint of the ankles, m.
    pub stand_com: f64,
    /// Standing: knee flexion of the support leg, rad.
    pub stand_knee: f64,
    /// Standing: the least share of the weight each foot carries (keeps both feet loaded), 0..0.5.
    pub min_share: f64,
    /// How fast the weight moves from foot to foot, share per second (a touchdown loads the new
    /// foot over 1 / rate s, not at once).
    pub share_rate: f64,
    /// Standing still: the centre of mass slower than this, m/s.
    pub settle_speed: f64,
    /// Standing still with the ankles farther apart than this (m), a closing step follows.
    pub feet_apart: f64,
    /// Stepping: support knee flexion (a lower hip lets the free foot reach further), rad.
    pub step_knee: f64,
    /// How fast the knees' set-point moves between `step_knee` and `stand_knee`, rad/s.
    pub knee_rate: f64,
    /// Support knee gains, N·m/rad, N·m·s/rad.
    pub knee_kp: f64,
    /// See `knee_kp`.
    pub knee_kd: f64,
    /// Waist (link 4) world pitch held at 0 through the support hip, N·m/rad, N·m·s/rad.
    pub pelvis_kp: f64,
    /// See `pelvis_kp`.
    pub pelvis_kd: f64,
    /// Upper body (link 10) world pitch held at 0 through joint 10, N·m/rad, N·m·s/rad.
    pub trunk_kp: f64,
    /// See `trunk_kp`.
    pub trunk_kd: f64,
    /// Lateral bend q9 and trunk twist q8 held at 0, N·m/rad, N·m·s/rad.
    pub spine_kp: f64,
    /// See `spine_kp`.
    pub spine_kd: f64,
    /// Head (link 17) world pitch held at 0 through the neck, N·m/rad, N·m·s/rad.
    pub neck_kp: f64,
    /// See `neck_kp`.
    pub neck_kd: f64,
    /// Arms (joints 11–16) held at 0, N·m/rad, N·m·s/rad.
    pub arm_kp: f64,
    /// See `arm_kp`.
    pub arm_kd: f64,
    /// Stepping: free thigh's world pitch towards the leg solution, N·m/rad, N·m·s/rad.
    pub swing_hip_kp: f64,
    /// See `swing_hip_kp`.
    pub swing_hip_kd: f64,
    /// Stepping: free knee towards the leg solution, N·m/rad, N·m·s/rad.
    pub swing_knee_kp: f64,
    /// See `swing_knee_kp`.
    pub swing_knee_kd: f64,
    /// Standing: damping of the free hip and knee (the closed chain of the two legs), N·m·s/rad.
    pub free_leg_kd: f64,
    /// Free foot's world pitch held at 0 (flat) through the free ankle, N·m/rad, N·m·s/rad.
    pub foot_kp: f64,
    /// See `foot_kp`.
    pub foot_kd: f64,
    /// Support foot turned back flat while it pivots, τ2 += kp q1 + kd q̇1: N·m/rad, N·m·s/rad.
    pub support_foot_kp: f64,
    /// See `support_foot_kp`.
    pub support_foot_kd: f64,
    /// Stepping: the free ankle's height above the floor while the foot moves, m.
    pub clearance: f64,
    /// Stepping: the free sole's centre lands this far beyond the capture point, m.
    pub step_lead: f64,
    /// Stepping: the foot comes down over this last distance to its landing point, m.
    pub land_window: f64,
    /// Stepping: depth below the floor the free ankle is driven to at the landing point, m.
    pub land_press: f64,
    /// Stepping: a step begun on the floor comes down only after its sole has risen this high,
    /// m (no scuffing; the plant's support switch also needs the foot to have left the floor).
    pub lift_clear: f64,
    /// ξ must be this far inside the support polygon to stand without a step, m.
    pub capture_margin: f64,
    /// Stepping: a free foot low and this far (m) ahead of the support ankle, while the centre
    /// of mass has passed the support toe, is put down where it is.
    pub min_step: f64,
    /// Distance from the toe and the heel the feet's centres of pressure are kept, m.
    pub ankle_margin: f64,
    /// Largest rate of change of any joint's torque, N·m/s (0: none): the law's own mode
    /// changes (a touchdown, a support switch) come as ramps of a few ms, not jumps.
    pub slew_rate: f64,
}

impl Default for BalanceConfig {
    fn default() -> Self {
        Self {
            com_kp: 2500.0,
            com_kd: 800.0,
            height_kd: 600.0,
            force_limit: 200.0,
            stand_com: 0.06,
            stand_knee: 0.2,
            min_share: 0.15,
            share_rate: 10.0,
            settle_speed: 0.05,
            feet_apart: 0.05,
            step_knee: 0.5,
            knee_rate: 1.0,
            knee_kp: 600.0,
            knee_kd: 40.0,
            pelvis_kp: 600.0,
            pelvis_kd: 60.0,
            trunk_kp: 400.0,
            trunk_kd: 40.0,
            spine_kp: 200.0,
            spine_kd: 20.0,
            neck_kp: 30.0,
            neck_kd: 3.0,
            arm_kp: 10.0,
            arm_kd: 1.0,
            swing_hip_kp: 400.0,
            swing_hip_kd: 40.0,
            swing_knee_kp: 300.0,
            swing_knee_kd: 30.0,
            free_leg_kd: 20.0,
            foot_kp: 100.0,
            foot_kd: 10.0,
            support_foot_kp: 300.0,
            support_foot_kd: 20.0,
            clearance: 0.05,
            step_lead: 0.03,
            land_window: 0.1,
            land_press: 0.01,
            lift_clear: 0.02,
            capture_margin: 0.03,
            min_step: 0.1,
            ankle_margin: 0.02,
            slew_rate: 20_000.0,
        }
    }
}

impl BalanceConfig {
    /// Every value by key, for validation.
    fn values(&self) -> [(&'static str, f64); 42] {
        [
            ("com_kp", self.com_kp),
            ("com_kd", self.com_kd),
            ("height_kd", self.height_kd),
            ("force_limit", self.force_limit),
            ("stand_com", self.stand_com),
            ("stand_knee", self.stand_knee),
            ("min_share", self.min_share),
            ("share_rate", self.share_rate),
            ("settle_speed", self.settle_speed),
            ("feet_apart", self.feet_apart),
            ("step_knee", self.step_knee),
            ("knee_rate", self.knee_rate),
            ("knee_kp", self.knee_kp),
            ("knee_kd", self.knee_kd),
            ("pelvis_kp", self.pelvis_kp),
            ("pelvis_kd", self.pelvis_kd),
            ("trunk_kp", self.trunk_kp),
            ("trunk_kd", self.trunk_kd),
            ("spine_kp", self.spine_kp),
            ("spine_kd", self.spine_kd),
            ("neck_kp", self.neck_kp),
            ("neck_kd", self.neck_kd),
            ("arm_kp", self.arm_kp),
            ("arm_kd", self.arm_kd),
            ("swing_hip_kp", self.swing_hip_kp),
            ("swing_hip_kd", self.swing_hip_kd),
            ("swing_knee_kp", self.swing_knee_kp),
            ("swing_knee_kd", self.swing_knee_kd),
            ("free_leg_kd", self.free_leg_kd),
            ("foot_kp", self.foot_kp),
            ("foot_kd", self.foot_kd),
            ("support_foot_kp", self.support_foot_kp),
            ("support_foot_kd", self.support_foot_kd),
            ("clearance", self.clearance),
            ("step_lead", self.step_lead),
            ("land_window", self.land_window),
            ("land_press", self.land_press),
            ("lift_clear", self.lift_clear),
            ("capture_margin", self.capture_margin),
            ("min_step", self.min_step),
            ("ankle_margin", self.ankle_margin),
            ("slew_rate", self.slew_rate),
        ]
    }

    /// Check every value: finite and ≥ 0, knee flexions in [0, 2] rad, `min_share` ≤ 0.5,
    /// `land_window` > 0.
    pub fn validate(&self) -> Result<(), BadValue> {
        for (k, v) in self.values() {
            let (ok, expected) = match k {
                "stand_knee" | "step_knee" => (
                    (0.0..=2.0).contains(&v),
                    "must be a knee flexion in [0, 2] rad",
                ),
                "min_share" => ((0.0..=0.5).contains(&v), "must be a share in [0, 0.5]"),
                "land_window" => (v.is_finite() && v > 0.0, "must be a distance > 0 m"),
                _ => (v.is_finite() && v >= 0.0, "must be finite and >= 0"),
            };
            if !ok {
                return Err(BadValue {
                    key: format!("balance.{k}"),
                    value: v.to_string(),
                    expected: expected.into(),
                });
            }
        }
        Ok(())
    }
}

/// What the balance law does this period.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Both feet on the floor, the capture point inside the polygon: standing.
    #[default]
    Stand,
    /// The free foot moving to (or onto) its landing point.
    Step,
}

/// What the last call measured and decided (frame F of the module docs: m, m/s, N).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BalanceState {
    /// The mode.
    pub mode: Mode,
    /// A closing step (the free foot to beside the support foot) is under way.
    pub closing: bool,
    /// Centre of mass, x and height above the floor.
    pub com: [f64; 2],
    /// Its velocity, x and z.
    pub com_velocity: [f64; 2],
    /// Capture point ξ, x.
    pub capture: f64,
    /// Support polygon: rearmost heel and foremost toe, x.
    pub polygon: [f64; 2],
    /// The free ankle, x and height above the floor.
    pub free_ankle: [f64; 2],
    /// Stepping: where the free ankle is driven, x and height above the floor.
    pub ankle_target: [f64; 2],
    /// The free foot's share of the weight, 0..1.
    pub free_share: f64,
    /// Standing: the spring–damper force on the body, x and z.
    pub force: [f64; 2],
    /// Standing: the centre of pressure of both feet that makes that force, x.
    pub zmp: f64,
}

use model::links::{
    ARMS, FREE_FOOT, FREE_SHANK, FREE_THIGH, HEAD, SUPPORT_FOOT, SUPPORT_SHANK, UPPER_BODY, WAIST,
};

/// Fixed geometry of one rooting of the model.
#[derive(Debug, Clone)]
struct Legs {
    /// Hip–knee and knee–ankle lengths, m.
    thigh: f64,
    shank: f64,
    /// [support, free] foot: heel and toe sole points in the foot's frame.
    soles: [[Vector3<f64>; 2]; 2],
}

/// What one period's kinematics give (frame F).
struct Measured {
    c: Vector3<f64>,
    v: Vector3<f64>,
    xi: f64,
    floor: f64,
    /// [support, free] × [heel, toe] sole points.
    soles: [[Vector3<f64>; 2]; 2],
    /// Support polygon (x).
    lo: f64,
    hi: f64,
    ankle_s: Vector3<f64>,
    ankle_f: Vector3<f64>,
}

impl Measured {
    /// Centre of the support (0) or free (1) sole.
    fn centre(&self, foot: usize) -> Vector3<f64> {
        0.5 * (self.soles[foot][0] + self.soles[foot][1])
    }

    /// Rear and front x of the support (0) or free (1) sole, `margin` inside.
    fn span(&self, foot: usize, margin: f64) -> (f64, f64) {
        let [h, t] = self.soles[foot];
        (h.x.min(t.x) + margin, h.x.max(t.x) - margin)
    }
}

/// The balance law (module docs).
#[derive(Debug, Clone)]
pub struct Balance {
    cfg: BalanceConfig,
    humanoid: Humanoid,
    legs: [Legs; 2],
    data: [Data; 2],
    gravity: [Data; 2],
    mass: f64,
    g: f64,
    jac: Vec<f64>,
    /// Support switches at the last call (None before the first).
    switches: Option<u32>,
    /// A step is under way; its foot has left the floor; it has risen `lift_clear`; it closes
    /// the stance; where its sole's centre lands (x, frame F of the last call).
    stepping: bool,
    lifted: bool,
    cleared: bool,
    closing: bool,
    landing: Option<f64>,
    /// The share of the weight on the right foot applied last (rate-limited) and when (s).
    right_share: Option<(f64, f64)>,
    /// The knees' set-point applied last (rad, rate-limited) and when (s).
    knee: Option<(f64, f64)>,
    /// The torque returned last (N·m), the support it was numbered for, and when (s).
    last: Option<([f64; N_JOINTS], Side, f64)>,
    /// The last call found the robot standing at rest ([`Self::settling`]).
    at_rest: bool,
    /// What the last call measured and decided.
    pub state: BalanceState,
}

impl Balance {
    /// The law for `humanoid` (the controller's own model) with the gains `cfg`, checked first.
    pub fn new(humanoid: Humanoid, cfg: BalanceConfig) -> Result<Self, BadValue> {
        cfg.validate()?;
        Ok(Self::build(humanoid, cfg))
    }

    /// The law with the default gains.
    pub fn with_defaults(humanoid: Humanoid) -> Self {
        Self::build(humanoid, BalanceConfig::default())
    }

    /// Whether its last call found the robot still being caught, not yet standing at rest:
    /// stepping ([`Mode::Step`]) or the centre of mass moving (forward or up/down) faster than
    /// `settle_speed`, from the joint angles and rates over the standing feet; `true` before
    /// its first call. A walk started before takes over a body the law has not yet stopped:
    /// gaps 1 ms after a toe-first landing, the silent walk's last torque held 50 ms, threw the
    /// robot back at 0.5 m/s or left it rising from a split, and a walk that took over 0.3 or
    /// 1 s later fell within 9 steps. Whoever hands the joints back from this law waits until
    /// it is not settling.
    pub fn settling(&self) -> bool {
        !self.at_rest
    }

    fn build(humanoid: Humanoid, cfg: BalanceConfig) -> Self {
        let sides = [Side::Right, Side::Left];
        let legs = sides.map(|s| {
            let m = humanoid.fixed(s);
            Legs {
                thigh: m.joints[FREE_SHANK].placement_pos.norm(),
                shank: m.joints[FREE_FOOT].placement_pos.norm(),
                soles: humanoid.sole_edges(s),
            }
        });
        let m = humanoid.fixed(Side::Right);
        Self {
            data: sides.map(|s| Data::new(humanoid.fixed(s))),
            gravity: sides.map(|s| Data::new(humanoid.fixed(s))),
            mass: m.total_mass(),
            g: m.gravity.norm(),
            jac: vec![0.0; 3 * N_JOINTS],
            legs,
            humanoid,
            cfg,
            switches: None,
            stepping: false,
            lifted: false,
            cleared: false,
            closing: false,
            landing: None,
            right_share: None,
            knee: None,
            last: None,
            at_rest: false,
            state: BalanceState::default(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &BalanceConfig {
        &self.cfg
    }

    /// The kinematic quantities of the module docs, from the forward kinematics and world
    /// velocities in `self.data[side]`.
    fn measure(&self, support: Side, touching: bool) -> Measured {
        let side = support.index();
        let model = self.humanoid.fixed(support);
        let d = &self.data[side];
        let (mut c, mut v) = (Vector3::zeros(), Vector3::zeros());
        for (i, l) in model.links.iter().enumerate() {
            let r = d.world_rot[i] * l.com;
            c += l.mass * (d.world_pos[i] + r);
            v += l.mass * (d.vel[i] + d.omega[i].cross(&r));
        }
        let (c, v) = (c / self.mass, v / self.mass);
        let legs = &self.legs[side];
        let soles = [SUPPORT_FOOT, FREE_FOOT].map(|link| {
            let k = usize::from(link == FREE_FOOT);
            legs.soles[k].map(|p| d.world_pos[link] + d.world_rot[link] * p)
        });
        let floor = soles[0][0].z.min(soles[0][1].z);
        let omega = (self.g / (c.z - floor).max(0.1)).sqrt();
        let mut m = Measured {
            c,
            v,
            xi: c.x + v.x / omega,
            floor,
            soles,
            lo: 0.0,
            hi: 0.0,
            ankle_s: d.world_pos[SUPPORT_SHANK],
            ankle_f: d.world_pos[FREE_FOOT],
        };
        (m.lo, m.hi) = m.span(0, 0.0);
        if touching {
            let (l, h) = m.span(1, 0.0);
            m.lo = m.lo.min(l);
            m.hi = m.hi.max(h);
        }
        m
    }

    /// Update the mode's memory for this period; the mode.
    fn decide(&mut self, obs: &Observation, m: &Measured, touching: bool) -> Mode {
        let cfg = &self.cfg;
        if self.switches != Some(obs.switches) {
            self.switches = Some(obs.switches);
            self.stepping = false;
            self.lifted = false;
            self.closing = false;
            self.landing = None;
        }
        if !touching {
            if !self.stepping {
                self.cleared = true; // in the air already: a step under way
            }
            self.stepping = true;
            self.lifted = true;
        } else if self.stepping && self.lifted {
            // Landed (the plant has not switched support yet), unless the foot only scuffs the
            // floor on its way: sliding, short of its landing point.
            let short = self
                .landing
                .is_some_and(|x| (m.centre(1).x - x).abs() > cfg.land_window);
            if !(obs.free_foot == ContactPhase::Slipping && short) {
                self.stepping = false;
                self.lifted = false;
                self.closing = false;
            }
        }
        if touching && !self.stepping {
            // ξ out of the polygon on the side the free foot can step to.
            let mg = cfg.capture_margin;
            let ahead = m.xi > m.hi - mg && m.ankle_f.x <= m.ankle_s.x + 0.02;
            let behind = m.xi < m.lo + mg && m.ankle_f.x >= m.ankle_s.x - 0.02;
            if ahead || behind {
                self.stepping = true;
                self.closing = false;
                self.cleared = false;
            }
        }
        if touching && !self.stepping {
            // Standing still with the feet apart: the weight onto the support foot, then a
            // closing step.
            let still = m.v.x.abs() < cfg.settle_speed;
            let settled = still && (m.xi - self.stand_x(m)).abs() < cfg.capture_margin;
            if !self.closing && settled && (m.ankle_f.x - m.ankle_s.x).abs() > cfg.feet_apart {
                self.closing = true;
            }
            let unloaded = self.free_share_now(obs).is_some_and(|s| s <= 0.01);
            if self.closing && still && (m.c.x - m.centre(0).x).abs() < 0.02 && unloaded {
                self.stepping = true;
                self.cleared = false;
            }
        }
        if self.stepping {
            Mode::Step
        } else {
            Mode::Stand
        }
    }

    /// Where the centre of mass stands: `stand_com` ahead of the ankles' midpoint, x.
    fn stand_x(&self, m: &Measured) -> f64 {
        0.5 * (m.ankle_s.x + m.ankle_f.x) + self.cfg.stand_com
    }

    /// The free foot's share applied last, if any.
    fn free_share_now(&self, obs: &Observation) -> Option<f64> {
        self.right_share.map(|(r, _)| {
            if obs.support == Side::Left {
                r
            } else {
                1.0 - r
            }
        })
    }

    /// The torques for `obs`, or `None` if the kinematics refuse q or q̇ (not finite).
    fn compute(&mut self, obs: &Observation) -> Option<[f64; N_JOINTS]> {
        let side = obs.support.index();
        let touching = obs.free_foot.touching();
        // g(q) first: its passes overwrite the velocities of the scratch they use.
        let model = self.humanoid.fixed(obs.support);
        model::gravity_torques(model, &mut self.gravity[side], &obs.q).ok()?;
        let mut tau = [0.0; N_JOINTS];
        tau.copy_from_slice(&self.gravity[side].tau);
        model::forward_kinematics(model, &mut self.data[side], &obs.q).ok()?;
        model::world_velocities(model, &mut self.data[side], &obs.qd).ok()?;
        let m = self.measure(obs.support, touching);
        let was_stepping = self.stepping;
        let mode = self.decide(obs, &m, touching);
        if !was_stepping {
            self.landing = None; // a new step: its landing point comes from this period
        }
        let mut st = BalanceState {
            mode,
            closing: self.closing,
            com: [m.c.x, m.c.z - m.floor],
            com_velocity: [m.v.x, m.v.z],
            capture: m.xi,
            polygon: [m.lo, m.hi],
            free_ankle: [m.ankle_f.x, m.ankle_f.z - m.floor],
            ..BalanceState::default()
        };
        self.at_rest = mode == Mode::Stand && m.v.x.hypot(m.v.z) < self.cfg.settle_speed;
        let knee = self.knee_setpoint(obs, mode);
        let upper = self.posture(obs, &mut tau);
        let (support_load, free_hip) = match mode {
            Mode::Step => self.step(obs, &m, knee, &mut tau, &mut st),
            Mode::Stand => self.stand(obs, &m, knee, &mut tau, &mut st),
        };
        let cfg = &self.cfg;
        let d = &self.data[side];
        // The waist sees only its own PD: the support hip also takes up the reactions of the
        // free hip's and the trunk's corrections.
        let waist = pd(
            cfg.pelvis_kp,
            cfg.pelvis_kd,
            0.0,
            pitch(&d.world_rot[WAIST]),
            pitch_rate(&d.omega[WAIST]),
        );
        tau[SUPPORT_HIP] += waist + free_hip + upper;
        // The support ankle within what the foot can hold (a positive τ2 presses the toes:
        // τ2 = load × lever of the centre of pressure ahead of the ankle), plus turning a
        // pivoting foot flat (a positive τ2 turns it toes-down).
        let (rear, front) = m.span(0, cfg.ankle_margin);
        let (lo_t, hi_t) = (
            support_load * (rear - m.ankle_s.x),
            support_load * (front - m.ankle_s.x),
        );
        tau[SUPPORT_ANKLE] = tau[SUPPORT_ANKLE].clamp(lo_t.min(hi_t), hi_t.max(lo_t))
            + cfg.support_foot_kp * obs.q[SUPPORT_PIVOT]
            + cfg.support_foot_kd * obs.qd[SUPPORT_PIVOT];
        tau[SUPPORT_PIVOT] = 0.0;
        self.slew(obs, &mut tau);
        self.state = st;
        Some(tau)
    }

    /// Limit each joint's torque change since the last call to `slew_rate` (the last torque
    /// renumbered if the support switched since).
    fn slew(&mut self, obs: &Observation, tau: &mut [f64; N_JOINTS]) {
        let rate = self.cfg.slew_rate;
        if let Some((mut last, side, t)) = self.last {
            if rate > 0.0 {
                if side != obs.support {
                    common::joints::swap_leg_roles(&mut last);
                }
                let max = rate * (obs.t - t).max(0.0);
                for (v, l) in tau.iter_mut().zip(last) {
                    *v = l + (*v - l).clamp(-max, max);
                }
            }
        }
        self.last = Some((*tau, obs.support, obs.t));
    }

    /// The knees' set-point for `mode`, moved at `knee_rate` from the last (the first call
    /// starts from the support knee's angle).
    fn knee_setpoint(&mut self, obs: &Observation, mode: Mode) -> f64 {
        let cfg = &self.cfg;
        let wanted = match mode {
            Mode::Step => cfg.step_knee,
            Mode::Stand => cfg.stand_knee,
        };
        let knee = match self.knee {
            Some((k, t)) => {
                let dk = cfg.knee_rate * (obs.t - t).max(0.0);
                k + (wanted - k).clamp(-dk, dk)
            }
            None => obs.q[SUPPORT_KNEE].clamp(cfg.stand_knee.min(cfg.step_knee), 2.0),
        };
        self.knee = Some((knee, obs.t));
        knee
    }

    /// Trunk, spine, neck and arms into `tau`; returns the trunk pitch's correction (for the
    /// support hip to take up).
    fn posture(&self, obs: &Observation, tau: &mut [f64; N_JOINTS]) -> f64 {
        let cfg = &self.cfg;
        let d = &self.data[obs.support.index()];
        let upper = pd(
            cfg.trunk_kp,
            cfg.trunk_kd,
            0.0,
            pitch(&d.world_rot[UPPER_BODY]),
            pitch_rate(&d.omega[UPPER_BODY]),
        );
        tau[TRUNK_PITCH] += upper;
        for k in [WAIST_TWIST, LATERAL_BEND] {
            tau[k] += pd(cfg.spine_kp, cfg.spine_kd, 0.0, obs.q[k], obs.qd[k]);
        }
        tau[NECK] += pd(
            cfg.neck_kp,
            cfg.neck_kd,
            0.0,
            pitch(&d.world_rot[HEAD]),
            pitch_rate(&d.omega[HEAD]),
        );
        for k in ARMS {
            tau[k] += pd(cfg.arm_kp, cfg.arm_kd, 0.0, obs.q[k], obs.qd[k]);
        }
        upper
    }

    /// The free foot held flat, N·m at the free ankle.
    fn free_foot_flat(&self, side: usize) -> f64 {
        let d = &self.data[side];
        pd(
            self.cfg.foot_kp,
            self.cfg.foot_kd,
            0.0,
            pitch(&d.world_rot[FREE_FOOT]),
            pitch_rate(&d.omega[FREE_FOOT]),
        )
    }

    /// `tau` −= J_footᵀ f: the free foot pushes the floor with `f` (N, frame F) at `at`, so the
    /// floor carries that much of the robot there.
    fn on_free_foot(
        &mut self,
        support: Side,
        at: &Vector3<f64>,
        f: &Vector3<f64>,
        tau: &mut [f64; N_JOINTS],
    ) {
        let model = self.humanoid.fixed(support);
        model::point_jacobian(
            model,
            &self.data[support.index()],
            FREE_FOOT,
            at,
            &mut self.jac,
        );
        for (k, t) in tau.iter_mut().enumerate() {
            *t -= self.jac[3 * k] * f.x + self.jac[3 * k + 2] * f.z;
        }
    }

    /// Step mode's terms into `tau`; returns the support foot's load (N) and the free hip's
    /// correction (for the support hip to take up).
    fn step(
        &mut self,
        obs: &Observation,
        m: &Measured,
        knee: f64,
        tau: &mut [f64; N_JOINTS],
        st: &mut BalanceState,
    ) -> (f64, f64) {
        let side = obs.support.index();
        let cfg = self.cfg.clone();
        let legs = &self.legs[side];
        // Landing point of the free ankle: its sole centre `step_lead` beyond ξ, away from the
        // support foot, or beside the support foot for a closing step (while ξ stays over it).
        let centre = 0.5 * (legs.soles[1][0].x + legs.soles[1][1].x);
        let away = if m.xi >= m.ankle_s.x { 1.0 } else { -1.0 };
        let (rear, front) = m.span(0, cfg.capture_margin);
        let ankle_height = m.ankle_s.z - m.floor;
        let sole_height = m.soles[1][0].z.min(m.soles[1][1].z) - m.floor;
        if sole_height > cfg.lift_clear {
            self.cleared = true;
        }
        // Falling past the support foot with the free foot already a step out and low: put it
        // down where it is (the next step, from double support, catches the rest) rather than
        // chase ξ while the body topples over the support toe.
        let toppling = away * (m.c.x - if away > 0.0 { front } else { rear }) > 0.0;
        let land_now = self.cleared
            && !self.closing
            && toppling
            && sole_height < cfg.lift_clear
            && away * (m.ankle_f.x - m.ankle_s.x) > cfg.min_step;
        let target_x = if land_now {
            m.ankle_f.x
        } else if self.closing && m.xi > rear && m.xi < front {
            m.ankle_s.x // beside the support foot
        } else {
            m.xi + away * cfg.step_lead - centre
        };
        let far = if land_now {
            0.0
        } else if self.cleared {
            ((m.centre(1).x - (target_x + centre)).abs() / cfg.land_window).min(1.0)
        } else {
            1.0 // up first
        };
        let target_z = ankle_height - cfg.land_press + far * (cfg.clearance + cfg.land_press);
        st.ankle_target = [target_x, target_z];
        self.landing = Some(target_x + centre);
        // The leg as two links from the free hip: the thigh's world pitch θ and the knee's
        // relative angle (pitch positive = foot ahead of the hip; the knee bends forward).
        let d = &self.data[side];
        let hip = d.world_pos[FREE_THIGH];
        let (l1, l2) = (legs.thigh, legs.shank);
        let r = Vector3::new(target_x - hip.x, 0.0, m.floor + target_z - hip.z);
        let dist = r.norm().clamp((l1 - l2).abs() + 0.05, 0.98 * (l1 + l2));
        let r = r.normalize() * dist;
        let beta = ((l1 * l1 + dist * dist - l2 * l2) / (2.0 * l1 * dist))
            .clamp(-1.0, 1.0)
            .acos();
        let theta = r.x.atan2(-r.z) + beta;
        let s = r - Vector3::new(l1 * theta.sin(), 0.0, -l1 * theta.cos());
        let shank = s.x.atan2(-s.z);
        let (th, sh) = (
            pitch(&d.world_rot[FREE_THIGH]),
            pitch(&d.world_rot[FREE_SHANK]),
        );
        let hip_pd = pd(
            cfg.swing_hip_kp,
            cfg.swing_hip_kd,
            theta,
            th,
            pitch_rate(&d.omega[FREE_THIGH]),
        );
        tau[FREE_HIP] += hip_pd;
        tau[FREE_KNEE] += pd(
            cfg.swing_knee_kp,
            cfg.swing_knee_kd,
            shank - theta,
            sh - th,
            obs.qd[FREE_KNEE],
        );
        tau[FREE_ANKLE] += self.free_foot_flat(side);
        tau[SUPPORT_KNEE] += pd(
            cfg.knee_kp,
            cfg.knee_kd,
            knee,
            obs.q[SUPPORT_KNEE],
            obs.qd[SUPPORT_KNEE],
        );
        // The weight leaves the free foot at `share_rate` if it was on it.
        let share = limit_share(&mut self.right_share, cfg.share_rate, obs, 0.0);
        if share > 0.0 {
            let f = Vector3::new(0.0, 0.0, share * self.mass * self.g);
            self.on_free_foot(obs.support, &m.centre(1), &f, tau);
        }
        st.free_share = share;
        ((1.0 - share) * self.mass * self.g, hip_pd)
    }

    /// Stand mode's terms into `tau`; returns the support foot's load (N) and the free hip's
    /// correction (for the support hip to take up).
    fn stand(
        &mut self,
        obs: &Observation,
        m: &Measured,
        knee: f64,
        tau: &mut [f64; N_JOINTS],
        st: &mut BalanceState,
    ) -> (f64, f64) {
        let side = obs.support.index();
        let cfg = self.cfg.clone();
        let model = self.humanoid.fixed(obs.support);
        // The spring–damper force on the body: the centre of mass to where it stands (over the
        // support foot's centre while closing), damping of the hip's vertical motion.
        let x_d = if self.closing {
            m.centre(0).x
        } else {
            self.stand_x(m)
        };
        let d = &self.data[side];
        let hip = d.world_pos[WAIST];
        let cap = cfg.force_limit;
        let f = Vector3::new(
            (cfg.com_kp * (x_d - m.c.x) - cfg.com_kd * m.v.x).clamp(-cap, cap),
            0.0,
            (-cfg.height_kd * d.vel[WAIST].z).clamp(-cap, cap),
        );
        st.force = [f.x, f.z];
        // The support knee to its flexion; the free leg follows (a second knee PD would fight
        // the first through the floor and shift the weight between the feet).
        tau[SUPPORT_KNEE] += pd(
            cfg.knee_kp,
            cfg.knee_kd,
            knee,
            obs.q[SUPPORT_KNEE],
            obs.qd[SUPPORT_KNEE],
        );
        // Damping of the free hip and knee: the two legs on the floor are a closed chain.
        let free_hip = -cfg.free_leg_kd * obs.qd[FREE_HIP];
        tau[FREE_HIP] += free_hip;
        tau[FREE_KNEE] -= cfg.free_leg_kd * obs.qd[FREE_KNEE];
        tau[FREE_ANKLE] += self.free_foot_flat(side);
        // F through the support leg, as a force at its hip (ankle and knee) ...
        model::point_jacobian(model, &self.data[side], WAIST, &hip, &mut self.jac);
        for k in [SUPPORT_ANKLE, SUPPORT_KNEE] {
            tau[k] += self.jac[3 * k] * f.x + self.jac[3 * k + 2] * f.z;
        }
        // ... and the free foot's share of the whole (weight and F) moved onto it. The centre
        // of pressure that makes F is x_z = c_x − F_x h / W_z (the zero-moment point), inside
        // the polygon. The share puts each foot's centre of pressure at its sole's centre when
        // x_z lies between them; beyond them, each foot keeps `min_share` and the free foot's
        // centre of pressure moves towards its edge.
        let w = f + Vector3::new(0.0, 0.0, self.mass * self.g);
        let mg = cfg.ankle_margin;
        let zmp = (m.c.x - f.x * (m.c.z - m.floor) / w.z.max(1.0)).clamp(m.lo + mg, m.hi - mg);
        st.zmp = zmp;
        let (sc, fc) = (m.centre(0), m.centre(1));
        let span = fc.x - sc.x;
        // Closing: the weight leaves the free foot as the centre of pressure reaches the
        // support foot (no floor under the free foot's share), not before.
        let least = if self.closing { 0.0 } else { cfg.min_share };
        let wanted = if span.abs() < 0.02 {
            0.5
        } else {
            ((zmp - sc.x) / span).clamp(least, 1.0 - cfg.min_share)
        };
        // Rate-limited, but the support foot (the law's root) never below `min_share`: just
        // after a switch the new support is the foot that has just landed.
        let share = limit_share(&mut self.right_share, cfg.share_rate, obs, wanted)
            .min(1.0 - cfg.min_share);
        st.free_share = share;
        if share > 1e-3 {
            // The free foot's centre of pressure for the sum to be at x_z with the support
            // foot's at its centre, within the free sole.
            let (f_lo, f_hi) = m.span(1, mg);
            let p = ((zmp - (1.0 - share) * sc.x) / share).clamp(f_lo, f_hi);
            let at = Vector3::new(p, fc.y, m.soles[1][0].z.min(m.soles[1][1].z));
            self.on_free_foot(obs.support, &at, &(share * w), tau);
        }
        ((1.0 - share) * w.z, free_hip)
    }
}

/// The free foot's share of the weight moved towards `wanted` at `rate` (share per second) at
/// most from the share applied last (`last`: on the right foot, and when; the first call takes
/// `wanted`): kept per physical foot, so that it carries over a support switch.
fn limit_share(last: &mut Option<(f64, f64)>, rate: f64, obs: &Observation, wanted: f64) -> f64 {
    let free_is_right = obs.support == Side::Left;
    let to_right = |x: f64| if free_is_right { x } else { 1.0 - x };
    let want_right = to_right(wanted);
    let right = match *last {
        Some((r, t)) => {
            let step = rate * (obs.t - t).max(0.0);
            r + (want_right - r).clamp(-step, step)
        }
        None => want_right,
    };
    *last = Some((right, obs.t));
    to_right(right)
}

impl Balance {
    /// `obs` seen from the free foot, for when the robot stands on it and the support foot is
    /// off the floor: the tree rooted at the free foot (the legs swap roles, the root's pitch
    /// is the free foot's world pitch from the kinematics), the support foot now the free one
    /// and in the air. Its switch count is odd, `obs`'s own even ([`Self::torque`]), so the
    /// law's step memory starts afresh both when it begins and when it ends, as at a switch.
    /// `None` if the kinematics refuse q or q̇.
    fn seen_from_free_foot(&mut self, obs: &Observation) -> Option<Observation> {
        let model = self.humanoid.fixed(obs.support);
        let d = &mut self.data[obs.support.index()];
        model::forward_kinematics(model, d, &obs.q).ok()?;
        model::world_velocities(model, d, &obs.qd).ok()?;
        let (mut q, mut qd) = (obs.q, obs.qd);
        common::joints::swap_leg_roles(&mut q);
        common::joints::swap_leg_roles(&mut qd);
        q[SUPPORT_PIVOT] = pitch(&d.world_rot[FREE_FOOT]);
        qd[SUPPORT_PIVOT] = pitch_rate(&d.omega[FREE_FOOT]);
        Some(Observation {
            support: obs.support.other(),
            switches: 2 * obs.switches + 1,
            q,
            qd,
            free_foot: obs.support_foot,
            support_foot: obs.free_foot,
            ..*obs
        })
    }
}

impl ControlLaw for Balance {
    /// The torques for `obs`. The law stands on the support foot, the root of the plant's
    /// tree — unless that foot is off the floor while the free foot stands on it (flat, or
    /// pivoting on its heel or toe, not sliding): a foot that lands toe first, steeply, can
    /// take the support and bounce off the floor again while the other foot carries the
    /// robot. The law then stands on the free foot ([`Self::seen_from_free_foot`]): its ankle holds
    /// the robot and the foot in the air is stepped down, instead of an ankle in the air
    /// pushing against nothing (the robot then sank into a split it never left). Torques are
    /// returned in the plant's roles either way.
    fn torque(&mut self, obs: &Observation) -> [f64; N_JOINTS] {
        let on_free_foot = obs.support_foot == ContactPhase::Swing
            && matches!(
                obs.free_foot,
                ContactPhase::Flat | ContactPhase::Heel | ContactPhase::Toe
            );
        let tau = if on_free_foot {
            self.seen_from_free_foot(obs)
                .and_then(|o| self.compute(&o))
                .map(|mut tau| {
                    common::joints::swap_leg_roles(&mut tau);
                    tau[SUPPORT_PIVOT] = 0.0;
                    tau
                })
        } else {
            self.compute(&Observation {
                switches: 2 * obs.switches,
                ..*obs
            })
        };
        // Not finite q or q̇ (a broken sensor): no torque rather than a wrong one.
        tau.unwrap_or([0.0; N_JOINTS])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim::{Plant, PlantConfig};

    /// The observation of `plant` (no ψ), the support foot's phase `support_foot`.
    fn observe(plant: &Plant, support_foot: ContactPhase) -> Observation {
        let s = &plant.state;
        Observation {
            t: s.t,
            t_switch: s.t_switch,
            support: s.support,
            switches: s.switches,
            q: s.joints(),
            qd: s.joint_rates(),
            free_foot: ContactPhase::Flat,
            support_foot,
            psi: None,
            psi_captured: f64::NAN,
        }
    }

    #[test]
    fn seen_from_the_free_foot_the_joints_are_the_plants_own_after_a_switch() {
        let humanoid = Humanoid::default_model().expect("model");
        let cfg = PlantConfig {
            initial_speed: 0.3,
            ..PlantConfig::default()
        };
        let mut plant = Plant::new(humanoid.clone(), cfg).expect("plant");
        for _ in 0..80 {
            plant.step(&[0.0; N_JOINTS]).expect("step"); // moving, legs apart
        }
        let obs = observe(&plant, ContactPhase::Swing);
        let mut law = Balance::with_defaults(humanoid);
        let seen = law.seen_from_free_foot(&obs).expect("kinematics");
        // The plant's own re-rooting (every link keeps its world pose and velocity).
        let mut rerooted = plant.clone();
        rerooted.switch_support().expect("switch");
        assert_eq!(seen.support, rerooted.state.support);
        let (q, qd) = (rerooted.state.joints(), rerooted.state.joint_rates());
        for k in 0..N_JOINTS {
            assert!(
                (seen.q[k] - q[k]).abs() < 1e-9,
                "q{}: {} vs {}",
                k + 1,
                seen.q[k],
                q[k]
            );
            assert!(
                (seen.qd[k] - qd[k]).abs() < 1e-6,
                "q̇{}: {} vs {}",
                k + 1,
                seen.qd[k],
                qd[k]
            );
        }
        assert_eq!(seen.free_foot, ContactPhase::Swing);
        assert_ne!(
            seen.switches,
            2 * obs.switches,
            "the step memory starts afresh"
        );
    }

    #[test]
    fn the_foot_the_law_stands_on_follows_the_support_foots_contact() {
        let humanoid = Humanoid::default_model().expect("model");
        let plant = Plant::new(humanoid.clone(), PlantConfig::default()).expect("plant");
        let on_floor = observe(&plant, ContactPhase::Flat);
        let in_air = observe(&plant, ContactPhase::Swing);
        let mut a = Balance::with_defaults(humanoid.clone());
        let mut b = Balance::with_defaults(humanoid);
        let (ta, tb) = (a.torque(&on_floor), b.torque(&in_air));
        assert_eq!(ta[SUPPORT_PIVOT], 0.0);
        assert_eq!(tb[SUPPORT_PIVOT], 0.0);
        // Standing on the other foot: the ankle on the floor (now the free one, joint 7)
        // holds the robot; the support ankle (joint 2) is the foot in the air's.
        assert_ne!(ta, tb);
        assert!(ta.iter().chain(&tb).all(|v| v.is_finite()));
    }
}
