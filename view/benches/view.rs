//! The loop with and without `biped-view` attached (and a Foxglove client subscribed to every
//! channel of it, `scripts/foxglove_client.py`): plant and controller as processes, ψ from
//! the motion capture, alternating without / with in each repetition so that the machine's
//! drift falls on both alike.
//!
//! - lockstep, `BIPED_VIEW_LOCKSTEP_S` simulated seconds (default 4): speed as a multiple of
//!   real time, and the plant's state → torque round trip;
//! - real time at 1 kHz, `BIPED_VIEW_RT_S` seconds (default 5): the plant's period error
//!   (p50, p99), deadline misses, state → torque published.
//!
//! Medians over `BIPED_VIEW_REPS` repetitions (default 5), and with / without.
//!
//! `source scripts/pyenv.sh && cargo build --release --workspace && cargo bench -p view
//! --bench view` (`-- --quick`: 2 repetitions).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use measure::bench::{env_or, median};

/// A child stopped by its PID (SIGTERM, then SIGKILL) when dropped.
struct Proc(Child);

impl Proc {
    fn start(program: &Path, args: &[&str], dir: &Path, name: &str) -> Result<Self> {
        let err = std::fs::File::create(dir.join(format!("{name}.err")))?;
        let out = std::fs::File::create(dir.join(format!("{name}.out")))?;
        let child = Command::new(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .spawn()
            .with_context(|| format!("cannot start {}", program.display()))?;
        Ok(Self(child))
    }

    fn wait(&mut self, timeout: Duration) -> Result<std::process::ExitStatus> {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.0.try_wait()? {
                return Ok(s);
            }
            if t0.elapsed() > timeout {
                bail!("pid {} still running after {timeout:?}", self.0.id());
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    fn stop(&mut self) -> Result<std::process::ExitStatus> {
        if let Some(s) = self.0.try_wait()? {
            return Ok(s);
        }
        // SAFETY: kill(2) on our own child's PID.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
        self.wait(Duration::from_secs(10))
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if self.stop().is_err() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// Waits for `needle` in `file`; the text.
fn wait_for(file: &Path, needle: &str) -> Result<String> {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(30) {
        let s = std::fs::read_to_string(file).unwrap_or_default();
        if s.contains(needle) {
            return Ok(s);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    bail!("{} never said {needle:?}", file.display())
}

/// One run's figures.
#[derive(Debug, Clone, Copy, Default)]
struct Figures {
    speed: f64,
    /// Lockstep: state published → torque received by the plant; real time: state published →
    /// torque published (the plant takes the newest torque at the period's deadline).
    round_trip_p50_us: f64,
    round_trip_p99_us: f64,
    period_error_p50_us: f64,
    period_error_p99_us: f64,
    misses_per_1000: f64,
    /// `/tf` messages the Foxglove client received (0 without the view).
    pictures: u64,
}

fn run_once(
    python: &Path,
    bins: &Path,
    dir: &Path,
    realtime: bool,
    seconds: f64,
    with_view: bool,
) -> Result<Figures> {
    std::fs::create_dir_all(dir)?;
    let dom = format!(
        "bv{}-{}",
        std::process::id(),
        dir.file_name().and_then(|s| s.to_str()).unwrap_or("x")
    );
    let out = dir.to_string_lossy().into_owned();
    let (mut view, mut client) = (None, None);
    let seen = dir.join("seen.json");
    if with_view {
        view = Some(Proc::start(
            &bins.join("biped-view"),
            &["--domain", &dom, "--port", "0"],
            dir,
            "view",
        )?);
        let err = wait_for(&dir.join("view.err"), "on ws://127.0.0.1:")?;
        let port = err
            .split("ws://127.0.0.1:")
            .nth(1)
            .and_then(|s| s.split_whitespace().next())
            .context("no port")?
            .to_owned();
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/foxglove_client.py");
        let url = format!("ws://127.0.0.1:{port}");
        let seen_s = seen.to_string_lossy().into_owned();
        client = Some(Proc::start(
            python,
            &[
                &script.to_string_lossy(),
                &url,
                "--seconds",
                "600",
                "--out",
                &seen_s,
            ],
            dir,
            "client",
        )?);
        // The loop starts once the client watches.
        wait_for(&dir.join("view.err"), "subscribed to /tf")?;
    }
    let max = format!("{seconds}");
    // As `biped run` starts it: SCHED_FIFO below the plant in real time.
    let mut c_args = vec![
        "run",
        "--domain",
        &dom,
        "--psi-wait-ms",
        "200",
        "--out",
        &out,
    ];
    if realtime {
        c_args.extend(["--rt-priority", "45"]);
    }
    let mut controller = Proc::start(&bins.join("controller"), &c_args, dir, "controller")?;
    let mode = if realtime { "realtime" } else { "lockstep" };
    let mut plant = Proc::start(
        &bins.join("plant"),
        &[
            "run",
            "--domain",
            &dom,
            "--mode",
            mode,
            "--max-time",
            &max,
            "--out",
            &out,
        ],
        dir,
        "plant",
    )?;
    let st = plant.wait(Duration::from_secs_f64(seconds * 20.0 + 30.0))?;
    if !st.success() {
        bail!("the plant failed, see {}/plant.err", dir.display());
    }
    controller.stop()?;
    if let Some(mut v) = view.take() {
        v.stop()?;
    }
    let mut pictures = 0;
    if let Some(mut c) = client.take() {
        c.wait(Duration::from_secs(10))?;
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&seen)?)?;
        pictures = s["messages"]["/tf"]["count"].as_u64().unwrap_or(0);
        if pictures == 0 {
            bail!("the client saw no /tf in {}", dir.display());
        }
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json"))?)?;
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("timing_plant.json"))?)?;
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let trip = &timing[if realtime {
        "state_to_torque_published"
    } else {
        "round_trip"
    }];
    Ok(Figures {
        speed: f(&summary["sim_time_s"]) / f(&summary["wall_time_s"]),
        round_trip_p50_us: f(&trip["p50_us"]),
        round_trip_p99_us: f(&trip["p99_us"]),
        period_error_p50_us: f(&timing["period_error"]["p50_us"]),
        period_error_p99_us: f(&timing["period_error"]["p99_us"]),
        misses_per_1000: 1000.0 * f(&summary["deadline_misses"]) / f(&summary["periods"]),
        pictures,
    })
}

fn main() -> Result<()> {
    let quick = std::env::args().any(|a| a == "--quick");
    let reps = env_or("BIPED_VIEW_REPS", if quick { 2.0 } else { 5.0 }) as usize;
    let lock_s = env_or("BIPED_VIEW_LOCKSTEP_S", 4.0);
    let rt_s = env_or("BIPED_VIEW_RT_S", 5.0);
    let python = PathBuf::from(std::env::var_os("BIPED_PYTHON").context(
        "BIPED_PYTHON is not set: `source scripts/pyenv.sh` first (the Foxglove client is Python)",
    )?);
    let bins = biped::launch::sibling("plant")?
        .parent()
        .map(Path::to_path_buf)
        .context("no binary directory")?;
    let out = std::env::temp_dir().join(format!("biped-bench-view-{}", std::process::id()));

    let bar = measure::progress::runs((reps * 4) as u64, "view bench");
    // [lockstep, realtime][without, with]
    let mut runs: [[Vec<Figures>; 2]; 2] = Default::default();
    for rep in 0..reps {
        for (m, realtime) in [false, true].into_iter().enumerate() {
            let seconds = if realtime { rt_s } else { lock_s };
            // Alternate which goes first.
            for k in 0..2 {
                let with = (k + rep) % 2 == 1;
                let name = format!(
                    "{}-{rep}-{}",
                    if realtime { "rt" } else { "lock" },
                    if with { "view" } else { "bare" }
                );
                bar.set_message(name.clone());
                let f = run_once(&python, &bins, &out.join(&name), realtime, seconds, with)?;
                runs[m][usize::from(with)].push(f);
                bar.inc(1);
            }
        }
    }
    bar.finish_and_clear();

    let med = |m: usize, w: usize, g: fn(&Figures) -> f64| median(runs[m][w].iter().map(g));
    println!("\n=== biped-view attached or not: medians of {reps} runs each ===");
    println!(
        "{:<34} {:>12} {:>12} {:>8}",
        "", "without", "with view", "ratio"
    );
    let row = |label: &str, m: usize, g: fn(&Figures) -> f64| {
        let (a, b) = (med(m, 0, g), med(m, 1, g));
        println!("{label:<34} {a:>12.3} {b:>12.3} {:>8.3}", b / a);
    };
    println!("lockstep, {lock_s} s simulated:");
    row("  speed, × real time", 0, |f| f.speed);
    row("  round trip p50, µs", 0, |f| f.round_trip_p50_us);
    row("  round trip p99, µs", 0, |f| f.round_trip_p99_us);
    row("  /tf pictures received", 0, |f| f.pictures as f64);
    println!("real time 1 kHz, {rt_s} s:");
    row("  period error p50, µs", 1, |f| f.period_error_p50_us);
    row("  period error p99, µs", 1, |f| f.period_error_p99_us);
    row("  deadline misses per 1000", 1, |f| f.misses_per_1000);
    row("  state → torque published p50, µs", 1, |f| {
        f.round_trip_p50_us
    });
    row("  state → torque published p99, µs", 1, |f| {
        f.round_trip_p99_us
    });
    row("  /tf pictures received", 1, |f| f.pictures as f64);
    println!("(runs in {})", out.display());
    Ok(())
}
