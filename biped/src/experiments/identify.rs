//! Identification of what the paper does not give (`biped identify`): each body parameter of
//! [`crate::body`] swept over its plausible range, its effect on every Section 5 value (the
//! sensitivity table), and a coordinate-descent fit of all of them to the paper's Section 5
//! numbers. Runs the walks; nothing of it is on the simulation's path.

use std::fmt::Write as _;

use std::path::PathBuf;

use anyhow::{Context, Result};
use indicatif::ProgressBar;
use serde::Serialize;

use crate::body::{Body, Param};
use crate::config::RunConfig;

use super::section5::{joint_range, rel, run_d, PAPER, PAPER_D, PAPER_STEP_PERIOD};

/// The Section 5 readings of one body: per D (25, 50), per joint (waist, right, left
/// shoulder), (δq, δq̇) per cycle, averaged over the runs; the step period and step length.
#[derive(Debug, Clone, Serialize)]
pub struct Readings {
    /// [D][joint][0 δq, 1 δq̇], per cycle, mean over the runs.
    pub cycle: [[[f64; 2]; 3]; 2],
    /// The same, peak-to-peak over the steady phase.
    pub peak: [[[f64; 2]; 3]; 2],
    /// Mean step period per D, s.
    pub period: [f64; 2],
    /// Mean step length per D, m.
    pub step_length: [f64; 2],
    /// Fewest steps over the runs (the walk must still walk).
    pub fewest_steps: u32,
}

impl Readings {
    /// RMS relative error over the 24 readings (12 values, per cycle and peak-to-peak) and the
    /// step period at both D; a walk that stopped short counts as 100 % off per missing
    /// tenth of the steps.
    pub fn error(&self, steps: u32) -> f64 {
        let mut s = 0.0;
        let mut n = 0.0;
        for (j, paper) in PAPER.iter().enumerate() {
            for (k, (pq, pv)) in paper.iter().enumerate() {
                for (m, p) in [*pq, *pv].into_iter().enumerate() {
                    for v in [self.cycle[k][j][m], self.peak[k][j][m]] {
                        let e = rel(v, p);
                        s += if e.is_finite() { e * e } else { 1.0 };
                        n += 1.0;
                    }
                }
            }
        }
        for p in self.period {
            let e = rel(p, PAPER_STEP_PERIOD);
            s += if e.is_finite() { e * e } else { 1.0 };
            n += 1.0;
        }
        let short = steps.saturating_sub(self.fewest_steps) as f64 / steps.max(1) as f64;
        (s / n).sqrt() + 10.0 * short
    }
}

/// Walk `body` at D = 25 and 50, `runs` runs each (counted on `progress`), and read Section 5.
pub fn readings(
    cfg: &RunConfig,
    body: &Body,
    runs: usize,
    threads: usize,
    progress: &ProgressBar,
) -> Result<Readings> {
    let mut r = Readings {
        cycle: [[[f64::NAN; 2]; 3]; 2],
        peak: [[[f64::NAN; 2]; 3]; 2],
        period: [f64::NAN; 2],
        step_length: [f64::NAN; 2],
        fewest_steps: u32::MAX,
    };
    for (k, d) in PAPER_D.into_iter().enumerate() {
        let (set, _) = run_d(cfg, body, d, runs, 0.02, threads, progress)?;
        let n = set.walks.len() as f64;
        for j in 0..3 {
            for m in 0..2 {
                let (mut c, mut p) = (0.0, 0.0);
                for w in &set.walks {
                    let g = joint_range(&w.report, j);
                    let (cv, pv) = g.map_or((f64::NAN, f64::NAN), |g| {
                        if m == 0 {
                            (g.dq_cycle.unwrap_or(f64::NAN), g.dq)
                        } else {
                            (g.dqd_cycle.unwrap_or(f64::NAN), g.dqd)
                        }
                    });
                    c += cv;
                    p += pv;
                }
                r.cycle[k][j][m] = c / n;
                r.peak[k][j][m] = p / n;
            }
        }
        r.period[k] = set
            .walks
            .iter()
            .map(|w| w.report.step_period_s.unwrap_or(f64::NAN))
            .sum::<f64>()
            / n;
        r.step_length[k] = set.step_length_mean;
        r.fewest_steps = r
            .fewest_steps
            .min(set.walks.iter().map(|w| w.report.steps).min().unwrap_or(0));
    }
    Ok(r)
}

/// One point of a sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Point {
    /// The parameter's value.
    pub value: f64,
    /// What the walks read.
    pub readings: Readings,
    /// [`Readings::error`].
    pub error: f64,
}

