//! The `biped` command: experiments (`biped walk`) and, later, the three-process launcher.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use crate::config::RunConfig;
use crate::report::Report;
use crate::runner::{Outcome, Runner};
use crate::svg;

/// Experiments with the paper's humanoid.
#[derive(Debug, Parser)]
#[command(name = "biped", version, about)]
pub struct Args {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// The main job: plant, vision and controller as three processes over iceoryx2.
    Run(crate::launch::RunArgs),
    /// Overlay the pictures of several `biped run` outputs (D = 25 and 50).
    Compare(crate::launch::CompareArgs),
    /// Walk in-process (plant, controller and the ψ source in one loop).
    Walk(WalkArgs),
    /// Stand with τh alone (no τt, no τw, ψd fixed) for a range of K_p.
    Stand(StandArgs),
    /// The walk with vision in the loop beside the same walk with true ψ at the same rate.
    VisionVsTruth(VisionVsTruthArgs),
    /// The gait's tables: each added term switched off in turn, and the robustness variations.
    GaitTable(GaitTableArgs),
}

/// `biped gait-table`.
#[derive(Debug, clap::Args)]
pub struct GaitTableArgs {
    /// Which table: `ablation`, `robustness` or `both`.
    #[arg(long, default_value = "both")]
    pub table: String,
    /// D values, N·m.
    #[arg(long = "d", default_values_t = vec![25.0, 50.0])]
    pub d: Vec<f64>,
    /// Steps per run.
    #[arg(long, default_value_t = 100)]
    pub steps: u32,
    /// A preset name or a TOML config.
    #[arg(long, default_value = "walk")]
    pub config: String,
}

fn gait_table(a: &GaitTableArgs) -> Result<()> {
    use crate::experiments::{ablations, robustness, table};
    let base = RunConfig::load(&a.config)?;
    if a.table == "ablation" || a.table == "both" {
        println!(
            "Each term switched off ({}, {} steps):\n",
            a.config, a.steps
        );
        table(&base, &ablations(), &a.d, a.steps)?;
        println!();
    }
    if a.table == "robustness" || a.table == "both" {
        println!("Robustness ({}, {} steps):\n", a.config, a.steps);
        table(&base, &robustness(), &a.d, a.steps)?;
    }
    if !["ablation", "robustness", "both"].contains(&a.table.as_str()) {
        anyhow::bail!("--table {}: must be ablation, robustness or both", a.table);
    }
    Ok(())
}

/// `biped stand`.
#[derive(Debug, clap::Args)]
pub struct StandArgs {
    /// K_p values to try, N/m (the same along x, y, z).
    #[arg(long, value_delimiter = ',', default_values_t = vec![1000.0, 2000.0, 3000.0, 4000.0, 6000.0, 8000.0, 10000.0, 15000.0, 20000.0, 40000.0])]
    pub kp: Vec<f64>,
    /// Seconds to stand.
    #[arg(long, default_value_t = 30.0)]
    pub seconds: f64,
    /// A preset name or a TOML config (its controller terms are switched off but τh).
    #[arg(long, default_value = "paper")]
    pub config: String,
}

/// The config for standing with τh alone at gain `kp`.
pub fn stand_config(base: &RunConfig, kp: f64, seconds: f64) -> RunConfig {
    let mut cfg = base.clone();
    cfg.controller.kp = [kp; 3];
    cfg.controller.feedforward = false;
    cfg.controller.waist = false;
    cfg.controller.desired_head.speed = 0.0;
    cfg.controller.desired_head.height_offset = 0.0;
    cfg.run.max_time = seconds;
    cfg.run.steps = u32::MAX;
    cfg
}

fn stand(a: &StandArgs) -> Result<()> {
    let base = RunConfig::load(&a.config)?;
    println!(
        "{:>10} {:>8} {:>10} {:>12}  outcome",
        "Kp [N/m]", "stood", "time [s]", "sag [mm]"
    );
    for &kp in &a.kp {
        let cfg = stand_config(&base, kp, a.seconds);
        cfg.validate()?;
        let mut r = Runner::new(&cfg)?;
        let o = r.run(None, |_, _| {})?;
        let why = o.fall.clone().or(o.error.clone());
        println!(
            "{kp:>10} {:>8} {:>10.2} {:>12.1}  {}",
            why.is_none(),
            o.sim_time,
            (o.head_start - o.head_min) * 1000.0,
            why.unwrap_or_else(|| "stood".into())
        );
    }
    Ok(())
}

