//! `biped sweep`: the walk over many estimator seeds at each D, in-process
//! ([`crate::Runner`]), and a table of how far each run got and, where it fell, what ψ was
//! doing: frames lost by the estimator (not visible, occluded, not converged), frames marked
//! implausible by the camera source, and carried motions the controller refused (its
//! prediction, [`controller::PsiStats::implausible`]), with the control periods spent on a
//! held ψ or with τh = 0.
//!
//! Conditions ([`conditions`], [`Variant`]s) make the seeing harder, each on top of the config: more sensor
//! noise, a camera mount error the estimator is not told about (rendered side only), markers
//! knocked over (absent from the rendered world, still in the estimator's map).
//!
//! `camera.seed` and `estimator.seed`, set together, seed the camera noise and the estimator, so a seed is one
//! deterministic run of the (chaotic) walk.

use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};

use super::{check_d, try_parallel_map, Common, Variant};
use crate::config::RunConfig;
use crate::runner::Runner;
use crate::svg;

/// `biped sweep`.
#[derive(Debug, Clone, clap::Args)]
pub struct SweepArgs {
    /// Estimator seeds: a range `1-12`, a list `1,3,5`, or both `1-6,101-106`.
    #[arg(long, default_value = "1-12")]
    pub seeds: String,
    /// D values, N·m.
    #[arg(long = "d", default_values_t = vec![25.0, 50.0])]
    pub d: Vec<f64>,
    /// Steps per run.
    #[arg(long, default_value_t = 100)]
    pub steps: u32,
    /// `vision` (the head camera; the camera rate is `camera.rate_hz`, 200 Hz if 0) or
    /// `truth`.
    #[arg(long, value_enum, default_value = "vision")]
    pub source: crate::walk::SourceArg,
    /// Conditions to run, each a table: `nominal`, `noise6`, `mount`, `missing`, or `all`.
    #[arg(long, value_delimiter = ',', default_value = "nominal")]
    pub condition: Vec<String>,
    /// `--config` (default `walk`), `--set`, `--threads` (runs at once).
    #[command(flatten)]
    pub common: Common,
    /// Output directory: `<condition>.md`, `<condition>.json` and `<condition>.svg` per
    /// condition.
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// No runs: redraw the picture of each sweep table given (a `<condition>.json` a sweep
    /// wrote), as `<same name>.svg` beside it.
    #[arg(long, num_args = 1.., value_name = "JSON")]
    pub redraw: Vec<PathBuf>,
}

/// The ways of making the seeing harder, each applied on top of the config (the sweep's
/// conditions, by name: `nominal`, `noise6`, `mount`, `missing`).
pub fn conditions() -> Vec<Variant> {
    vec![
        Variant::new("nominal", |_| {}).described("the config as it is"),
        Variant::new("noise6", |c| c.camera.noise_sigma = 6.0)
            .described("camera noise σ = 6 grey levels"),
        Variant::new("mount", |c| {
            c.camera.mount_error_offset = [0.0, 0.005, 0.0];
            c.camera.mount_error_deg = [0.0, 0.5, 0.0];
        })
        .described("camera mount off by 5 mm (y_H) and 0.5° (pitch), not known to the estimator"),
        Variant::new("missing", |c| {
            c.camera.missing_markers = MISSING_MARKERS.to_vec()
        })
        .described("markers 4 and 13 knocked over (not rendered, still in the map)"),
    ]
}

/// What the condition `name` changes, in words (the name itself if it is not one of
/// [`conditions`]).
pub fn describe(name: &str) -> String {
    conditions()
        .into_iter()
        .find(|v| v.name == name)
        .map_or_else(|| name.to_owned(), |v| v.describe)
}

/// Markers knocked over by the condition `missing`: the left one of the third station and the
/// right one of the seventh, both passed early in a 100-step walk.
pub const MISSING_MARKERS: [usize; 2] = [4, 13];

/// Parse `1-12`, `1,3,5`, `1-6,101-106` into the seeds, in order, without repeats.
pub fn parse_seeds(s: &str) -> Result<Vec<u64>> {
    let mut seeds = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let range: RangeInclusive<u64> = match part.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (a.trim().parse::<u64>(), b.trim().parse::<u64>());
                match (a, b) {
                    (Ok(a), Ok(b)) if a <= b => a..=b,
                    _ => bail!("--seeds {s}: `{part}` is not a range a-b with a <= b"),
                }
            }
            None => {
                let a = part
                    .parse::<u64>()
                    .with_context(|| format!("--seeds {s}: `{part}` is not a seed"))?;
                a..=a
            }
        };
        if range.clone().count() > 10_000 {
            bail!("--seeds {s}: more than 10000 seeds");
        }
        for k in range {
            if !seeds.contains(&k) {
                seeds.push(k);
            }
        }
    }
    if seeds.is_empty() {
        bail!("--seeds {s}: no seed");
    }
    Ok(seeds)
}

