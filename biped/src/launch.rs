//! `biped run`: the main job. Starts the three processes (`plant`, `vision`, `controller`) as
//! separate OS processes on a fresh iceoryx2 domain, hands them the same resolved config,
//! waits for the plant to finish the run, stops the others by PID, then writes the report,
//! the pictures and the merged timing report from what the processes wrote.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use ipc::timing::{table, Summary as Hist};
use model::Humanoid;

use crate::analysis::outcome_from_log;
use crate::config::RunConfig;
use crate::report::Report;
use crate::svg;
use crate::walk::write_pictures;

/// `biped run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// A preset name (`walk`, `paper`) or a TOML config file.
    #[arg(long, default_value = "walk")]
    pub config: String,
    /// D of Eq. (9), N·m (overrides `controller.vla.d`).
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
    /// The control law by name, overriding `[controller] law` (laws: vla, stand, posture).
    #[arg(long)]
    pub law: Option<String>,
    /// Where ψ comes from: `vision` (the plant renders the head camera's frames, the vision
    /// process estimates ψ from them; a rate of 0 in the config becomes 200 Hz) or `truth`
    /// (the plant's motion capture, no vision process).
    #[arg(long, value_enum, default_value = "vision")]
    pub source: crate::walk::SourceArg,
    /// Output directory.
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
    /// The iceoryx2 domain the processes share (default `run-{pid}`): name it to attach
    /// `iox2 service hz {domain}/plant/state` or another observer to the run.
    #[arg(long)]
    pub domain: Option<String>,
    /// Set a config key, `section.key=value` (TOML value syntax); repeatable.
    #[arg(long = "set")]
    pub set: Vec<String>,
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
    /// Waits up to `grace` for the process to exit by itself, then stops it.
    fn stop_after(&mut self, grace: Duration) {
        let t0 = Instant::now();
        while t0.elapsed() < grace {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        self.stop();
    }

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
    // Its lines find their space on a disk that a log fills up later.
    common::outfile::preallocate(&err, common::outfile::STDERR_BYTES);
    let child = Command::new(sibling(name)?)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(err)
        .spawn()
        .with_context(|| format!("cannot start {name}"))?;
    Ok(Child2 { name, child })
}