/// Which walks: the D values, the step limit and the configuration (`biped walk` and
/// `biped vision-vs-truth`).
#[derive(Debug, clap::Args)]
pub struct WalkSelection {
    /// D of Eq. (9), N·m; give it twice (`--d 25 --d 50`) to run both.
    #[arg(long = "d", default_values_t = vec![25.0, 50.0])]
    pub d: Vec<f64>,
    /// Stop after this many steps (overrides the config's `run.steps`).
    #[arg(long)]
    pub steps: Option<u32>,
    /// A preset name (`walk`, the gait; `paper`, the law as printed) or a TOML config file.
    #[arg(long, default_value = "walk")]
    pub config: String,
}

/// `biped vision-vs-truth`.
#[derive(Debug, clap::Args)]
pub struct VisionVsTruthArgs {
    /// The walks.
    #[command(flatten)]
    pub walks: WalkSelection,
    /// Output directory: `d<D>/truth`, `d<D>/vision` and `vision_vs_truth.md`.
    #[arg(long, default_value = "out/vision")]
    pub out: PathBuf,
}

/// One row of the side-by-side table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SideBySide {
    /// D, N·m.
    pub d: f64,
    /// `truth` or `vision`.
    pub source: String,
    /// Forward steps.
    pub steps: u32,
    /// Why it stopped early, if it did.
    pub fall: Option<String>,
    /// Simulated time, s.
    pub sim_time: f64,
    /// Frames with a valid ψ / frames (1 for truth).
    pub psi_valid_share: f64,
    /// Mean and 95th-percentile position error of ψ, mm (0 for truth).
    pub psi_error_mean_mm: f64,
    /// See `psi_error_mean_mm`.
    pub psi_error_p95_mm: f64,
    /// Control periods on a held ψ, and with τh = 0 (ψ too old).
    pub psi_held: u64,
    /// See `psi_held`.
    pub psi_dropped: u64,
}

/// Run the walk for each D with ψ from the true head pose and from the camera, both at the
/// camera rate (`vision.rate_hz`, [`vision::config::CAMERA_RATE_HZ`] if 0), and write the
/// side-by-side table.
pub fn vision_vs_truth(a: &VisionVsTruthArgs) -> Result<Vec<SideBySide>> {
    let mut base = RunConfig::load(&a.walks.config)?;
    if let Some(s) = a.walks.steps {
        base.run.steps = s;
    }
    if base.vision.rate_hz == 0.0 {
        base.vision.rate_hz = vision::config::CAMERA_RATE_HZ;
    }
    let mut rows = Vec::new();
    for &d in &a.walks.d {
        for source in [vision::Source::Truth, vision::Source::Vision] {
            let mut cfg = base.clone();
            cfg.vision.source = source;
            let name = if source == vision::Source::Truth {
                "truth"
            } else {
                "vision"
            };
            let (o, r) = walk_one(&cfg, d, &a.out.join(format!("d{d}")).join(name))?;
            let e = o.psi_errors.clone().unwrap_or_default();
            let u = o.psi_use.unwrap_or_default();
            rows.push(SideBySide {
                d,
                source: name.into(),
                steps: r.steps,
                fall: r.fall_reason.clone(),
                sim_time: o.sim_time,
                psi_valid_share: if e.frames > 0 {
                    e.valid as f64 / e.frames as f64
                } else {
                    1.0
                },
                psi_error_mean_mm: e.position_mean_mm,
                psi_error_p95_mm: e.position_p95_mm,
                psi_held: u.held,
                psi_dropped: u.dropped,
            });
        }
    }
    let mut md = format!(
        "# The walk with ψ from the camera beside true ψ ({}, ψ at {} Hz)\n\n| D | ψ | steps | stopped | simulated s | valid ψ | error mean / p95 mm | held / τh = 0 periods |\n|---|---|---|---|---|---|---|---|\n",
        base.name, base.vision.rate_hz
    );
    for r in &rows {
        md += &format!(
            "| {} | {} | {} | {} | {:.1} | {:.1} % | {:.2} / {:.2} | {} / {} |\n",
            r.d,
            r.source,
            r.steps,
            r.fall.as_deref().unwrap_or("no"),
            r.sim_time,
            100.0 * r.psi_valid_share,
            r.psi_error_mean_mm,
            r.psi_error_p95_mm,
            r.psi_held,
            r.psi_dropped
        );
    }
    std::fs::create_dir_all(&a.out)?;
    let path = a.out.join("vision_vs_truth.md");
    std::fs::write(&path, &md).with_context(|| format!("cannot write {}", path.display()))?;
    std::fs::write(
        a.out.join("vision_vs_truth.json"),
        serde_json::to_string_pretty(&rows)? + "\n",
    )?;
    println!("{md}\ntable: {}", path.display());
    Ok(rows)
}