/// One parameter's sweep over its range (the others at `base`).
#[derive(Debug, Clone, Serialize)]
pub struct Sweep {
    /// The parameter.
    pub param: Param,
    /// Its points, low to high.
    pub points: Vec<Point>,
}

/// `points` values evenly over `p`'s plausible range.
pub fn grid(p: Param, points: usize) -> Vec<f64> {
    let (lo, hi, _) = p.range();
    let n = points.max(2);
    (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect()
}

fn with(base: &Body, p: Param, v: f64) -> Body {
    let mut b = base.clone();
    b.set.retain(|(q, _)| *q != p);
    b.set.push((p, v));
    b
}

/// Sweep `p` over `points` values of its range on top of `base` (runs counted on `progress`).
pub fn sweep(
    cfg: &RunConfig,
    base: &Body,
    p: Param,
    points: usize,
    runs: usize,
    threads: usize,
    progress: &ProgressBar,
) -> Result<Sweep> {
    let mut out = Vec::new();
    for v in grid(p, points) {
        let body = with(base, p, v);
        if let Err(e) = body.humanoid() {
            progress.println(format!("identify: {} = {v:.4} skipped: {e:#}", p.name()));
            progress.inc(2 * runs as u64);
            continue;
        }
        let readings = readings(cfg, &body, runs, threads, progress)?;
        progress.println(format!(
            "identify: {} = {v:.4}: error {:.3}",
            p.name(),
            readings.error(cfg.run.steps)
        ));
        out.push(Point {
            value: v,
            error: readings.error(cfg.run.steps),
            readings,
        });
    }
    Ok(Sweep {
        param: p,
        points: out,
    })
}

/// Column labels of the sensitivity table: the 12 values per cycle, period, step length.
fn columns() -> Vec<String> {
    let mut c = Vec::new();
    for d in PAPER_D {
        for j in ["q8", "q11", "q14"] {
            c.push(format!("δ{j} {d}"));
            c.push(format!("δ{j}̇ {d}"));
        }
    }
    c.push("T 25".into());
    c.push("T 50".into());
    c.push("L 25".into());
    c.push("L 50".into());
    c
}

fn row(r: &Readings) -> Vec<f64> {
    let mut v = Vec::new();
    for k in 0..2 {
        for j in 0..3 {
            v.push(r.cycle[k][j][0]);
            v.push(r.cycle[k][j][1]);
        }
    }
    v.extend(r.period);
    v.extend(r.step_length);
    v
}

/// Markdown: per sweep, the error at each point; then the sensitivities (the change of each
/// reading from the low to the high end of the range, in % of its value at the middle).
pub fn markdown(sweeps: &[Sweep], steps: u32) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Error: RMS relative error over the 12 values (per cycle and peak-to-peak) and the step period at both D.\n\n| parameter | range | values → error |\n|---|---|---|"
    );
    for sw in sweeps {
        let (lo, hi, why) = sw.param.range();
        let pts: Vec<String> = sw
            .points
            .iter()
            .map(|p| {
                format!(
                    "{:.3}: {:.3}{}",
                    p.value,
                    p.error,
                    if p.readings.fewest_steps < steps {
                        format!(" ({} steps)", p.readings.fewest_steps)
                    } else {
                        String::new()
                    }
                )
            })
            .collect();
        let _ = writeln!(
            s,
            "| {} [{}] | {lo}–{hi} ({why}) | {} |",
            sw.param.name(),
            sw.param.unit(),
            pts.join("; ")
        );
    }
    let cols = columns();
    let _ = writeln!(
        s,
        "\nSensitivity: change of each reading (per cycle; T step period, L step length) from the low to the high end of the range, % of its mid-range value.\n"
    );
    let _ = writeln!(s, "| parameter | {} |", cols.join(" | "));
    let _ = writeln!(s, "|---|{}", "---|".repeat(cols.len()));
    for sw in sweeps {
        let (Some(a), Some(b)) = (sw.points.first(), sw.points.last()) else {
            continue;
        };
        let mid = &sw.points[sw.points.len() / 2];
        let (ra, rb, rm) = (row(&a.readings), row(&b.readings), row(&mid.readings));
        let cells: Vec<String> = (0..cols.len())
            .map(|i| {
                let x = 100.0 * (rb[i] - ra[i]) / rm[i];
                if x.is_finite() {
                    format!("{x:+.0}")
                } else {
                    "—".into()
                }
            })
            .collect();
        let _ = writeln!(s, "| {} | {} |", sw.param.name(), cells.join(" | "));
    }
    s
}

