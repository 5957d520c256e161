//! The paper's Section 5 beside ours (`biped section5`): the twist and arm swing ranges δq,
//! δq̇ of Figs. 4–6 at D = 25 and 50, their growth with D, the step period, and the step
//! lengths of Fig. 7 over several runs per D.
//!
//! The paper prints twelve values: δq and δq̇ of the waist twist (joint 8) and of the right
//! (11) and left (14) shoulder, at D = 25 and 50 N·m, "after the 11-th step". Ours come from
//! [`Report`]'s ranges over the steady phase, read two ways: peak-to-peak over the whole
//! phase (max − min) and the median over its two-step cycles. The paper gives no step
//! period; the ratio δq̇/δq of a sinusoid is its angular frequency, and its ratios (4.25, 3.99,
//! 4.14 at D = 25; 4.38, 4.10, 3.91 at D = 50) mean a two-step cycle of about 1.5 s, a step of
//! about [`PAPER_STEP_PERIOD`]. Fig. 7 says only that the steps are longer at D = 25 than at
//! D = 50; we compare the mean step length at the two D by the 95 % interval of their
//! difference ([`StepLengthDiff`]): over independent runs per D (with ψ from the camera, each
//! run with its own seed (`camera.seed` = `estimator.seed`): its own sensor noise and estimator randomness), or, with a
//! single run per D, over batches of consecutive steps of each run.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Serialize;

use crate::body::Body;
use crate::config::RunConfig;
use crate::report::{Range, Report};
use crate::runner::{Outcome, Runner, Series};
use crate::svg;

/// The three joints of Figs. 4–6: name, file stem, paper figure.
pub const JOINTS: [(&str, &str, &str); 3] = [
    ("waist twist q8", "phase_waist", "Fig. 4"),
    ("right shoulder q11", "phase_shoulder_right", "Fig. 5"),
    ("left shoulder q14", "phase_shoulder_left", "Fig. 6"),
];

/// The paper's Section 5 values: per joint of [`JOINTS`], (δq rad, δq̇ rad/s) at D = 25 and
/// at D = 50.
pub const PAPER: [[(f64, f64); 2]; 3] = [
    [(0.48, 2.04), (0.96, 4.20)],
    [(0.72, 2.87), (1.62, 6.65)],
    [(0.70, 2.90), (1.62, 6.34)],
];

/// The D values of Section 5, N·m.
pub const PAPER_D: [f64; 2] = [25.0, 50.0];

/// The step period the paper's ratios δq̇/δq imply, s (a two-step cycle at ≈ 4.25 rad/s).
pub const PAPER_STEP_PERIOD: f64 = 0.74;

/// How close each value must come to the paper's (relative).
pub const TOLERANCE: f64 = 0.25;

/// How close the step period must come to [`PAPER_STEP_PERIOD`] (relative).
pub const PERIOD_TOLERANCE: f64 = 0.15;

/// Within this of its limit (rad), q8 counts as at its joint limit.
pub const LIMIT_MARGIN: f64 = 0.01;

/// One walk of the set.
#[derive(Debug, Clone, Serialize)]
pub struct Walk {
    /// Initial forward speed, m/s (what differs between the runs of one D with true ψ).
    pub initial_speed: f64,
    /// The seed (`camera.seed` = `estimator.seed`) of the run (what differs between the runs of one D with the camera).
    pub seed: u64,
    /// The report of the run.
    pub report: Report,
    /// Largest |q8| over the whole run, rad.
    pub q8_max_abs: f64,
}

impl Walk {
    /// The walk of `cfg` that gave `outcome` and `report`.
    pub fn new(cfg: &RunConfig, report: Report, outcome: &Outcome) -> Self {
        Self {
            initial_speed: cfg.plant.initial_speed,
            seed: cfg.estimator.seed,
            q8_max_abs: max_abs(&outcome.waist),
            report,
        }
    }
}

/// The waist twist's joint limit, rad (the walk must stay off it).
pub fn twist_limit() -> Result<f64> {
    Ok(model::Humanoid::default_model()?
        .fixed(common::Side::Right)
        .joints[common::joints::WAIST_TWIST]
        .upper)
}

/// All walks at one D.
#[derive(Debug, Clone, Serialize)]
pub struct DSet {
    /// D, N·m.
    pub d: f64,
    /// The walks; the first is the configuration's own (nominal) run.
    pub walks: Vec<Walk>,
    /// Mean over the walks of each walk's mean steady-phase step length, m.
    pub step_length_mean: f64,
}