/// One run of a sweep.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SweepRun {
    /// Estimator (and camera noise) seed.
    pub seed: u64,
    /// D, N·m.
    pub d: f64,
    /// Forward steps reached.
    pub steps: u32,
    /// Why it stopped before the steps asked for (a fall or a simulation error), if it did.
    pub stopped: Option<String>,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time of the run, s.
    pub wall_time_s: f64,
    /// Camera frames.
    pub frames: u64,
    /// Frames with a valid ψ.
    pub valid: u64,
    /// Frames the estimator lost: not visible + occluded + not converged.
    pub lost: u64,
    /// Of `lost`: target not visible.
    pub not_visible: u64,
    /// Of `lost`: occluded.
    pub occluded: u64,
    /// Of `lost`: not converged.
    pub not_converged: u64,
    /// Frames the camera source marked implausible (a jump from the last valid ψ).
    pub implausible: u64,
    /// Carried motions the controller's prediction refused as too fast.
    pub refused: u64,
    /// Control periods on a held ψ.
    pub held: u64,
    /// Control periods with τh = 0 (no valid ψ recent enough).
    pub dropped: u64,
    /// Mean and 95th-percentile position error of the valid ψ, mm.
    pub error_mean_mm: f64,
    /// See `error_mean_mm`.
    pub error_p95_mm: f64,
}

impl SweepRun {
    /// Whether it reached the steps asked for.
    pub fn reached(&self, steps: u32) -> bool {
        self.stopped.is_none() && self.steps >= steps
    }

    /// What ψ was doing, in words, for a run that stopped early.
    pub fn why(&self) -> String {
        let mut parts = Vec::new();
        if self.lost > 0 {
            parts.push(format!(
                "ψ lost in {} frames ({} not visible, {} occluded, {} not converged)",
                self.lost, self.not_visible, self.occluded, self.not_converged
            ));
        }
        if self.implausible > 0 {
            parts.push(format!("{} implausible", self.implausible));
        }
        if self.refused > 0 {
            parts.push(format!("{} predictions refused", self.refused));
        }
        if self.held + self.dropped > 0 {
            parts.push(format!(
                "{} periods held, {} with τh = 0",
                self.held, self.dropped
            ));
        }
        if parts.is_empty() {
            "ψ valid throughout".into()
        } else {
            parts.join("; ")
        }
    }
}

/// A sweep's result for one condition.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SweepTable {
    /// The condition.
    pub condition: String,
    /// The config's name.
    pub config: String,
    /// Steps asked for.
    pub steps: u32,
    /// ψ source.
    pub source: String,
    /// Camera rate, Hz (0 for truth at every period).
    pub rate_hz: f64,
    /// The runs, by D then seed.
    pub runs: Vec<SweepRun>,
}

impl SweepTable {
    /// Runs that reached the steps asked for, of all.
    pub fn reached(&self) -> (usize, usize) {
        (
            self.runs.iter().filter(|r| r.reached(self.steps)).count(),
            self.runs.len(),
        )
    }

    /// Simulated over wall-clock time, all runs together.
    pub fn speed_x_real_time(&self) -> f64 {
        let sim: f64 = self.runs.iter().map(|r| r.sim_time_s).sum();
        let wall: f64 = self.runs.iter().map(|r| r.wall_time_s).sum();
        sim / wall.max(1e-9)
    }