/// `biped walk`.
#[derive(Debug, clap::Args)]
pub struct WalkArgs {
    /// The walks (several D values are overlaid).
    #[command(flatten)]
    pub walks: WalkSelection,
    /// Output directory.
    #[arg(long, default_value = "out/walk")]
    pub out: PathBuf,
    /// Override `vision.source`: `truth` (the true head pose) or `vision` (the head camera
    /// and the estimator in the loop).
    #[arg(long, value_enum)]
    pub source: Option<vision::node::SourceArg>,
    /// Override `vision.rate_hz`, frames per simulated second (`--source vision` with a rate
    /// of 0 in the config uses 200).
    #[arg(long)]
    pub rate_hz: Option<f64>,
}

/// Run a parsed command line.
pub fn run(args: Args) -> Result<()> {
    match args.command {
        Command::Run(a) => crate::launch::run(&a).map(|_| ()),
        Command::Compare(a) => crate::launch::compare(&a),
        Command::Walk(w) => walk(&w),
        Command::VisionVsTruth(a) => vision_vs_truth(&a).map(|_| ()),
        Command::Stand(a) => stand(&a),
        Command::GaitTable(a) => gait_table(&a),
    }
}

/// One D: run, write the log, report and pictures into `dir`. Returns the outcome and report.
pub fn walk_one(cfg: &RunConfig, d: f64, dir: &Path) -> Result<(Outcome, Report)> {
    let mut cfg = cfg.clone();
    cfg.controller.d = d;
    cfg.validate()?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut runner = Runner::new(&cfg)?;
    let outcome = runner.run(Some(dir), |s, steps| {
        eprint!(
            "\r  D = {d}: t = {:6.1} s, {steps} steps, support {}   ",
            s.t,
            s.support.name()
        );
    })?;
    eprintln!();
    let report = Report::new(&cfg.name, d, &outcome, cfg.run.steady_after_switches);
    let path = dir.join("report.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    write_pictures(
        dir,
        &[(d, &outcome)],
        cfg.run.frame_rate,
        report.steady_from_s,
    )?;
    std::fs::write(
        dir.join("gait.svg"),
        svg::strobe(
            &outcome.frames,
            (cfg.run.frame_rate / 4.0).max(1.0) as usize,
        ),
    )?;
    std::fs::write(
        dir.join("gait.html"),
        svg::animation(
            &format!("{} D = {d}", cfg.name),
            &outcome.frames,
            cfg.run.frame_rate,
        ),
    )?;
    Ok((outcome, report))
}

const COLORS: [&str; 4] = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd"];