/// Consecutive steady-phase steps averaged into one sample when a D has a single run.
pub const BATCH_STEPS: usize = 10;

/// The mean step length at D = 25 against D = 50 (Fig. 7): the difference of the means with
/// its 95 % interval (Welch's t, unequal variances), from the samples of each D.
#[derive(Debug, Clone, Serialize)]
pub struct StepLengthDiff {
    /// What one sample is: `runs` (each run's steady-phase mean step, one per run) or
    /// `batches of 10 steps` (a single run per D: the means of consecutive batches of
    /// [`BATCH_STEPS`] steady-phase steps; successive batches of one walk are not fully
    /// independent, so the interval is narrower than a between-runs one).
    pub samples_are: String,
    /// The samples at D = 25 and at D = 50, m.
    pub samples: [Vec<f64>; 2],
    /// Their means, m.
    pub mean: [f64; 2],
    /// Mean at D = 25 minus mean at D = 50, m.
    pub diff: f64,
    /// 95 % interval of `diff`, m (NaN with fewer than 2 samples at either D).
    pub ci95: (f64, f64),
    /// `diff` relative to the mean step of both D.
    pub relative: f64,
}

impl StepLengthDiff {
    /// From the two sets (D = 25 first): between runs if both have several, else batches.
    pub fn new(a: &DSet, b: &DSet) -> Self {
        let by_runs = a.walks.len() >= 2 && b.walks.len() >= 2;
        let samples: [Vec<f64>; 2] = [a, b].map(|set| -> Vec<f64> {
            if by_runs {
                set.walks
                    .iter()
                    .filter_map(|w| w.report.step_length_mean_m)
                    .collect()
            } else {
                let r = &set.walks[0].report;
                crate::report::steady_step_lengths(
                    &r.switch_times,
                    &r.step_lengths,
                    r.steady_from_s,
                )
                .chunks_exact(BATCH_STEPS)
                .map(|c| c.iter().sum::<f64>() / c.len() as f64)
                .collect()
            }
        });
        let stats = [&samples[0], &samples[1]].map(|v| mean_var(v));
        let diff = stats[0].0 - stats[1].0;
        let ci95 = welch_ci95(stats[0], stats[1]);
        Self {
            samples_are: if by_runs {
                "runs".into()
            } else {
                format!("batches of {BATCH_STEPS} steps")
            },
            mean: [stats[0].0, stats[1].0],
            diff,
            ci95,
            relative: diff / (0.5 * (stats[0].0 + stats[1].0)),
            samples,
        }
    }

    /// Whether the interval lies wholly above zero: steps longer at D = 25.
    pub fn longer_at_25(&self) -> bool {
        self.ci95.0 > 0.0
    }

    /// One line: the means, the difference, its interval and what the interval says.
    pub fn line(&self) -> String {
        let verdict = if self.longer_at_25() {
            "longer at D = 25"
        } else if self.ci95.1 < 0.0 {
            "longer at D = 50"
        } else {
            "no difference beyond the noise"
        };
        format!(
            "{:.4} m at D = 25, {:.4} m at D = 50 ({} and {} {}): difference {:+.2} mm, 95 % interval [{:+.2}, {:+.2}] mm, {:+.2} % of a step: {verdict}",
            self.mean[0],
            self.mean[1],
            self.samples[0].len(),
            self.samples[1].len(),
            self.samples_are,
            1e3 * self.diff,
            1e3 * self.ci95.0,
            1e3 * self.ci95.1,
            100.0 * self.relative
        )
    }
}

/// Mean, sample variance and count of `v` (NaN variance with fewer than 2).
fn mean_var(v: &[f64]) -> (f64, f64, usize) {
    let n = v.len();
    let m = v.iter().sum::<f64>() / n as f64;
    let var = if n >= 2 {
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64
    } else {
        f64::NAN
    };
    (m, var, n)
}

