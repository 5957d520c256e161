//! The `[plant]` section of the run configuration, validated into clear messages.

use common::config::BadValue;
use common::{Side, N_JOINTS};
use serde::{Deserialize, Serialize};

/// How a lockstep plant paces itself while its fallback holds the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FallbackPace {
    /// One period per period of wall time: a controller restarted by hand finds the robot
    /// where the wall clock says.
    Realtime,
    /// As fast as the plant can: long gaps studied in little wall time.
    Free,
}

/// A horizontal or vertical push on a link, for robustness experiments.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Push {
    /// Link name (e.g. `upper_body`).
    pub link: String,
    /// Start time, s.
    pub start: f64,
    /// Duration, s.
    pub duration: f64,
    /// Force in the world frame, N, applied at the link's centre of mass.
    pub force: [f64; 3],
}

/// The plant's configuration (the `[plant]` section of the run config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantConfig {
    /// Integration step = control period, s.
    pub dt: f64,
    /// Coulomb friction coefficient μ between sole and floor (the paper gives none).
    pub friction: f64,
    /// Projected Gauss–Seidel sweeps per step.
    pub solver_iterations: usize,
    /// Fraction of a penetration removed per step (Baumgarte-style), 0..1.
    pub stabilization: f64,
    /// Sole points closer to the floor than this (m) enter the contact solve (speculatively).
    pub contact_margin: f64,
    /// A touching sole point sliding faster than this (m/s) is slipping.
    pub slip_speed: f64,
    /// The contacting foot must carry at least this normal force (N) to become the support.
    pub switch_min_force: f64,
    /// The free foot counts as having left the floor (which arms the next switch) once its
    /// lowest sole point is this high, m.
    pub lift_height: f64,
    /// A fall: the head reference point below this height, m.
    pub fall_head_height: f64,
    /// Which foot supports at t = 0.
    pub initial_support: Side,
    /// Joint angles q1..q17 at t = 0, rad; the base is placed so the support sole is flat on the floor.
    pub initial_q: [f64; N_JOINTS],
    /// Forward speed of the whole body at t = 0, m/s.
    pub initial_speed: f64,
    /// Scale of the trunk (upper body) mass, for robustness experiments (1 = Table 1).
    pub trunk_mass_scale: f64,
    /// Pushes applied during the run.
    pub pushes: Vec<Push>,
    /// Plant process, real time: wall-clock silence of the controller (s) after which the
    /// plant applies its fallback.
    pub fallback_after: f64,
    /// Plant process, lockstep: how long (s, wall clock) the plant waits for the torque
    /// answering a state before the fallback takes over. Longer than `fallback_after`: a
    /// lockstep controller may itself wait for ψ (`controller run --psi-wait-ms`), and a
    /// fallback period would make the run depend on timing.
    pub lockstep_patience: f64,
    /// Plant process, lockstep: how the plant paces itself while the fallback holds the
    /// robot (no controller to wait for).
    pub fallback_pace: FallbackPace,
    /// Plant process, real time: the longest stall (s) made up by a burst of steps; a longer
    /// one re-anchors the schedule (an overrun, counted and reported).
    pub max_catch_up: f64,
    /// Plant process: the bumpless handover ramp (s) when the fallback takes over from a
    /// controller and when a controller takes back from the fallback (`laws::Handover`: the
    /// torque applied is continuous, the offset fades to zero over this time; 0 switches at
    /// once).
    pub fallback_ramp: f64,
    /// Plant process: the longest the fallback's balance law keeps the robot from a
    /// controller that answers while it is still settling, s of simulated time from the
    /// takeover; then the controller takes the robot back anyway (counted,
    /// `settle_limit_handbacks` in `summary.json`). `inf`: only once the law is at rest.
    pub settle_limit: f64,
    /// The fallback's balance law (`[plant.fallback]`, [`laws::BalanceConfig`]): the gains it
    /// lands a free foot, settles and stands with.
    pub fallback: laws::BalanceConfig,
}

