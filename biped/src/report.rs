//! `report.json`: the paper's Section 5 quantities of one run.

use serde::Serialize;

use crate::runner::{Outcome, Series};

/// Peak-to-peak ranges of a joint over the steady phase (the paper's δq, δq̇).
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Range {
    /// Peak-to-peak angle, rad.
    pub dq: f64,
    /// Peak-to-peak rate, rad/s.
    pub dqd: f64,
}

/// The report of one run.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Config name.
    pub config: String,
    /// D of Eq. (9), N·m.
    pub d: f64,
    /// Forward steps walked.
    pub steps: u32,
    /// Support switches (including any that did not land ahead).
    pub switches: u32,
    /// Whether the robot fell (or the simulation stopped on an error).
    pub fell: bool,
    /// How it fell or why the run stopped early, if it did.
    pub fall_reason: Option<String>,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time of the simulation loop, s.
    pub wall_time_s: f64,
    /// Simulated seconds per wall-clock second.
    pub speed_x_real_time: f64,
    /// Start of the steady phase used for the ranges, s.
    pub steady_from_s: f64,
    /// Joint 8 (waist twist).
    pub waist: Option<Range>,
    /// Joint 11.
    pub shoulder_right: Option<Range>,
    /// Joint 14.
    pub shoulder_left: Option<Range>,
    /// Step length of every support switch, m.
    pub step_lengths: Vec<f64>,
    /// Times of the support switches, s.
    pub switch_times: Vec<f64>,
    /// Torques clamped at a joint's limit.
    pub clamped_torques: u64,
    /// Largest sole penetration seen, m.
    pub max_penetration_m: f64,
    /// Errors of ψ from the camera against the truth (absent with the truth source).
    pub psi_errors: Option<vision::PsiErrorStats>,
    /// How the controller used ψ: fresh, held and dropped (fallback) periods.
    pub psi_use: Option<controller::PsiStats>,
    /// With the camera, or true ψ at a frame rate: error of the ψ the controller used
    /// (carried forward, blended, held) against the truth, per control period.
    pub psi_used_errors: Option<vision::PsiErrorStats>,
}

fn range(s: &Series, from: f64) -> Option<Range> {
    let mut it =
        s.t.iter()
            .zip(s.q.iter().zip(&s.qd))
            .filter(|(t, _)| **t >= from)
            .peekable();
    it.peek()?;
    let (mut qlo, mut qhi, mut vlo, mut vhi) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (_, (q, v)) in it {
        qlo = qlo.min(*q);
        qhi = qhi.max(*q);
        vlo = vlo.min(*v);
        vhi = vhi.max(*v);
    }
    Some(Range {
        dq: qhi - qlo,
        dqd: vhi - vlo,
    })
}

/// Start of the steady phase: after `after` switches if the run got there, else the second half.
pub fn steady_start(o: &Outcome, after: u32) -> f64 {
    match o.switch_times.get(after as usize) {
        Some(&t) if after > 0 => t,
        _ if after == 0 => 0.0,
        _ => o.sim_time * 0.5,
    }
}

impl Report {
    /// Build from an outcome.
    pub fn new(config: &str, d: f64, o: &Outcome, steady_after: u32) -> Self {
        let from = steady_start(o, steady_after);
        let fall_reason = o.fall.clone().or_else(|| o.error.clone());
        Report {
            config: config.to_string(),
            d,
            steps: o.steps,
            switches: o.switches,
            fell: fall_reason.is_some(),
            fall_reason,
            sim_time_s: o.sim_time,
            wall_time_s: o.wall_time,
            speed_x_real_time: if o.wall_time > 0.0 {
                o.sim_time / o.wall_time
            } else {
                0.0
            },
            steady_from_s: from,
            waist: range(&o.waist, from),
            shoulder_right: range(&o.shoulder_right, from),
            shoulder_left: range(&o.shoulder_left, from),
            step_lengths: o.step_lengths.clone(),
            switch_times: o.switch_times.clone(),
            clamped_torques: o.clamped,
            max_penetration_m: o.max_penetration,
            psi_errors: o.psi_errors.clone(),
            psi_use: o.psi_use,
            psi_used_errors: o.psi_used_errors.clone(),
        }
    }
}