/// The 95 % interval of the difference of two means (mean, variance, count each), Welch's
/// t with the Welch–Satterthwaite degrees of freedom.
fn welch_ci95(a: (f64, f64, usize), b: (f64, f64, usize)) -> (f64, f64) {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    let (va, vb) = (a.1 / a.2 as f64, b.1 / b.2 as f64);
    let se = (va + vb).sqrt();
    let df =
        (va + vb).powi(2) / (va.powi(2) / (a.2 as f64 - 1.0) + vb.powi(2) / (b.2 as f64 - 1.0));
    let diff = a.0 - b.0;
    if se == 0.0 {
        return (diff, diff);
    }
    match StudentsT::new(0.0, 1.0, df) {
        Ok(t) => {
            let h = t.inverse_cdf(0.975) * se;
            (diff - h, diff + h)
        }
        Err(_) => (f64::NAN, f64::NAN),
    }
}

/// Initial-speed offset of run `i` (m/s): 0, −s, +s, −2s, +2s, …
pub fn speed_offset(i: usize, step: f64) -> f64 {
    let k = i.div_ceil(2) as f64;
    if i % 2 == 1 {
        -k * step
    } else {
        k * step
    }
}

fn max_abs(s: &Series) -> f64 {
    s.q.iter().fold(0.0, |a, q| a.max(q.abs()))
}

/// Run `cfg` on `body` at D = `d`, `runs` times, on up to `threads` threads, counting each
/// finished run on `progress`. With ψ from the camera the runs differ by the seed (`camera.seed` = `estimator.seed`) (the
/// config's, then +1, +2, …: each run its own sensor noise and estimator randomness, so the
/// runs are independent samples); with true ψ, which has no randomness, by the initial speed
/// (offsets of `speed_step`, [`speed_offset`]; such runs settle on one cycle). Returns the set
/// and the nominal run's outcome (for pictures).
pub fn run_d(
    cfg: &RunConfig,
    body: &Body,
    d: f64,
    runs: usize,
    speed_step: f64,
    threads: usize,
    progress: &indicatif::ProgressBar,
) -> Result<(DSet, Outcome)> {
    let runs = runs.max(1);
    let configs: Vec<RunConfig> = (0..runs)
        .map(|i| {
            let mut c = cfg.clone();
            c.controller.vla.d = d;
            if c.camera.source == vision::Source::Vision {
                c.set_seed(c.estimator.seed.wrapping_add(i as u64));
            } else {
                c.plant.initial_speed += speed_offset(i, speed_step);
            }
            c
        })
        .collect();
    for c in &configs {
        c.validate()?;
    }
    let results = super::try_parallel_map(&configs, threads, |c| -> Result<(Walk, Outcome)> {
        let o = Runner::with_humanoid(c, body.humanoid()?)?.run(None, |_, _| {})?;
        progress.inc(1);
        let report = Report::new(&c.name, d, &o, c.run.steady_after_switches);
        Ok((Walk::new(c, report, &o), o))
    })?;
    let mut walks = Vec::new();
    let mut nominal = None;
    for (w, o) in results {
        walks.push(w);
        nominal.get_or_insert(o);
    }
    Ok((DSet::new(d, walks), nominal.context("no run")?))
}

impl DSet {
    /// The set of `walks` at D = `d` (the first is the nominal run).
    pub fn new(d: f64, walks: Vec<Walk>) -> Self {
        let means: Vec<f64> = walks
            .iter()
            .filter_map(|w| w.report.step_length_mean_m)
            .collect();
        Self {
            d,
            step_length_mean: mean_var(&means).0,
            walks,
        }
    }
}

/// The ranges of joint `j` (index into [`JOINTS`]) in a report.
pub fn joint_range(r: &Report, j: usize) -> Option<Range> {
    [r.waist, r.shoulder_right, r.shoulder_left][j]
}

/// The reading of a range: `false` peak-to-peak over the steady phase, `true` per cycle.
fn value(r: &Range, rate: bool, per_cycle: bool) -> f64 {
    match (rate, per_cycle) {
        (false, false) => r.dq,
        (true, false) => r.dqd,
        (false, true) => r.dq_cycle.unwrap_or(f64::NAN),
        (true, true) => r.dqd_cycle.unwrap_or(f64::NAN),
    }
}

/// Relative error of `ours` against `paper`.
pub fn rel(ours: f64, paper: f64) -> f64 {
    (ours - paper) / paper
}

/// Whether a relative error is beyond `tol` (a missing value, NaN, always is).
fn beyond(e: f64, tol: f64) -> bool {
    e.is_nan() || e.abs() > tol
}

/// One target and whether it held.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// What is checked.
    pub what: String,
    /// The measured figure.
    pub measured: String,
    /// Whether it held.
    pub ok: bool,
}

