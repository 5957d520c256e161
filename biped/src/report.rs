//! `report.json`: the paper's Section 5 quantities of one run.

use serde::Serialize;

use crate::runner::{Outcome, Series};

/// Ranges of a joint over the steady phase (the paper's δq, δq̇), read two ways.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Range {
    /// Peak-to-peak angle over the whole steady phase (max − min), rad.
    pub dq: f64,
    /// Peak-to-peak rate over the whole steady phase, rad/s.
    pub dqd: f64,
    /// Per cycle: the median over the steady phase's two-step cycles (switch k to switch
    /// k + 2, the period of Eq. (9)'s alternating τw8) of each cycle's peak-to-peak angle, rad;
    /// `None` without a whole cycle.
    pub dq_cycle: Option<f64>,
    /// The same for the rate, rad/s.
    pub dqd_cycle: Option<f64>,
    /// Whole two-step cycles in the steady phase.
    pub cycles: usize,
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
    /// Mean time between support switches over the steady phase, s (`None` without two
    /// switches there).
    pub step_period_s: Option<f64>,
    /// Mean step length over the steady phase's switches, m.
    pub step_length_mean_m: Option<f64>,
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
    /// Where ψ came from: `vision` (the camera) or `truth` (the motion capture); empty for an
    /// in-process run's report of the config's source.
    pub psi_source: String,
    /// Camera frames the plant published (three-process runs with the camera).
    pub camera_frames: Option<u64>,
    /// Real time: wall time minus simulated time at the end of the run, s.
    pub drift_s: Option<f64>,
    /// How the controller used ψ: fresh, held and dropped (fallback) periods.
    pub psi_use: Option<laws::PsiStats>,
    /// With the camera, or true ψ at a frame rate: error of the ψ the controller used
    /// (carried forward, blended, held) against the truth, per control period.
    pub psi_used_errors: Option<vision::PsiErrorStats>,
    /// Where the run's wall time went: in-process, physics, controller, the ψ source (render
    /// and estimate), logging and the other probes; three processes, the plant's loop
    /// (physics, its peers, logging, the other probes; the plant's `summary.json`).
    pub budget: measure::budget::Budget,
}

/// Peak-to-peak (max − min) of the angle and the rate over the samples with `lo <= t < hi`.
fn peak_to_peak(s: &Series, lo: f64, hi: f64) -> Option<(f64, f64)> {
    let ((qlo, qhi), (vlo, vhi)) = crate::runner::bounds(s.portrait(lo, hi))?;
    Some((qhi - qlo, vhi - vlo))
}

/// The two-step cycles of the steady phase, as (start, end) times: from the first switch at or
/// after `from`, switch k to switch k + 2.
pub fn cycles(switch_times: &[f64], from: f64) -> Vec<(f64, f64)> {
    let steady: Vec<f64> = switch_times
        .iter()
        .copied()
        .filter(|t| *t >= from)
        .collect();
    steady.windows(3).step_by(2).map(|w| (w[0], w[2])).collect()
}

/// The ranges of `s` over the steady phase from `from`: the whole phase and per cycle.
pub fn range(s: &Series, from: f64, switch_times: &[f64]) -> Option<Range> {
    let (dq, dqd) = peak_to_peak(s, from, f64::INFINITY)?;
    let cyc = cycles(switch_times, from);
    let (a, b): (Vec<f64>, Vec<f64>) = cyc
        .iter()
        .filter_map(|(lo, hi)| peak_to_peak(s, *lo, *hi))
        .unzip();
    let median = |v: Vec<f64>| Some(measure::bench::median(v)).filter(|m| !m.is_nan());
    Some(Range {
        dq,
        dqd,
        dq_cycle: median(a),
        dqd_cycle: median(b),
        cycles: cyc.len(),
    })
}

/// Mean gap between consecutive switch times at or after `from`, s.
pub fn mean_period(switch_times: &[f64], from: f64) -> Option<f64> {
    let steady: Vec<f64> = switch_times
        .iter()
        .copied()
        .filter(|t| *t >= from)
        .collect();
    (steady.len() >= 2).then(|| (steady[steady.len() - 1] - steady[0]) / (steady.len() - 1) as f64)
}

/// The step lengths of the switches at or after `from`, in order, m.
pub fn steady_step_lengths(switch_times: &[f64], step_lengths: &[f64], from: f64) -> Vec<f64> {
    switch_times
        .iter()
        .zip(step_lengths)
        .filter(|(t, _)| **t >= from)
        .map(|(_, l)| *l)
        .collect()
}

/// Mean step length of the switches at or after `from`, m.
pub fn mean_step_length(switch_times: &[f64], step_lengths: &[f64], from: f64) -> Option<f64> {
    let l = steady_step_lengths(switch_times, step_lengths, from);
    (!l.is_empty()).then(|| l.iter().sum::<f64>() / l.len() as f64)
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
            waist: range(&o.waist, from, &o.switch_times),
            shoulder_right: range(&o.shoulder_right, from, &o.switch_times),
            shoulder_left: range(&o.shoulder_left, from, &o.switch_times),
            step_period_s: mean_period(&o.switch_times, from),
            step_length_mean_m: mean_step_length(&o.switch_times, &o.step_lengths, from),
            step_lengths: o.step_lengths.clone(),
            switch_times: o.switch_times.clone(),
            clamped_torques: o.clamped,
            max_penetration_m: o.max_penetration,
            psi_errors: o.psi_errors.clone(),
            psi_source: String::new(),
            camera_frames: None,
            drift_s: None,
            psi_use: o.psi_use,
            psi_used_errors: o.psi_used_errors.clone(),
            budget: o.budget.clone(),
        }
    }
}