impl Default for PlantConfig {
    fn default() -> Self {
        // Standing with slightly bent knees, both feet flat side by side (q5..q7 mirror q4..q2).
        let mut q = [0.0; N_JOINTS];
        q[1] = -0.1;
        q[2] = 0.2;
        q[3] = -0.1;
        q[4] = 0.1;
        q[5] = -0.2;
        q[6] = 0.1;
        Self {
            dt: common::config::DEFAULT_DT,
            friction: 0.8,
            solver_iterations: 40,
            stabilization: 0.2,
            contact_margin: 0.01,
            slip_speed: 0.01,
            switch_min_force: 50.0,
            lift_height: 0.005,
            fall_head_height: 1.0,
            initial_support: Side::Right,
            initial_q: q,
            initial_speed: 0.0,
            trunk_mass_scale: 1.0,
            pushes: Vec::new(),
            fallback_after: 0.05,
            lockstep_patience: 1.0,
            fallback_pace: FallbackPace::Realtime,
            max_catch_up: 0.05,
            fallback_ramp: 0.1,
            settle_limit: 5.0,
            fallback: laws::BalanceConfig::default(),
        }
    }
}

impl PlantConfig {
    /// Check every value; the first bad one is named.
    pub fn validate(&self) -> Result<(), BadValue> {
        let bad = |key: &str, value: f64, expected: &str| {
            Err(BadValue {
                key: format!("plant.{key}"),
                value: value.to_string(),
                expected: expected.into(),
            })
        };
        let pos = [
            ("dt", self.dt),
            ("friction", self.friction),
            ("contact_margin", self.contact_margin),
            ("slip_speed", self.slip_speed),
            ("lift_height", self.lift_height),
            ("fall_head_height", self.fall_head_height),
            ("trunk_mass_scale", self.trunk_mass_scale),
            ("fallback_after", self.fallback_after),
            ("lockstep_patience", self.lockstep_patience),
            ("max_catch_up", self.max_catch_up),
        ];
        for (k, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return bad(k, v, "must be a finite number > 0");
            }
        }
        if self.dt > 0.01 {
            return bad("dt", self.dt, "must be at most 0.01 s");
        }
        if !(0.0..=1.0).contains(&self.stabilization) {
            return bad("stabilization", self.stabilization, "must be within 0..1");
        }
        if !(self.switch_min_force.is_finite() && self.switch_min_force >= 0.0) {
            return bad(
                "switch_min_force",
                self.switch_min_force,
                "must be a finite number >= 0",
            );
        }
        if !self.initial_speed.is_finite() {
            return bad("initial_speed", self.initial_speed, "must be finite");
        }
        if !(self.fallback_ramp.is_finite() && self.fallback_ramp >= 0.0) {
            return bad(
                "fallback_ramp",
                self.fallback_ramp,
                "must be a finite duration >= 0 s",
            );
        }
        if self.settle_limit.is_nan() || self.settle_limit <= 0.0 {
            return bad(
                "settle_limit",
                self.settle_limit,
                "must be a duration > 0 s (inf: no limit)",
            );
        }
        if self.solver_iterations == 0 {
            return bad("solver_iterations", 0.0, "must be at least 1");
        }
        if let Some((i, v)) = self
            .initial_q
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite())
        {
            return bad(&format!("initial_q[{i}]"), *v, "must be finite");
        }
        self.fallback.validate().map_err(|e| BadValue {
            key: format!("plant.fallback.{}", e.key.trim_start_matches("balance.")),
            ..e
        })?;
        for (i, p) in self.pushes.iter().enumerate() {
            if !(p.start.is_finite()
                && p.duration.is_finite()
                && p.duration >= 0.0
                && p.force.iter().all(|f| f.is_finite()))
            {
                return bad(
                    &format!("pushes[{i}]"),
                    p.start,
                    "start, duration >= 0 and force must be finite",
                );
            }
        }
        Ok(())
    }
}