/// The fit: coordinate descent over `params`, `passes` times: each parameter in turn set to the
/// grid value of least error with the others held (runs counted on `progress`). Returns the body, its error, and the
/// sweeps of the last pass.
pub fn fit(
    cfg: &RunConfig,
    params: &[Param],
    points: usize,
    runs: usize,
    passes: usize,
    threads: usize,
    progress: &ProgressBar,
) -> Result<(Body, f64, Vec<Sweep>)> {
    let mut body = Body::default();
    let mut best = readings(cfg, &body, runs, threads, progress)?.error(cfg.run.steps);
    let mut last = Vec::new();
    for pass in 0..passes.max(1) {
        last.clear();
        for &p in params {
            let sw = sweep(cfg, &body, p, points, runs, threads, progress)?;
            if let Some(pt) = sw.points.iter().min_by(|a, b| a.error.total_cmp(&b.error)) {
                if pt.error < best {
                    best = pt.error;
                    body = with(&body, p, pt.value);
                }
            }
            progress.println(format!(
                "identify: pass {}, {}: body {} (error {best:.3})",
                pass + 1,
                p.name(),
                body.label()
            ));
            last.push(sw);
        }
    }
    Ok((body, best, last))
}

/// `biped identify`.
#[derive(Debug, clap::Args)]
pub struct IdentifyArgs {
    /// `--config` (default `walk`), `--set`, `--threads`.
    #[command(flatten)]
    pub common: super::Common,
    /// The parameters (comma-separated): trunk_yaw, trunk_transverse, arms, arm_com, legs,
    /// head, foot_length, heel; all of them when not given.
    #[arg(long, value_delimiter = ',')]
    pub params: Vec<String>,
    /// Values per parameter, evenly over its plausible range.
    #[arg(long, default_value_t = 5)]
    pub points: usize,
    /// Runs per D and value (initial speeds 0, ±0.02 m/s, … off the config's).
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Fit: coordinate descent over the parameters this many passes (0: sweep each about the
    /// shipped body only).
    #[arg(long, default_value_t = 0)]
    pub passes: usize,
    /// Output directory (`identify.md`, `identify.json`).
    #[arg(long, default_value = "out/identify")]
    pub out: PathBuf,
}

/// `biped identify`: the sweeps (or the fit), printed and written.
pub fn run(a: &IdentifyArgs) -> Result<()> {
    let cfg = a.common.config("walk")?;
    cfg.validate()?;
    let params: Vec<crate::body::Param> = if a.params.is_empty() {
        crate::body::PARAMS.to_vec()
    } else {
        a.params
            .iter()
            .map(|p| crate::body::Param::from_name(p.trim()))
            .collect::<Result<_>>()?
    };
    let steps = cfg.run.steps;
    // Runs: both D, `runs` each, per reading; a reading per grid point (and the fit's start).
    let per_reading = 2 * a.runs.max(1) as u64;
    let per_sweep = a.points as u64 * per_reading;
    let (md, json) = if a.passes == 0 {
        let base = crate::body::Body::default();
        let bar = measure::progress::runs(params.len() as u64 * per_sweep, "identify");
        let sweeps: Vec<_> = params
            .iter()
            .map(|p| sweep(&cfg, &base, *p, a.points, a.runs, a.common.threads, &bar))
            .collect::<Result<_>>()?;
        bar.finish_and_clear();
        (
            format!(
                "Each parameter swept alone about the shipped body ({}, {} runs per D and value):\n\n{}",
                cfg.name,
                a.runs,
                markdown(&sweeps, steps)
            ),
            serde_json::to_string_pretty(&sweeps)?,
        )
    } else {
        let total = per_reading + a.passes as u64 * params.len() as u64 * per_sweep;
        let bar = measure::progress::runs(total, "identify");
        let (body, err, sweeps) = fit(
            &cfg,
            &params,
            a.points,
            a.runs,
            a.passes,
            a.common.threads,
            &bar,
        )?;
        bar.finish_and_clear();
        (
            format!(
                "Fit ({}, {} passes, {} runs per D and value): {} (error {err:.3})\n\nThe last pass, each parameter about the fitted body:\n\n{}",
                cfg.name,
                a.passes,
                a.runs,
                body.label(),
                markdown(&sweeps, steps)
            ),
            serde_json::to_string_pretty(&(body, err, sweeps))?,
        )
    };
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    std::fs::write(a.out.join("identify.md"), &md)?;
    std::fs::write(a.out.join("identify.json"), json + "\n")?;
    println!("{md}");
    Ok(())
}