/// The comparison of one source (true ψ or the camera).
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// `truth` or `vision`.
    pub source: String,
    /// Config name.
    pub config: String,
    /// The walks at D = 25 and 50.
    pub sets: Vec<DSet>,
    /// The targets.
    pub checks: Vec<Check>,
    /// The step lengths at D = 25 against D = 50 (with both D).
    pub step_lengths: Option<StepLengthDiff>,
}

fn pct(x: f64) -> String {
    if x.is_finite() {
        format!("{:+.0} %", 100.0 * x)
    } else {
        "—".into()
    }
}

fn f2(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.2}")
    } else {
        "—".into()
    }
}

impl Comparison {
    /// The Section 5 targets (docs/section5.md) on `sets` (D = 25 first, D = 50 second).
    pub fn new(source: &str, config: &str, sets: Vec<DSet>, limit: f64, steps: u32) -> Self {
        let mut checks = Vec::new();
        let mut step_lengths = None;
        if sets.len() == 2 {
            let nominal = [&sets[0].walks[0].report, &sets[1].walks[0].report];
            for per_cycle in [false, true] {
                let reading = if per_cycle {
                    "per cycle"
                } else {
                    "peak-to-peak"
                };
                let mut worst: (f64, String) = (0.0, String::new());
                let mut ok = true;
                let mut growth_ok = true;
                let mut growth_worst: (f64, String) = (0.0, String::new());
                for (j, (name, _, _)) in JOINTS.iter().enumerate() {
                    for rate in [false, true] {
                        let q = if rate { "δq̇" } else { "δq" };
                        let mut ours = [f64::NAN; 2];
                        for k in 0..2 {
                            let p = if rate { PAPER[j][k].1 } else { PAPER[j][k].0 };
                            ours[k] = joint_range(nominal[k], j)
                                .map_or(f64::NAN, |r| value(&r, rate, per_cycle));
                            let e = rel(ours[k], p);
                            if beyond(e, TOLERANCE) {
                                ok = false;
                            }
                            if beyond(e, worst.0) {
                                worst = (
                                    e.abs(),
                                    format!("{q} {name} at D = {}: {}", PAPER_D[k], pct(e)),
                                );
                            }
                        }
                        let pg = if rate {
                            PAPER[j][1].1 / PAPER[j][0].1
                        } else {
                            PAPER[j][1].0 / PAPER[j][0].0
                        };
                        let g = rel(ours[1] / ours[0], pg);
                        if beyond(g, TOLERANCE) {
                            growth_ok = false;
                        }
                        if beyond(g, growth_worst.0) {
                            growth_worst = (
                                g.abs(),
                                format!("{q} {name}: ×{:.2} against ×{pg:.2}", ours[1] / ours[0]),
                            );
                        }
                    }
                }
                checks.push(Check {
                    what: format!(
                        "all 12 values within {:.0} % of the paper's, {reading}",
                        100.0 * TOLERANCE
                    ),
                    measured: format!("worst {}", worst.1),
                    ok,
                });
                checks.push(Check {
                    what: format!(
                        "growth D = 25 → 50 within {:.0} % of the paper's, {reading}",
                        100.0 * TOLERANCE
                    ),
                    measured: format!("worst {}", growth_worst.1),
                    ok: growth_ok,
                });
            }
            let q8 = sets
                .iter()
                .flat_map(|s| s.walks.iter())
                .map(|w| w.q8_max_abs)
                .fold(0.0, f64::max);
            checks.push(Check {
                what: format!("q8 never at its ±{limit} rad limit (all runs)"),
                measured: format!("largest abs q8 {q8:.3} rad"),
                ok: q8 < limit - LIMIT_MARGIN,
            });
            let diff = StepLengthDiff::new(&sets[0], &sets[1]);
            checks.push(Check {
                what: format!(
                    "mean step longer at D = 25 than at D = 50: the 95 % interval of the difference above 0 ({})",
                    diff.samples_are
                ),
                measured: diff.line(),
                ok: diff.longer_at_25(),
            });
            step_lengths = Some(diff);
        }
        for s in &sets {
            let periods: Vec<f64> = s
                .walks
                .iter()
                .map(|w| w.report.step_period_s.unwrap_or(f64::NAN))
                .collect();
            let worst = periods
                .iter()
                .copied()
                .max_by(|x, y| {
                    rel(*x, PAPER_STEP_PERIOD)
                        .abs()
                        .total_cmp(&rel(*y, PAPER_STEP_PERIOD).abs())
                })
                .unwrap_or(f64::NAN);
            checks.push(Check {
                what: format!(
                    "step period within {:.0} % of {PAPER_STEP_PERIOD} s at D = {} (all runs)",
                    100.0 * PERIOD_TOLERANCE,
                    s.d
                ),
                measured: format!(
                    "nominal {} s, farthest {} s ({})",
                    f2(periods[0]),
                    f2(worst),
                    pct(rel(worst, PAPER_STEP_PERIOD))
                ),
                ok: rel(worst, PAPER_STEP_PERIOD).abs() <= PERIOD_TOLERANCE,
            });
            let fewest = s.walks.iter().map(|w| w.report.steps).min().unwrap_or(0);
            checks.push(Check {
                what: format!("{steps} steps at D = {} (all runs)", s.d),
                measured: format!("fewest {fewest}"),
                ok: fewest >= steps && s.walks.iter().all(|w| !w.report.fell),
            });
        }
        Self {
            source: source.into(),
            config: config.into(),
            sets,
            checks,
            step_lengths,
        }
    }