/// The outcome of a finished three-process run of `cfg` in `dir`: the plant's `run.mcap` for
/// the series, the frames and (ψ from the camera) ψ's errors against the truth, its
/// `summary.json` for the counts, the fall and the wall time. With `run.log` false (the run
/// wrote no log) the series, frames and errors are empty.
pub fn outcome_of(dir: &Path, cfg: &RunConfig, wall: f64) -> Result<crate::runner::Outcome> {
    let path = dir.join("summary.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let summary: serde_json::Value = serde_json::from_str(&text)?;
    let mut o = if cfg.run.log {
        let humanoid = Humanoid::default_model()?;
        let camera = cfg.camera.source == vision::Source::Vision;
        let target = cfg.scene.target_pose();
        let mut o = outcome_from_log(
            &dir.join("run.mcap"),
            &humanoid,
            cfg.run.frame_rate,
            camera.then_some(&target),
        )?;
        if let (Some(e), Some(frames)) = (&mut o.psi_errors, summary["camera_frames"].as_u64()) {
            e.frames_lost = frames.saturating_sub(e.frames);
        }
        o
    } else {
        let mut o = crate::runner::Outcome::empty();
        o.sim_time = summary["sim_time_s"].as_f64().unwrap_or(0.0);
        o
    };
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

/// Overlay the phase portraits and step lengths of several runs (e.g. D = 25 and D = 50);
/// when the runs are the paper's D = 25 and 50, also set them beside the paper's Section 5
/// (the twelve values, their growth, the step period and the step lengths, each target held
/// or not): printed, and written as `section5.md`, `section5.json` and `section5.svg` in
/// `--out`, with the paper's boxes drawn on Figs. 4–7 in `--out/section5/`.
pub fn compare(a: &CompareArgs) -> Result<()> {
    use crate::experiments::section5::{self, DSet, Walk};
    let (mut cfgs, mut outcomes) = (vec![], vec![]);
    for dir in &a.runs {
        let cfg = RunConfig::load(&dir.join("config.toml").to_string_lossy())?;
        if !dir.join("run.mcap").is_file() {
            bail!(
                "{}: no run.mcap (the run was made with run.log = false)",
                dir.display()
            );
        }
        outcomes.push(outcome_of(dir, &cfg, 0.0)?);
        cfgs.push(cfg);
    }
    let refs: Vec<(f64, &crate::runner::Outcome)> = cfgs
        .iter()
        .zip(&outcomes)
        .map(|(c, o)| (c.controller.vla.d, o))
        .collect();
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    write_pictures(&a.out, &refs, 30.0, 0.0)?;
    println!("overlaid pictures: {}/{{phase_waist,phase_shoulder_right,phase_shoulder_left,step_lengths}}.svg", a.out.display());
    let ds: Vec<f64> = cfgs.iter().map(|c| c.controller.vla.d).collect();
    if ds != section5::PAPER_D {
        return Ok(());
    }
    let sets: Vec<DSet> = cfgs
        .iter()
        .zip(&outcomes)
        .map(|(c, o)| {
            let r = Report::new(&c.name, c.controller.vla.d, o, c.run.steady_after_switches);
            DSet::new(c.controller.vla.d, vec![Walk::new(c, r, o)])
        })
        .collect();
    let cfg = &cfgs[0];
    let source = match cfg.camera.source {
        vision::Source::Vision => "vision",
        vision::Source::Truth => "truth",
    };
    section5::write_figures(&a.out.join("section5"), &sets, &outcomes, source)?;
    let c = section5::Comparison::new(
        source,
        &cfg.name,
        sets,
        section5::twist_limit()?,
        cfg.run.steps,
    );
    let md = c.markdown();
    println!("\nThe paper's Section 5 beside this run's:\n\n{md}");
    std::fs::write(a.out.join("section5.md"), &md)?;
    std::fs::write(a.out.join("section5.svg"), c.ratio_plot())?;
    std::fs::write(
        a.out.join("section5.json"),
        serde_json::to_string_pretty(&c)? + "\n",
    )?;
    println!(
        "{} of {} Section 5 targets held; the table: {}, its pictures: {}/{{phase_waist,phase_shoulder_right,phase_shoulder_left,step_lengths}}.svg",
        c.checks.iter().filter(|k| k.ok).count(),
        c.checks.len(),
        a.out.join("section5.md").display(),
        a.out.join("section5").display()
    );
    Ok(())
}

/// Run the three processes and write everything; returns the report.
pub fn run(a: &RunArgs) -> Result<Report> {
    let mut cfg = RunConfig::load_set(&a.config, &a.set)?;
    if let Some(d) = a.d {
        cfg.controller.vla.d = d;
    }
    if let Some(law) = &a.law {
        cfg.controller.law.clone_from(law);
    }
    if let Some(s) = a.steps {
        cfg.run.steps = s;
    }
    if let Some(t) = a.max_time {
        cfg.run.max_time = t;
    }
    cfg.camera.source = a.source.into();
    cfg.camera.fill_camera_rate();
    cfg.estimator.threads = cfg
        .estimator
        .resolved_threads(a.mode == plant::node::Mode::Realtime);
    let camera = cfg.camera.source == vision::Source::Vision;
    cfg.validate()?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    // The end-of-run files take their space now: a log that fills the disk does not take it.
    for (f, bytes) in [
        ("report.json", common::outfile::SUMMARY_BYTES),
        ("timing.json", common::outfile::TIMING_BYTES),
    ] {
        let p = a.out.join(f);
        common::outfile::reserve(&p, bytes)
            .with_context(|| format!("cannot reserve {}", p.display()))?;
    }
    let cfg_path = a.out.join("config.toml");
    std::fs::write(&cfg_path, cfg.to_toml()?)?;
    let c = cfg_path.to_string_lossy().to_string();
    let out = a.out.to_string_lossy().to_string();
    let domain = a
        .domain
        .clone()
        .unwrap_or_else(|| format!("run-{}", std::process::id()));
    ipc::service::Domain::new(&domain).with_context(|| format!("--domain {domain}"))?;
    let mode = a.mode.name();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    // Real time: the peers ask for SCHED_FIFO below the plant's 50 (controller 45, vision 40,
    // the plant's camera thread 40), so that other load on the machine cannot delay them.
    let rt = |p: &'static str| {
        if a.mode == plant::node::Mode::Realtime {
            p
        } else {
            "0"
        }
    };
    let psi_wait = if a.mode == plant::node::Mode::Lockstep {
        "200"
    } else {
        "0"
    };
    eprintln!(
        "biped: starting plant, {}controller on domain `{domain}` ({mode}, ψ from {}); logs in {out}/*.log",
        if camera { "vision and " } else { "" },
        if camera { "the camera" } else { "the motion capture" }
    );
    let t0 = Instant::now();
    let mut plant = spawn(
        "plant",
        &s(&[
            "run", "--config", &c, "--domain", &domain, "--mode", mode, "--out", &out,
        ]),
        &a.out,
    )?;
    let mut vision = if camera {
        Some(spawn(
            "vision",
            &s(&[
                "run",
                "--config",
                &c,
                "--domain",
                &domain,
                "--out",
                &out,
                "--once",
                "--rt-priority",
                rt("40"),
            ]),
            &a.out,
        )?)
    } else {
        None
    };
    let mut control = spawn(
        "controller",
        &s(&[
            "run",
            "--config",
            &c,
            "--domain",
            &domain,
            "--psi-wait-ms",
            psi_wait,
            "--out",
            &out,
            "--once",
            "--rt-priority",
            rt("45"),
        ]),
        &a.out,
    )?;
    let mut last_progress = Instant::now();
    let status = loop {
        if let Some(st) = plant.child.try_wait()? {
            break st;
        }
        for p in vision.iter_mut().chain([&mut control]) {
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
    // The peers exit by themselves at the plant's last state (`--once`); give them a moment.
    control.stop_after(Duration::from_secs(2));
    if let Some(v) = &mut vision {
        v.stop_after(Duration::from_secs(2));
    }
    let wall = t0.elapsed().as_secs_f64();
    if !status.success() {
        let log = std::fs::read_to_string(a.out.join("plant.log")).unwrap_or_default();
        bail!("the plant exited with {status}; its log:\n{log}");
    }
    // Timing: every process's histograms in one file, and the vision path hop by hop.
    let read = |f: &str| -> std::collections::BTreeMap<String, Hist> {
        std::fs::read_to_string(a.out.join(f))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default()
    };
    let (tp, tv, tc) = (
        read("timing_plant.json"),
        read("timing_vision.json"),
        read("timing_controller.json"),
    );
    if tp.is_empty() {
        bail!(
            "the plant wrote no timing_plant.json in {}",
            a.out.display()
        );
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.out.join("summary.json"))?)?;
    let pick = |m: &std::collections::BTreeMap<String, Hist>, k: &str| m.get(k).copied();
    let vision_path = serde_json::json!({
        "state_to_frame_rendered": pick(&tp, "state_to_frame_rendered"),
        "camera_render": pick(&tp, "camera_render"),
        "frame_rendered_to_published": pick(&tp, "frame_rendered_to_published"),
        "frame_published_to_vision": pick(&tv, "frame_published_to_vision"),
        "estimate": pick(&tv, "estimate"),
        "frame_published_to_psi_published": pick(&tv, "frame_published_to_psi_published"),
        "capture_to_psi_published": pick(&tv, "capture_to_psi_published"),
        "psi_to_controller": pick(&tc, "psi_to_controller"),
        "psi_age_when_used": pick(&tc, "psi_age_when_used"),
    });
    let timing = serde_json::json!({
        "mode": mode,
        "psi_source": summary["psi_source"],
        "plant": tp,
        "vision": tv,
        "controller": tc,
        "vision_path": vision_path,
        "camera_frames": summary["camera_frames"],
        "camera_frames_dropped": summary["camera_frames_dropped"],
        "deadline_misses": summary["deadline_misses"],
        "overruns": summary["overruns"],
        "drift_s": summary["drift_s"],
        "periods": summary["periods"],
        "fallback_periods": summary["fallback_periods"],
        "rejected_torques": summary["rejected_torques"],
    });
    common::outfile::write(
        &a.out.join("timing.json"),
        serde_json::to_string_pretty(&timing)? + "\n",
    )?;
    // Report and pictures from the plant's log.
    let logged = cfg.run.log;
    let o = outcome_of(&a.out, &cfg, wall)?;
    let mut report = Report::new(
        &cfg.name,
        cfg.controller.vla.d,
        &o,
        cfg.run.steady_after_switches,
    );
    report.psi_source = summary["psi_source"]
        .as_str()
        .unwrap_or_default()
        .to_owned();
    report.camera_frames = summary["camera_frames"].as_u64();
    report.drift_s = summary["drift_s"].as_f64();
    report.budget = three_process_budget(&summary, &tp, &tc, &tv);
    common::outfile::write(
        &a.out.join("report.json"),
        serde_json::to_string_pretty(&report)? + "\n",
    )?;
    if logged {
        let pictures = write_pictures(
            &a.out,
            &[(cfg.controller.vla.d, &o)],
            cfg.run.frame_rate,
            report.steady_from_s,
        )
        .and_then(|()| {
            std::fs::write(
                a.out.join("gait.svg"),
                svg::strobe(&o.frames, (cfg.run.frame_rate / 4.0).max(1.0) as usize),
            )?;
            std::fs::write(
                a.out.join("gait.html"),
                svg::animation(
                    &format!(
                        "{} D = {} (three processes)",
                        cfg.name, cfg.controller.vla.d
                    ),
                    &o.frames,
                    &crate::runner::box_sizes(&Humanoid::default_model()?),
                    cfg.run.frame_rate,
                ),
            )?;
            Ok(())
        });
        crate::walk::pictures_written(pictures)?;
    }

    println!("plant timing (µs):\n{}", table(&tp));
    if !tv.is_empty() {
        println!("vision timing (µs):\n{}", table(&tv));
    }
    if !tc.is_empty() {
        println!("controller timing (µs):\n{}", table(&tc));
    }
    println!(
        "D = {}, ψ from {}: {} steps, {}; {:.1} s simulated in {:.2} s ({:.1}x real time), {} camera frames, {} deadline misses, {} fallback periods",
        cfg.controller.vla.d,
        report.psi_source,
        report.steps,
        report.fall_reason.as_deref().map_or("did not fall".to_string(), |f| format!("stopped: {f}")),
        report.sim_time_s,
        report.wall_time_s,
        report.speed_x_real_time,
        summary["camera_frames"],
        summary["deadline_misses"],
        summary["fallback_periods"]
    );
    if let Some(e) = &report.psi_errors {
        println!(
            "  ψ against the truth (evaluation only): {}, {} frames lost",
            e.line(),
            e.frames_lost
        );
    }
    println!("  report   {}", a.out.join("report.json").display());
    println!("  timing   {}", a.out.join("timing.json").display());
    if logged {
        println!(
            "  logs     {} (plant: states, torques, ψ, events, link poses), {} (controller's terms); \
             `biped export --csv` writes log.csv, psi.csv, controller.csv",
            a.out.join("run.mcap").display(),
            a.out.join("controller.mcap").display()
        );
        println!("  pictures {}/{{phase_waist,phase_shoulder_right,phase_shoulder_left,step_lengths,gait}}.svg, gait.html", a.out.display());
    } else {
        println!(
            "  no logs and no pictures (run.log = false): the report holds the plant's counts only"
        );
    }
    Ok(report)
}

/// The budget of a three-process run: the plant's loop (its `summary.json`), its time waiting
/// for the peers split by what the peers measured on their side (the controller's compute,
/// the camera's render, the estimate; in lockstep they are on the loop's path), the rest
/// of that wait being IPC and, in real time, the pacing.
fn three_process_budget(
    summary: &serde_json::Value,
    tp: &std::collections::BTreeMap<String, Hist>,
    tc: &std::collections::BTreeMap<String, Hist>,
    tv: &std::collections::BTreeMap<String, Hist>,
) -> measure::budget::Budget {
    let plant: measure::budget::Budget =
        serde_json::from_value(summary["budget"].clone()).unwrap_or_default();
    let total =
        |m: &std::collections::BTreeMap<String, Hist>, k: &str| m.get(k).map_or(0.0, |h| h.total_s);
    let (controller, render, estimate) = (
        total(tc, "controller_compute"),
        total(tp, "camera_render"),
        total(tv, "estimate"),
    );
    let waiting = (plant.seconds("peers") - controller - render - estimate).max(0.0);
    measure::budget::Budget::new(
        plant.wall_s,
        &[
            ("physics", plant.seconds("physics")),
            ("controller", controller),
            ("render", render),
            ("estimate", estimate),
            ("IPC and waiting", waiting),
            ("logging", plant.seconds("logging")),
            ("other probes", plant.seconds("other probes")),
        ],
    )
}