/// Phase portraits (Figs. 4–6) and step lengths (Fig. 7) of one or more runs, overlaid.
pub fn write_pictures(
    dir: &Path,
    runs: &[(f64, &Outcome)],
    _fps: f64,
    steady_from: f64,
) -> Result<()> {
    let portraits = [
        ("phase_waist.svg", "Waist joint 8 (Fig. 4)", 0usize),
        (
            "phase_shoulder_right.svg",
            "Right shoulder joint 11 (Fig. 5)",
            1,
        ),
        (
            "phase_shoulder_left.svg",
            "Left shoulder joint 14 (Fig. 6)",
            2,
        ),
    ];
    for (file, title, which) in portraits {
        let lines: Vec<svg::Line> = runs
            .iter()
            .enumerate()
            .map(|(k, (d, o))| {
                let s = [&o.waist, &o.shoulder_right, &o.shoulder_left][which];
                let from = if runs.len() == 1 { steady_from } else { 0.0 };
                let points =
                    s.t.iter()
                        .zip(s.q.iter().zip(&s.qd))
                        .filter(|(t, _)| **t >= from)
                        .map(|(_, (q, v))| (*q, *v))
                        .collect();
                svg::Line {
                    name: format!("D = {d} N·m"),
                    color: COLORS[k % 4],
                    points,
                    markers: false,
                }
            })
            .collect();
        std::fs::write(
            dir.join(file),
            svg::plot(title, "angle [rad]", "angular velocity [rad/s]", &lines),
        )?;
    }
    let lines: Vec<svg::Line> = runs
        .iter()
        .enumerate()
        .map(|(k, (d, o))| svg::Line {
            name: format!("D = {d} N·m"),
            color: COLORS[k % 4],
            points: o
                .step_lengths
                .iter()
                .enumerate()
                .map(|(i, l)| ((i + 1) as f64, *l))
                .collect(),
            markers: true,
        })
        .collect();
    std::fs::write(
        dir.join("step_lengths.svg"),
        svg::plot("Step length (Fig. 7)", "step", "step length [m]", &lines),
    )?;
    Ok(())
}

fn walk(w: &WalkArgs) -> Result<()> {
    let mut cfg = RunConfig::load(&w.walks.config)?;
    if let Some(s) = w.walks.steps {
        cfg.run.steps = s;
    }
    if let Some(s) = w.source {
        cfg.vision.source = s.into();
        cfg.vision.fill_camera_rate();
    }
    if let Some(r) = w.rate_hz {
        cfg.vision.rate_hz = r;
    }
    for d in &w.walks.d {
        if !d.is_finite() {
            anyhow::bail!("--d {d}: must be finite");
        }
    }
    let single = w.walks.d.len() == 1;
    let mut runs = Vec::new();
    for &d in &w.walks.d {
        let dir = if single {
            w.out.clone()
        } else {
            w.out.join(format!("d{d}"))
        };
        let (o, r) = walk_one(&cfg, d, &dir)?;
        println!(
            "D = {d}: {} steps, {}; {:.1} s simulated in {:.2} s ({:.0}x real time)",
            r.steps,
            r.fall_reason
                .as_deref()
                .map_or("did not fall".to_string(), |f| format!("stopped: {f}")),
            r.sim_time_s,
            r.wall_time_s,
            r.speed_x_real_time
        );
        if let Some(e) = &r.psi_errors {
            println!("  ψ from the camera: {}", e.line());
        }
        if let Some(u) = &r.psi_use {
            println!("  ψ used: {}", u.line());
        }
        if let Some(e) = &r.psi_used_errors {
            println!(
                "  ψ used by the controller against the truth: {}",
                e.error_line()
            );
        }
        println!("  report   {}", dir.join("report.json").display());
        println!("  log      {}", dir.join("log.csv").display());
        println!("  pictures {}/{{phase_waist,phase_shoulder_right,phase_shoulder_left,step_lengths,gait}}.svg, gait.html", dir.display());
        runs.push((d, o));
    }
    if !single {
        let refs: Vec<(f64, &Outcome)> = runs.iter().map(|(d, o)| (*d, o)).collect();
        write_pictures(&w.out, &refs, cfg.run.frame_rate, 0.0)?;
        println!("overlaid pictures: {}/{{phase_waist,phase_shoulder_right,phase_shoulder_left,step_lengths}}.svg", w.out.display());
    }
    Ok(())
}