    /// Ours for joint `j` of [`JOINTS`] (δq̇ if `rate`, else δq) at D index `k`, the nominal run:
    /// (peak-to-peak, per cycle).
    fn ours(&self, j: usize, rate: bool, k: usize) -> (f64, f64) {
        self.sets
            .get(k)
            .and_then(|s| s.walks.first())
            .and_then(|w| joint_range(&w.report, j))
            .map_or((f64::NAN, f64::NAN), |x| {
                (value(&x, rate, false), value(&x, rate, true))
            })
    }

    /// The twelve values of the first table as a picture: ours / the paper's for each quantity
    /// (1 δq q8, 2 δq̇ q8, 3 δq q11, 4 δq̇ q11, 5 δq q14, 6 δq̇ q14) at both D, peak-to-peak and
    /// per cycle, over the ±[`TOLERANCE`] band.
    pub fn ratio_plot(&self) -> String {
        let colors = [
            svg::RUN_COLORS[0],
            svg::RUN_COLORS_LIGHT[0],
            svg::RUN_COLORS[1],
            svg::RUN_COLORS_LIGHT[1],
        ];
        let mut lines = Vec::new();
        for (k, d) in PAPER_D.iter().enumerate() {
            for (c, per_cycle) in [false, true].into_iter().enumerate() {
                let mut points = Vec::new();
                for (j, paper) in PAPER.iter().enumerate() {
                    for (r, rate) in [false, true].into_iter().enumerate() {
                        let p = if rate { paper[k].1 } else { paper[k].0 };
                        let (a, b) = self.ours(j, rate, k);
                        let v = if per_cycle { b } else { a };
                        let x = (2 * j + r + 1) as f64 + 0.1 * (2 * k + c) as f64 - 0.15;
                        if v.is_finite() {
                            points.push((x, v / p));
                        }
                    }
                }
                lines.push(svg::Line {
                    name: format!(
                        "D = {d}, {}",
                        if per_cycle {
                            "per cycle"
                        } else {
                            "peak-to-peak"
                        }
                    ),
                    color: colors[2 * k + c],
                    points,
                    markers: true,
                });
            }
        }
        let band = [svg::Rect {
            name: format!("within {:.0} % of the paper", 100.0 * TOLERANCE),
            color: svg::PAPER_COLOR,
            x: (0.5, 6.5),
            y: (1.0 - TOLERANCE, 1.0 + TOLERANCE),
            dashed: true,
        }];
        svg::plot_with_rects(
            &format!("Section 5, ψ from {}: ours / paper", self.source),
            "1 δq q8, 2 δq̇ q8, 3 δq q11, 4 δq̇ q11, 5 δq q14, 6 δq̇ q14",
            "ours / paper",
            &lines,
            &band,
        )
    }

