//! `biped walk`: the walk in-process (plant, controller and the ψ source in one loop), one
//! run per D, each with its log, report and pictures; and the pictures of several runs
//! overlaid (also used by the launcher of the main job).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::config::RunConfig;
use crate::report::Report;
use crate::runner::{Outcome, Runner};
use crate::svg;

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
    /// Set a config key, `section.key=value` (TOML value syntax); repeatable.
    #[arg(long = "set")]
    pub set: Vec<String>,
}

impl WalkSelection {
    /// The configuration: the preset or file, `--set` applied, `--steps` if given.
    pub fn config(&self) -> Result<RunConfig> {
        let mut cfg = RunConfig::load_set(&self.config, &self.set)?;
        if let Some(s) = self.steps {
            cfg.run.steps = s;
        }
        Ok(cfg)
    }
}

/// `--source`: where ψ comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SourceArg {
    /// The plant's motion capture: the true head pose, no camera.
    Truth,
    /// The head camera (rendered by the plant) and the estimator (the vision process).
    Vision,
}

impl From<SourceArg> for vision::Source {
    fn from(s: SourceArg) -> Self {
        match s {
            SourceArg::Truth => vision::Source::Truth,
            SourceArg::Vision => vision::Source::Vision,
        }
    }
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
    /// Override `camera.source`: `truth` (the true head pose) or `vision` (the head camera
    /// and the estimator in the loop).
    #[arg(long, value_enum)]
    pub source: Option<SourceArg>,
    /// Override `camera.rate_hz`, frames per simulated second (`--source vision` with a rate
    /// of 0 in the config uses 200).
    #[arg(long)]
    pub rate_hz: Option<f64>,
}

/// One D: run, write the log, report and pictures into `dir`. Returns the outcome and report.
pub fn walk_one(cfg: &RunConfig, d: f64, dir: &Path) -> Result<(Outcome, Report)> {
    let mut cfg = cfg.clone();
    cfg.controller.vla.d = d;
    cfg.validate()?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    // The report takes its space now: a log that fills the disk does not take it.
    let path = dir.join("report.json");
    common::outfile::reserve(&path, common::outfile::SUMMARY_BYTES)
        .with_context(|| format!("cannot reserve {}", path.display()))?;
    let mut runner = Runner::new(&cfg)?;
    let outcome = runner.run(Some(dir), |s, steps| {
        eprint!(
            "\r  D = {d}: t = {:6.1} s, {steps} steps, support {}   ",
            s.t,
            s.support.name()
        );
    })?;
    eprintln!();
    let mut report = Report::new(&cfg.name, d, &outcome, cfg.run.steady_after_switches);
    report.psi_source = match cfg.camera.source {
        vision::Source::Vision => "vision",
        vision::Source::Truth => "truth",
    }
    .into();
    common::outfile::write(&path, serde_json::to_string_pretty(&report)? + "\n")?;
    let pictures = write_pictures(
        dir,
        &[(d, &outcome)],
        cfg.run.frame_rate,
        report.steady_from_s,
    )
    .and_then(|()| {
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
                &crate::runner::box_sizes(runner.plant.humanoid()),
                cfg.run.frame_rate,
            ),
        )?;
        Ok(())
    });
    pictures_written(pictures)?;
    Ok((outcome, report))
}

/// The pictures of a run are its last output: a full disk leaves them out (said, and the run
/// still succeeds: its report and logs are written); any other failure is an error.
pub fn pictures_written(r: Result<()>) -> Result<()> {
    match r {
        Err(e)
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.raw_os_error() == Some(28))
            }) =>
        {
            eprintln!("biped: pictures not written (the disk is full): {e:#}");
            Ok(())
        }
        r => r,
    }
}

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
                let from = if runs.len() == 1 { steady_from } else { 0.0 };
                let points = o.portraits()[which].portrait(from, f64::INFINITY).collect();
                svg::Line {
                    name: format!("D = {d} N·m"),
                    color: svg::RUN_COLORS[k % svg::RUN_COLORS.len()],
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
            color: svg::RUN_COLORS[k % svg::RUN_COLORS.len()],
            points: o.step_points(),
            markers: true,
        })
        .collect();
    std::fs::write(
        dir.join("step_lengths.svg"),
        svg::plot("Step length (Fig. 7)", "step", "step length [m]", &lines),
    )?;
    Ok(())
}

/// `biped walk`.
pub fn run(w: &WalkArgs) -> Result<()> {
    let mut cfg = w.walks.config()?;
    if let Some(s) = w.source {
        cfg.camera.source = s.into();
        cfg.camera.fill_camera_rate();
    }
    if let Some(r) = w.rate_hz {
        cfg.camera.rate_hz = r;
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
        println!("  wall time: {}", r.budget.line());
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
        if cfg.run.log {
            println!(
                "  logs     {}, {} (biped export --csv turns them into CSV)",
                dir.join("run.mcap").display(),
                dir.join("controller.mcap").display()
            );
        } else {
            println!("  no logs (run.log = false)");
        }
        println!("  pictures {}/{{phase_waist,phase_shoulder_right,phase_shoulder_left,step_lengths,gait}}.svg, gait.html", dir.display());
        runs.push((d, o));
    }
    if !single {
        let refs: Vec<(f64, &Outcome)> = runs.iter().map(|(d, o)| (*d, o)).collect();
        pictures_written(write_pictures(&w.out, &refs, cfg.run.frame_rate, 0.0))?;
        println!("overlaid pictures: {}/{{phase_waist,phase_shoulder_right,phase_shoulder_left,step_lengths}}.svg", w.out.display());
    }
    Ok(())
}