    /// The markdown table.
    pub fn markdown(&self) -> String {
        let (ok, all) = self.reached();
        let mut md = format!(
            "## Sweep: {} ({}, ψ from {}{}, {} steps)\n\n{ok} of {all} runs reach {} steps. Per run: steps reached; frames with a valid ψ; frames lost by the estimator (not visible / occluded / not converged); frames marked implausible; carried motions the controller refused; control periods on a held ψ and with τh = 0; ψ position error mean / p95 of the valid frames.\n\n| D | seed | steps | stopped | valid ψ | lost (nv / occ / nc) | implausible | refused | held / τh = 0 | error mean / p95 mm |\n|---|---|---|---|---|---|---|---|---|---|\n",
            describe(&self.condition),
            self.config,
            self.source,
            if self.rate_hz > 0.0 {
                format!(" at {} Hz", self.rate_hz)
            } else {
                String::new()
            },
            self.steps,
            self.steps,
        );
        for r in &self.runs {
            md += &format!(
                "| {} | {} | {} | {} | {} / {} | {} ({} / {} / {}) | {} | {} | {} / {} | {:.2} / {:.2} |\n",
                r.d,
                r.seed,
                r.steps,
                r.stopped.as_deref().unwrap_or("no"),
                r.valid,
                r.frames,
                r.lost,
                r.not_visible,
                r.occluded,
                r.not_converged,
                r.implausible,
                r.refused,
                r.held,
                r.dropped,
                r.error_mean_mm,
                r.error_p95_mm,
            );
        }
        let fell: Vec<&SweepRun> = self
            .runs
            .iter()
            .filter(|r| !r.reached(self.steps))
            .collect();
        if !fell.is_empty() {
            md += "\nWhere a run stopped early:\n\n";
            for r in fell {
                md += &format!(
                    "- D = {}, seed {}: {} steps, {}; {}.\n",
                    r.d,
                    r.seed,
                    r.steps,
                    r.stopped.as_deref().unwrap_or("stopped"),
                    r.why()
                );
            }
        }
        md += &format!(
            "\nIn-process speed over all runs: {:.2}× real time.\n",
            self.speed_x_real_time()
        );
        md
    }

    /// The table as a picture: ψ's position error (mean and p95 of the valid frames, mm) of
    /// each run, a group of bars per run labelled D and seed, a run that stopped early marked
    /// `fell` under its label; the title says how many reached the steps asked for.
    pub fn figure(&self) -> String {
        let (ok, all) = self.reached();
        let groups: Vec<String> = self
            .runs
            .iter()
            .map(|r| {
                let mark = if r.reached(self.steps) { "" } else { " fell" };
                format!("{}/{}{mark}", r.d, r.seed)
            })
            .collect();
        let series = [
            svg::Bars {
                name: "ψ error mean".into(),
                color: svg::PALETTE[0],
                values: self.runs.iter().map(|r| r.error_mean_mm).collect(),
            },
            svg::Bars {
                name: "ψ error p95".into(),
                color: svg::PALETTE[1],
                values: self.runs.iter().map(|r| r.error_p95_mm).collect(),
            },
        ];
        svg::bars(
            &format!(
                "{}: {ok} of {all} runs reach {} steps (groups: D / seed)",
                describe(&self.condition),
                self.steps
            ),
            "ψ position error, mm",
            &groups,
            &series,
            false,
        )
    }
}

/// One walk: `cfg` at D = `d` with seed `seed`.
fn run_one(cfg: &RunConfig, d: f64, seed: u64) -> Result<SweepRun> {
    let mut cfg = cfg.clone();
    cfg.controller.vla.d = d;
    cfg.set_seed(seed);
    cfg.validate()?;
    let o = Runner::new(&cfg)?.run(None, |_, _| {})?;
    let e = o.psi_errors.clone().unwrap_or_default();
    let u = o.psi_use.unwrap_or_default();
    Ok(SweepRun {
        seed,
        d,
        steps: o.steps,
        stopped: o.fall.clone().or(o.error.clone()),
        sim_time_s: o.sim_time,
        wall_time_s: o.wall_time,
        frames: e.frames,
        valid: e.valid,
        lost: e.invalid_not_visible + e.invalid_occluded + e.invalid_not_converged,
        not_visible: e.invalid_not_visible,
        occluded: e.invalid_occluded,
        not_converged: e.invalid_not_converged,
        implausible: e.invalid_implausible,
        refused: u.implausible,
        held: u.held,
        dropped: u.dropped,
        error_mean_mm: e.position_mean_mm,
        error_p95_mm: e.position_p95_mm,
    })
}