    /// The Markdown tables: the twelve values, the step period and lengths, the targets.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "ψ from {}, config `{}`; ours: peak-to-peak over the steady phase / median per two-step cycle (relative error)\n",
            if self.source == "vision" {
                "the head camera"
            } else {
                "the true head pose"
            },
            self.config
        );
        let _ = writeln!(
            s,
            "| quantity | paper D = 25 | ours D = 25 | paper D = 50 | ours D = 50 | paper × | ours × |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|");
        let nominal: Vec<&Report> = self.sets.iter().map(|s| &s.walks[0].report).collect();
        for (j, (name, _, _)) in JOINTS.iter().enumerate() {
            for rate in [false, true] {
                let (q, unit) = if rate {
                    ("δq̇", "rad/s")
                } else {
                    ("δq", "rad")
                };
                let mut line = format!("| {q} {name} [{unit}] |");
                let mut ours_pc = [[f64::NAN; 2]; 2];
                for k in 0..nominal.len().min(2) {
                    let p = if rate { PAPER[j][k].1 } else { PAPER[j][k].0 };
                    let (a, b) = self.ours(j, rate, k);
                    ours_pc[0][k] = a;
                    ours_pc[1][k] = b;
                    let _ = write!(
                        line,
                        " {p} | {} / {} ({} / {}) |",
                        f2(a),
                        f2(b),
                        pct(rel(a, p)),
                        pct(rel(b, p))
                    );
                }
                let pg = if rate {
                    PAPER[j][1].1 / PAPER[j][0].1
                } else {
                    PAPER[j][1].0 / PAPER[j][0].0
                };
                let _ = write!(
                    line,
                    " {pg:.2} | {} / {} |",
                    f2(ours_pc[0][1] / ours_pc[0][0]),
                    f2(ours_pc[1][1] / ours_pc[1][0])
                );
                let _ = writeln!(s, "{line}");
            }
        }
        let mut period = "| step period [s] |".to_string();
        let mut length = "| mean step length [m], nominal run / all runs |".to_string();
        for set in &self.sets {
            let r = &set.walks[0].report;
            let _ = write!(
                period,
                " ≈ {PAPER_STEP_PERIOD} (from δq̇/δq) | {} |",
                f2(r.step_period_s.unwrap_or(f64::NAN))
            );
            let _ = write!(
                length,
                " {} | {:.4} / {:.4} ({} runs) |",
                if set.d == PAPER_D[0] {
                    "longer"
                } else {
                    "shorter"
                },
                r.step_length_mean_m.unwrap_or(f64::NAN),
                set.step_length_mean,
                set.walks.len()
            );
        }
        let _ = writeln!(s, "{period} | |\n{length} | |");
        let _ = writeln!(s, "\n| target | measured | held |\n|---|---|---|");
        for c in &self.checks {
            let _ = writeln!(
                s,
                "| {} | {} | {} |",
                c.what,
                c.measured,
                if c.ok { "yes" } else { "**no**" }
            );
        }
        let _ = writeln!(
            s,
            "\n| D | run | seed | initial speed [m/s] | steps | step period [s] | mean step [m] | δq8 pp / cycle | largest abs q8 |\n|---|---|---|---|---|---|---|---|---|"
        );
        for set in &self.sets {
            for (i, w) in set.walks.iter().enumerate() {
                let r = &w.report;
                let wr = r.waist;
                let _ = writeln!(
                    s,
                    "| {} | {i} | {} | {:.2} | {}{} | {} | {} | {} / {} | {:.2} |",
                    set.d,
                    w.seed,
                    w.initial_speed,
                    r.steps,
                    if r.fell { " (fell)" } else { "" },
                    f2(r.step_period_s.unwrap_or(f64::NAN)),
                    r.step_length_mean_m
                        .map_or("—".into(), |x| format!("{x:.4}")),
                    f2(wr.map_or(f64::NAN, |x| x.dq)),
                    f2(wr.and_then(|x| x.dq_cycle).unwrap_or(f64::NAN)),
                    w.q8_max_abs
                );
            }
        }
        s
    }
}

