//! `biped run`: the main job. Starts the three processes (`plant`, `vision`, `controller`) as
//! separate OS processes on a fresh iceoryx2 domain, hands them the same resolved config,
//! waits for the plant to finish the run, stops the others by PID, then writes the report,
//! the pictures and the merged timing report from what the processes wrote.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use common::timing::{table, Summary as Hist};
use plant::Humanoid;

use crate::analysis::outcome_from_log;
use crate::cli::write_pictures;
use crate::config::RunConfig;
use crate::report::Report;
use crate::svg;

/// `biped run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// A preset name (`walk`, `paper`) or a TOML config file.
    #[arg(long, default_value = "walk")]
    pub config: String,
    /// D of Eq. (9), N·m (overrides `controller.d`).
    #[arg(long)]
    pub d: Option<f64>,
    /// Stop after this many steps (overrides `run.steps`).
    #[arg(long)]
    pub steps: Option<u32>,
    /// Stop after this much simulated time, s (overrides `run.max_time`).
    #[arg(long)]
    pub max_time: Option<f64>,
    /// Lockstep (deterministic, as fast as possible) or real time (1 kHz wall clock).
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: plant::node::Mode,
    /// The controller: the VLA law or the posture hold.
    #[arg(long, value_enum, default_value = "vla")]
    pub law: controller::node::Law,
    /// Override `vision.source`: `truth` or `vision` (the head camera in the loop; a rate of
    /// 0 in the config becomes 200 Hz).
    #[arg(long, value_enum)]
    pub source: Option<vision::node::SourceArg>,
    /// Output directory.
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
}

/// A binary of this workspace next to the running one.
pub fn sibling(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot find the running executable")?;
    let dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    let dir = if dir.ends_with("deps") {
        dir.parent().map(Path::to_path_buf).unwrap_or(dir)
    } else {
        dir
    };
    let p = dir.join(name);
    if !p.is_file() {
        bail!("the `{name}` binary is missing next to `biped` ({}): build the workspace (`cargo build --release`)", p.display());
    }
    Ok(p)
}

struct Child2 {
    name: &'static str,
    child: Child,
}