/// Run every seed at every D of `a` under `condition`, `--threads` at a time, with a progress
/// bar; the runs in (D, seed) order.
pub fn sweep_condition(a: &SweepArgs, condition: &Variant) -> Result<SweepTable> {
    let mut base = a.common.config("walk")?;
    base.run.steps = a.steps;
    base.camera.source = a.source.into();
    base.camera.fill_camera_rate();
    condition.apply(&mut base);
    check_d(&a.d)?;
    let seeds = parse_seeds(&a.seeds)?;
    let jobs: Vec<(f64, u64)> =
        a.d.iter()
            .flat_map(|&d| seeds.iter().map(move |&s| (d, s)))
            .collect();
    let name = condition.name.as_str();
    let bar = measure::progress::runs(jobs.len() as u64, name.to_owned());
    // Each finished run goes to `<out>/<condition>.runs.jsonl` as it ends (and a line to
    // stderr), so a sweep cut short keeps the runs it finished.
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let runs_path = a.out.join(format!("{name}.runs.jsonl"));
    let runs_file = Mutex::new(
        std::fs::File::create(&runs_path)
            .with_context(|| format!("cannot create {}", runs_path.display()))?,
    );
    let runs = try_parallel_map(&jobs, a.common.threads, |&(d, seed)| {
        let r = run_one(&base, d, seed);
        if let Ok(r) = &r {
            bar.set_message(format!("D = {d} seed {seed}: {} steps", r.steps));
            if let (Ok(mut f), Ok(line)) = (runs_file.lock(), serde_json::to_string(r)) {
                use std::io::Write;
                // A line lost to a full disk costs only the early copy; the table is
                // written at the end.
                let _ = writeln!(f, "{line}");
            }
            bar.suspend(|| {
                eprintln!(
                    "{name}: D = {d}, seed {seed}: {} steps{}",
                    r.steps,
                    r.stopped
                        .as_ref()
                        .map_or(String::new(), |s| format!(", {s}; {}", r.why()))
                )
            });
        }
        bar.inc(1);
        r
    })?;
    bar.finish_and_clear();
    Ok(SweepTable {
        condition: name.to_owned(),
        config: base.name.clone(),
        steps: a.steps,
        source: format!("{:?}", base.camera.source).to_lowercase(),
        rate_hz: base.camera.rate_hz,
        runs,
    })
}

/// `biped sweep`: each condition's table written as `<out>/<condition>.md` and `.json`, and
/// printed.
pub fn run(a: &SweepArgs) -> Result<Vec<SweepTable>> {
    if !a.redraw.is_empty() {
        return a.redraw.iter().map(|p| redraw(p)).collect();
    }
    let conditions = Variant::select(&conditions(), &a.condition, "--condition")?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let mut tables = Vec::new();
    for c in &conditions {
        let t = sweep_condition(a, c)?;
        write(&a.out, &t)?;
        println!("{}", t.markdown());
        tables.push(t);
    }
    Ok(tables)
}

/// The sweep table saved in `json`, its picture written beside it (`.svg`).
fn redraw(json: &Path) -> Result<SweepTable> {
    let text =
        std::fs::read_to_string(json).with_context(|| format!("cannot read {}", json.display()))?;
    let t: SweepTable = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a sweep table", json.display()))?;
    let out = json.with_extension("svg");
    std::fs::write(&out, t.figure()).with_context(|| format!("cannot write {}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(t)
}

fn write(dir: &Path, t: &SweepTable) -> Result<()> {
    let md = dir.join(format!("{}.md", t.condition));
    std::fs::write(&md, t.markdown()).with_context(|| format!("cannot write {}", md.display()))?;
    let json = dir.join(format!("{}.json", t.condition));
    std::fs::write(&json, serde_json::to_string_pretty(t)? + "\n")
        .with_context(|| format!("cannot write {}", json.display()))?;
    let svg = dir.join(format!("{}.svg", t.condition));
    std::fs::write(&svg, t.figure()).with_context(|| format!("cannot write {}", svg.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_parse_ranges_and_lists_and_refuse_nonsense() {
        assert_eq!(
            parse_seeds("1-3,7, 101-102").expect("valid"),
            vec![1, 2, 3, 7, 101, 102]
        );
        assert_eq!(parse_seeds("5,5,4-5").expect("valid"), vec![5, 4]);
        for bad in ["", "3-1", "a", "1-", "1-100000"] {
            assert!(parse_seeds(bad).is_err(), "{bad:?} accepted");
        }
    }

    #[test]
    fn conditions_change_only_what_they_say() {
        let base = RunConfig::load("walk").expect("walk preset");
        for c in conditions() {
            let cfg = c.applied(&base);
            assert_eq!(
                cfg.camera.noise_sigma != base.camera.noise_sigma,
                c.name == "noise6"
            );
            assert_eq!(
                cfg.camera.true_mount() != cfg.camera.nominal_mount(),
                c.name == "mount"
            );
            assert_eq!(!cfg.camera.missing_markers.is_empty(), c.name == "missing");
            assert_eq!(cfg.controller, base.controller);
        }
        assert!(Variant::select(&conditions(), &["bogus".into()], "--condition").is_err());
        assert_eq!(
            Variant::select(&conditions(), &["all".into()], "--condition")
                .expect("all")
                .len(),
            4
        );
    }
}