/// The twelve values of two comparisons side by side (true ψ and the camera): paper, then each
/// source's peak-to-peak / per cycle, at D = 25 and 50; then the step periods and lengths.
pub fn side_by_side(a: &Comparison, b: &Comparison) -> String {
    let mut s = format!(
        "| quantity | D | paper | ψ {} | ψ {} |\n|---|---|---|---|---|\n",
        a.source, b.source
    );
    let cell = |c: &Comparison, k: usize, j: usize, rate: bool| {
        c.sets
            .get(k)
            .and_then(|set| joint_range(&set.walks[0].report, j))
            .map_or("—".to_string(), |r| {
                format!(
                    "{} / {}",
                    f2(value(&r, rate, false)),
                    f2(value(&r, rate, true))
                )
            })
    };
    for (j, (name, _, _)) in JOINTS.iter().enumerate() {
        for rate in [false, true] {
            for k in 0..2 {
                let p = if rate { PAPER[j][k].1 } else { PAPER[j][k].0 };
                let _ = writeln!(
                    s,
                    "| {} {name} | {} | {p} | {} | {} |",
                    if rate { "δq̇" } else { "δq" },
                    PAPER_D[k],
                    cell(a, k, j, rate),
                    cell(b, k, j, rate)
                );
            }
        }
    }
    for (k, d) in PAPER_D.iter().enumerate() {
        let per = |c: &Comparison| {
            c.sets.get(k).map_or("—".to_string(), |set| {
                let r = &set.walks[0].report;
                format!(
                    "{} s, {} m",
                    f2(r.step_period_s.unwrap_or(f64::NAN)),
                    r.step_length_mean_m
                        .map_or("—".into(), |x| format!("{x:.3}"))
                )
            })
        };
        let _ = writeln!(
            s,
            "| step period, mean step | {d} | ≈ {PAPER_STEP_PERIOD} s | {} | {} |",
            per(a),
            per(b)
        );
    }
    s
}