impl Child2 {
    fn stop(&mut self) {
        if let Ok(Some(_)) = self.child.try_wait() {
            return;
        }
        // SAFETY: kill(2) on our own child's PID.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(5) {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        eprintln!("biped: {} did not stop on SIGTERM; killing it", self.name);
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Child2 {
    fn drop(&mut self) {
        self.stop();
    }
}

fn spawn(name: &'static str, args: &[String], dir: &Path) -> Result<Child2> {
    let err = std::fs::File::create(dir.join(format!("{name}.log")))?;
    let child = Command::new(sibling(name)?)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(err)
        .spawn()
        .with_context(|| format!("cannot start {name}"))?;
    Ok(Child2 { name, child })
}

/// The outcome of a finished three-process run in `dir`: the plant's `log.csv` for the series
/// and frames, its `summary.json` for the counts, the fall and the wall time.
pub fn outcome_of(dir: &Path, frame_rate: f64, wall: f64) -> Result<crate::runner::Outcome> {
    let path = dir.join("summary.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let summary: serde_json::Value = serde_json::from_str(&text)?;
    let humanoid = Humanoid::default_model()?;
    let mut o = outcome_from_log(&dir.join("log.csv"), &humanoid, frame_rate)?;
    o.wall_time = summary["wall_time_s"].as_f64().unwrap_or(wall);
    o.fall = summary["fall"].as_str().map(String::from);
    o.error = summary["error"].as_str().map(String::from);
    o.clamped = summary["clamped_torques"].as_u64().unwrap_or(0);
    // The plant's own count (the log's last row precedes the last step's switch).
    o.steps = summary["steps"].as_u64().unwrap_or(u64::from(o.steps)) as u32;
    o.switches = summary["switches"]
        .as_u64()
        .unwrap_or(u64::from(o.switches)) as u32;
    let floats = |k: &str| {
        summary[k]
            .as_array()
            .map(|a| a.iter().filter_map(|v| v.as_f64()).collect::<Vec<f64>>())
    };
    if let (Some(l), Some(t)) = (floats("step_lengths"), floats("switch_times")) {
        (o.step_lengths, o.switch_times) = (l, t);
    }
    Ok(o)
}

/// `biped compare`.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// Run directories written by `biped run` (each has config.toml, log.csv, summary.json).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Where the overlaid pictures go.
    #[arg(long)]
    pub out: PathBuf,
}

/// Overlay the phase portraits and step lengths of several runs (e.g. D = 25 and D = 50).
pub fn compare(a: &CompareArgs) -> Result<()> {
    let mut runs = vec![];
    for dir in &a.runs {
        let cfg = RunConfig::load(&dir.join("config.toml").to_string_lossy())?;
        runs.push((cfg.controller.d, outcome_of(dir, cfg.run.frame_rate, 0.0)?));
    }
    let refs: Vec<(f64, &crate::runner::Outcome)> = runs.iter().map(|(d, o)| (*d, o)).collect();
    std::fs::create_dir_all(&a.out)?;
    write_pictures(&a.out, &refs, 30.0, 0.0)?;
    println!("overlaid pictures: {}/{{phase_waist,phase_shoulder_right,phase_shoulder_left,step_lengths}}.svg", a.out.display());
    Ok(())
}

/// Run the three processes and write everything; returns the report.
pub fn run(a: &RunArgs) -> Result<Report> {
    let mut cfg = RunConfig::load(&a.config)?;
    if let Some(d) = a.d {
        cfg.controller.d = d;
    }
    if let Some(s) = a.steps {
        cfg.run.steps = s;
    }
    if let Some(t) = a.max_time {
        cfg.run.max_time = t;
    }
    if let Some(s) = a.source {
        cfg.vision.source = s.into();
        cfg.vision.fill_camera_rate();
    }
    cfg.validate()?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let cfg_path = a.out.join("config.toml");
    std::fs::write(&cfg_path, cfg.to_toml()?)?;
    let c = cfg_path.to_string_lossy().to_string();
    let out = a.out.to_string_lossy().to_string();
    let domain = format!("run-{}", std::process::id());
    let mode = match a.mode {
        plant::node::Mode::Lockstep => "lockstep",
        plant::node::Mode::Realtime => "realtime",
    };
    let law = match a.law {
        controller::node::Law::Vla => "vla",
        controller::node::Law::Posture => "posture",
    };
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let psi_wait = if a.mode == plant::node::Mode::Lockstep {
        "200"
    } else {
        "0"
    };
    eprintln!("biped: starting plant, vision and controller on domain `{domain}` ({mode}); logs in {out}/*.log");
    let t0 = Instant::now();
    let mut plant = spawn(
        "plant",
        &s(&[
            "run", "--config", &c, "--domain", &domain, "--mode", mode, "--out", &out,
        ]),
        &a.out,
    )?;
    let mut vision = spawn(
        "vision",
        &s(&["run", "--config", &c, "--domain", &domain]),
        &a.out,
    )?;
    let mut control = spawn(
        "controller",
        &s(&[
            "run",
            "--config",
            &c,
            "--domain",
            &domain,
            "--law",
            law,
            "--psi-wait-ms",
            psi_wait,
            "--out",
            &out,
        ]),
        &a.out,
    )?;
    let mut last_progress = Instant::now();
    let status = loop {
        if let Some(st) = plant.child.try_wait()? {
            break st;
        }
        for p in [&mut vision, &mut control] {
            if let Some(st) = p.child.try_wait()? {
                if !st.success() {
                    let log = std::fs::read_to_string(a.out.join(format!("{}.log", p.name)))
                        .unwrap_or_default();
                    eprintln!("biped: {} exited with {st}:\n{log}", p.name);
                }
            }
        }
        if last_progress.elapsed() > Duration::from_secs(2) {
            // The plant's newest progress line (it prints one every 2 s of wall time).
            let log = std::fs::read_to_string(a.out.join("plant.log")).unwrap_or_default();
            if let Some(line) = log.lines().rev().find(|l| l.starts_with("plant: t =")) {
                eprint!("\r  {line}      ");
            }
            last_progress = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    eprintln!();
    control.stop();
    vision.stop();
    let wall = t0.elapsed().as_secs_f64();
    if !status.success() {
        let log = std::fs::read_to_string(a.out.join("plant.log")).unwrap_or_default();
        bail!("the plant exited with {status}; its log:\n{log}");
    }
    // Timing: the plant's and the controller's histograms in one file.
    let read = |f: &str| -> Result<std::collections::BTreeMap<String, Hist>> {
        let p = a.out.join(f);
        Ok(serde_json::from_str(
            &std::fs::read_to_string(&p).with_context(|| format!("cannot read {}", p.display()))?,
        )?)
    };
    let (tp, tc) = (
        read("timing_plant.json")?,
        read("timing_controller.json").unwrap_or_default(),
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.out.join("summary.json"))?)?;
    let timing = serde_json::json!({
        "mode": mode,
        "plant": tp,
        "controller": tc,
        "deadline_misses": summary["deadline_misses"],
        "periods": summary["periods"],
        "fallback_periods": summary["fallback_periods"],
        "rejected_torques": summary["rejected_torques"],
    });
    std::fs::write(
        a.out.join("timing.json"),
        serde_json::to_string_pretty(&timing)? + "\n",
    )?;
    // Report and pictures from the plant's log.
    let o = outcome_of(&a.out, cfg.run.frame_rate, wall)?;
    let report = Report::new(
        &cfg.name,
        cfg.controller.d,
        &o,
        cfg.run.steady_after_switches,
    );
    std::fs::write(
        a.out.join("report.json"),
        serde_json::to_string_pretty(&report)? + "\n",
    )?;
    write_pictures(
        &a.out,
        &[(cfg.controller.d, &o)],
        cfg.run.frame_rate,
        report.steady_from_s,
    )?;
    std::fs::write(
        a.out.join("gait.svg"),
        svg::strobe(&o.frames, (cfg.run.frame_rate / 4.0).max(1.0) as usize),
    )?;
    std::fs::write(
        a.out.join("gait.html"),
        svg::animation(
            &format!("{} D = {} (three processes)", cfg.name, cfg.controller.d),
            &o.frames,
            cfg.run.frame_rate,
        ),
    )?;

    println!("plant timing (µs):\n{}", table(&tp));
    if !tc.is_empty() {
        println!("controller timing (µs):\n{}", table(&tc));
    }
    println!(
        "D = {}: {} steps, {}; {:.1} s simulated in {:.2} s ({:.1}x real time), {} deadline misses, {} fallback periods",
        cfg.controller.d,
        report.steps,
        report.fall_reason.as_deref().map_or("did not fall".to_string(), |f| format!("stopped: {f}")),
        report.sim_time_s,
        report.wall_time_s,
        report.speed_x_real_time,
        summary["deadline_misses"],
        summary["fallback_periods"]
    );
    println!("  report   {}", a.out.join("report.json").display());
    println!("  timing   {}", a.out.join("timing.json").display());
    println!(
        "  log      {} (plant), {} (controller)",
        a.out.join("log.csv").display(),
        a.out.join("controller.csv").display()
    );
    println!("  pictures {}/{{phase_waist,phase_shoulder_right,phase_shoulder_left,step_lengths,gait}}.svg, gait.html", a.out.display());
    Ok(report)
}