/// Figs. 4–6 (one picture per joint: D = 25 and 50 side by side, the steady phase of the
/// nominal run, our peak-to-peak box solid and the paper's δq × δq̇ box dashed about the same
/// centre) and Fig. 7 (the nominal runs' step lengths, and every run's mean with the mean ± 2
/// SE per D), into `dir`.
pub fn write_figures(dir: &Path, sets: &[DSet], nominal: &[Outcome], label: &str) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    for (j, (name, file, fig)) in JOINTS.iter().enumerate() {
        let mut panels = Vec::new();
        for (k, (set, o)) in sets.iter().zip(nominal).enumerate() {
            let r = &set.walks[0].report;
            let from = r.steady_from_s;
            let points: Vec<(f64, f64)> = o.portraits()[j].portrait(from, f64::INFINITY).collect();
            let ((qlo, qhi), (vlo, vhi)) = crate::runner::bounds(points.iter().copied())
                .unwrap_or(((f64::NAN, f64::NAN), (f64::NAN, f64::NAN)));
            let (cq, cv) = (0.5 * (qlo + qhi), 0.5 * (vlo + vhi));
            let pi = PAPER_D.iter().position(|d| *d == set.d);
            let mut rects = vec![svg::Rect {
                name: format!("ours: δq {:.2}, δq̇ {:.2}", qhi - qlo, vhi - vlo),
                color: "#555",
                x: (qlo, qhi),
                y: (vlo, vhi),
                dashed: false,
            }];
            if let Some(pi) = pi {
                let (pq, pv) = PAPER[j][pi];
                rects.push(svg::Rect {
                    name: format!("paper: δq {pq}, δq̇ {pv}"),
                    color: svg::PAPER_COLOR,
                    x: (cq - pq / 2.0, cq + pq / 2.0),
                    y: (cv - pv / 2.0, cv + pv / 2.0),
                    dashed: true,
                });
            }
            panels.push(svg::plot_with_rects(
                &format!("{fig}: {name}, D = {} N·m ({label})", set.d),
                "angle [rad]",
                "angular velocity [rad/s]",
                &[svg::Line {
                    name: format!("D = {} N·m, after switch 11", set.d),
                    color: svg::RUN_COLORS[k % 2],
                    points,
                    markers: false,
                }],
                &rects,
            ));
        }
        let path = dir.join(format!("{file}.svg"));
        std::fs::write(&path, svg::row(&panels))
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    let lines: Vec<svg::Line> = sets
        .iter()
        .zip(nominal)
        .enumerate()
        .map(|(k, (set, o))| svg::Line {
            name: format!("D = {} N·m", set.d),
            color: svg::RUN_COLORS[k % 2],
            points: o.step_points(),
            markers: true,
        })
        .collect();
    let per_step = svg::plot(
        &format!("Fig. 7: step lengths, nominal runs ({label})"),
        "step",
        "step length [m]",
        &lines,
    );
    let mut run_lines = Vec::new();
    let mut rects = Vec::new();
    if let [a, b] = sets {
        let diff = StepLengthDiff::new(a, b);
        for (k, set) in sets.iter().enumerate() {
            let (m, var, n) = mean_var(&diff.samples[k]);
            let se2 = 2.0 * (var / n as f64).sqrt();
            run_lines.push(svg::Line {
                name: format!("D = {}: each sample ({})", set.d, diff.samples_are),
                color: svg::RUN_COLORS[k % 2],
                points: diff.samples[k].iter().map(|l| (set.d, *l)).collect(),
                markers: true,
            });
            rects.push(svg::Rect {
                name: format!("D = {}: {m:.4} ± 2 SE ({se2:.4}) m", set.d),
                color: svg::RUN_COLORS[k % 2],
                x: (set.d - 3.0, set.d + 3.0),
                y: (m - se2, m + se2),
                dashed: false,
            });
        }
    }
    let means = svg::plot_with_rects(
        "Fig. 7: mean step length, steady phase",
        "D [N·m]",
        "mean step length [m]",
        &run_lines,
        &rects,
    );
    let path = dir.join("step_lengths.svg");
    std::fs::write(&path, svg::row(&[per_step, means]))
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// `biped section5`.
#[derive(Debug, clap::Args)]
pub struct Section5Args {
    /// `--config` (default `walk`), `--set`, `--threads`.
    #[command(flatten)]
    pub common: super::Common,
    /// Runs per D; the first is the nominal run of the table and the pictures. With ψ from
    /// the camera they differ by the seed (`camera.seed` = `estimator.seed`) (the config's, +1, +2, …: independent samples);
    /// with true ψ by the initial speed (0, −s, +s, −2s, … off the config's).
    #[arg(long, default_value_t = 10)]
    pub runs: usize,
    /// s: the initial-speed step between runs with true ψ, m/s.
    #[arg(long, default_value_t = 0.02)]
    pub speed_step: f64,
    /// Where ψ comes from; give it twice (`--source truth --source vision`) for both.
    #[arg(long, value_enum, default_values_t = vec![crate::walk::SourceArg::Truth])]
    pub source: Vec<crate::walk::SourceArg>,
    /// Output directory: `section5_<source>.md` / `.json` and the pictures in `<source>/`.
    #[arg(long, default_value = "out/section5")]
    pub out: PathBuf,
    /// Set a body parameter, `name=value` (`biped identify` lists them); repeatable.
    #[arg(long = "body")]
    pub body: Vec<String>,
}

/// `biped section5`: the comparison per ψ source, printed and written with its pictures.
pub fn run(a: &Section5Args) -> Result<()> {
    let base = a.common.config("walk")?;
    let limit = twist_limit()?;
    let body = crate::body::parse_body(&a.body)?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let mut done = Vec::new();
    for src in &a.source {
        let mut cfg = base.clone();
        cfg.camera.source = (*src).into();
        cfg.camera.fill_camera_rate();
        let name = match src {
            crate::walk::SourceArg::Truth => "truth",
            crate::walk::SourceArg::Vision => "vision",
        };
        let mut sets = Vec::new();
        let mut nominal = Vec::new();
        let bar = measure::progress::runs(
            (PAPER_D.len() * a.runs.max(1)) as u64,
            format!("section5, ψ from {name}"),
        );
        for d in PAPER_D {
            bar.set_message(format!("D = {d}"));
            let (set, o) = run_d(&cfg, &body, d, a.runs, a.speed_step, a.common.threads, &bar)?;
            sets.push(set);
            nominal.push(o);
        }
        bar.finish_and_clear();
        write_figures(&a.out.join(name), &sets, &nominal, name)?;
        let c = Comparison::new(name, &cfg.name, sets, limit, cfg.run.steps);
        let md = c.markdown();
        println!("{md}");
        std::fs::write(a.out.join(format!("section5_{name}.md")), &md)?;
        std::fs::write(a.out.join(format!("section5_{name}.svg")), c.ratio_plot())?;
        std::fs::write(
            a.out.join(format!("section5_{name}.json")),
            serde_json::to_string_pretty(&c)? + "\n",
        )?;
        println!(
            "pictures: {}/{{phase_waist,phase_shoulder_right,phase_shoulder_left,step_lengths}}.svg, the table: {}\n",
            a.out.join(name).display(),
            a.out.join(format!("section5_{name}.svg")).display()
        );
        done.push(c);
    }
    if let [t, v] = done.as_slice() {
        let md = side_by_side(t, v);
        println!("Side by side (peak-to-peak / per cycle, the nominal runs):\n\n{md}");
        std::fs::write(
            a.out
                .join(format!("section5_{}_vs_{}.md", t.source, v.source)),
            md,
        )?;
    }
    Ok(())
}
