//! What the MCAP logs cost and weigh, all measured in one run on this machine (config `walk`,
//! D = 25), each case with its logs written and with `run.log = false` in every round (in
//! turn first, each run after a `sync`), `BIPED_ROUNDS` rounds (default 7): median speeds and
//! the median of the rounds' slowdowns.
//!
//! 1. **In process**, ψ from the motion capture (the fastest loop, so the largest share for
//!    the logger), `BIPED_LOG_SECONDS` simulated s (default 20): `run.mcap` +
//!    `controller.mcap` against no log.
//! 2. **Three processes in lockstep** (`biped run`, ψ from the camera: plant, vision and
//!    controller, each writing its log), `BIPED_LOCKSTEP_SECONDS` simulated s (default 10), and
//!    **plant + controller in lockstep** with ψ from the motion capture (the fastest
//!    multi-process loop), the same time: speed from the plant's first controller answer to
//!    its end, against the same run with `run.log = false` in the same round (the slowdown is the
//!    median over the rounds of each pair's); the plant's state → torque round trip (p50, a
//!    figure a loaded machine disturbs less than the speed), the CPU time the processes took
//!    (their `getrusage`) and the logs' size, per simulated second.
//! 3. One 100-step in-process walk with its log: the MCAP files' size against the CSV export
//!    of the same records (`biped export --csv`).
//!
//! `cargo build --release --workspace && cargo bench -p biped --bench logging` (`-- --quick`:
//! 5 s, 3 rounds, 20 steps; `-- --figure FILE.svg`: the speeds and sizes as bar charts).
//! Progress on stderr.

use std::path::Path;
use std::time::Instant;

use biped::launch::{run, RunArgs};
use biped::{svg, RunConfig, Runner};
use measure::bench::{arg_after, env_or, median};

fn size(dir: &Path, names: &[&str]) -> u64 {
    names
        .iter()
        .filter_map(|n| std::fs::metadata(dir.join(n)).ok())
        .map(|m| m.len())
        .sum()
}

const LOGS: [&str; 3] = ["run.mcap", "controller.mcap", "vision.mcap"];

/// One case's speeds (× real time) with and without its logs (round by round), the CPU time
/// its processes took per simulated second, and the logs' bytes per simulated second of the
/// logged runs.
#[derive(Default)]
struct Case {
    with: Vec<f64>,
    without: Vec<f64>,
    cpu_with: Vec<f64>,
    cpu_without: Vec<f64>,
    /// The plant's state → torque round trip, p50 µs.
    rtt_with: Vec<f64>,
    rtt_without: Vec<f64>,
    bytes_per_s: Vec<f64>,
}

impl Case {
    /// Median speeds without and with, and the median over the rounds of each round's
    /// slowdown, % (pairs run back to back: the machine's drift cancels).
    fn cost(&self) -> (f64, f64, f64) {
        let pairs = self
            .with
            .iter()
            .zip(&self.without)
            .map(|(w, wo)| 100.0 * (1.0 - w / wo))
            .collect::<Vec<f64>>();
        (
            median(self.without.clone()),
            median(self.with.clone()),
            median(pairs),
        )
    }
}

/// CPU time (user + system) of this process's finished children so far, s.
fn children_cpu() -> f64 {
    // SAFETY: getrusage fills the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut u) };
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    s(u.ru_utime) + s(u.ru_stime)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let in_process_only = args.iter().any(|a| a == "--in-process");
    let figure = arg_after(&args, "--figure").map(std::path::PathBuf::from);
    let seconds = env_or("BIPED_LOG_SECONDS", if quick { 5.0 } else { 20.0 });
    let lock_seconds = env_or("BIPED_LOCKSTEP_SECONDS", if quick { 5.0 } else { 10.0 });
    let rounds = env_or("BIPED_ROUNDS", if quick { 3.0 } else { 7.0 }) as usize;
    let steps = if quick { 20 } else { 100 };
    let out = std::env::temp_dir().join(format!("biped-logging-{}", std::process::id()));
    let mut cfg = RunConfig::load("walk")?;
    cfg.controller.vla.d = 25.0;
    cfg.run.max_time = seconds;
    cfg.run.steps = u32::MAX;
    let sources = [
        (
            "three processes, ψ from the camera",
            biped::walk::SourceArg::Vision,
        ),
        (
            "plant + controller, ψ from the motion capture",
            biped::walk::SourceArg::Truth,
        ),
    ];
    let mut inproc = Case::default();
    let mut lock: Vec<Case> = sources.iter().map(|_| Case::default()).collect();
    let bar = measure::progress::runs(2 * rounds as u64 * (1 + sources.len() as u64), "logging");
    // Each round runs both, in turn first (ABBA), each after a sync: a run's written logs
    // are then on disk before the next starts, not flushed by the kernel during it.
    let order = |k: usize| {
        if k.is_multiple_of(2) {
            [false, true]
        } else {
            [true, false]
        }
    };
    let settle = || {
        // SAFETY: sync(2) takes no arguments and cannot fail.
        unsafe { libc::sync() }
    };
    for k in 0..rounds {
        for logged in order(k) {
            settle();
            let dir = out.join(format!("r{k}-{logged}"));
            std::fs::create_dir_all(&dir)?;
            let t0 = Instant::now();
            let o = Runner::new(&cfg)?.run(logged.then_some(dir.as_path()), |_, _| {})?;
            let speed = o.sim_time / t0.elapsed().as_secs_f64();
            measure::progress::note(
                &bar,
                format!("in process, round {k}, log {logged}: {speed:.2}x real time"),
            );
            if logged {
                &mut inproc.with
            } else {
                &mut inproc.without
            }
            .push(speed);
            std::fs::remove_dir_all(&dir)?;
            bar.inc(1);
        }
        for ((name, source), case) in sources.iter().zip(&mut lock) {
            if in_process_only {
                continue;
            }
            for logged in order(k) {
                settle();
                let dir = out.join(format!("lock-{k}-{logged}"));
                let args = RunArgs {
                    config: "walk".into(),
                    d: Some(25.0),
                    steps: Some(u32::MAX),
                    max_time: Some(lock_seconds),
                    mode: plant::node::Mode::Lockstep,
                    law: None,
                    source: *source,
                    out: dir.clone(),
                    domain: Some(format!("log-{}-{k}-{logged}", std::process::id())),
                    set: if logged {
                        vec![]
                    } else {
                        vec!["run.log=false".into()]
                    },
                };
                let cpu0 = children_cpu();
                let r = run(&args)?;
                let cpu = (children_cpu() - cpu0) / r.sim_time_s.max(1e-9);
                let timing: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(dir.join("timing.json"))?)?;
                let rtt = timing["plant"]["round_trip"]["p50_us"]
                    .as_f64()
                    .unwrap_or(f64::NAN);
                measure::progress::note(
                    &bar,
                    format!(
                        "{name}, lockstep, round {k}, log {logged}: {:.2}x real time",
                        r.speed_x_real_time
                    ),
                );
                if logged {
                    case.with.push(r.speed_x_real_time);
                    case.cpu_with.push(cpu);
                    case.rtt_with.push(rtt);
                    case.bytes_per_s
                        .push(size(&dir, &LOGS) as f64 / r.sim_time_s.max(1e-9));
                } else {
                    anyhow::ensure!(
                        size(&dir, &LOGS) == 0,
                        "run.log = false still wrote a log in {}",
                        dir.display()
                    );
                    case.without.push(r.speed_x_real_time);
                    case.cpu_without.push(cpu);
                    case.rtt_without.push(rtt);
                }
                std::fs::remove_dir_all(&dir)?;
                bar.inc(1);
            }
        }
    }
    bar.finish_and_clear();

    let mut long = cfg.clone();
    long.run.max_time = 200.0;
    long.run.steps = steps;
    let dir = out.join("long");
    std::fs::create_dir_all(&dir)?;
    let o = Runner::new(&long)?.run(Some(&dir), |_, _| {})?;
    let csv = dir.join("csv");
    biped::analysis::export_csv(&dir.join("run.mcap"), &csv)?;
    biped::analysis::export_csv(&dir.join("controller.mcap"), &csv)?;
    let mcap = size(&dir, &["run.mcap", "controller.mcap"]);
    let text = size(&csv, &["log.csv", "psi.csv", "controller.csv"]);

    println!("\n=== results ===");
    let (wo, w, pct) = inproc.cost();
    println!(
        "logger cost in process ({rounds} rounds of {seconds} s): {wo:.2}x real time without a log, {w:.2}x with run.mcap + controller.mcap (medians): {pct:.1} % slower (median of the rounds)"
    );
    for ((name, _), case) in sources.iter().zip(&lock) {
        let (wo, w, pct) = case.cost();
        println!(
            "logger cost, {name}, lockstep ({rounds} rounds of {lock_seconds} s): {wo:.2}x real time with run.log = false, {w:.2}x with the logs (medians): {pct:.1} % slower (median of the rounds); the plant's state → torque round trip p50 {:.1} µs without, {:.1} µs with; CPU of the processes {:.3} s per simulated s without, {:.3} s with; logs {:.2} MB per simulated s",
            median(case.rtt_without.clone()),
            median(case.rtt_with.clone()),
            median(case.cpu_without.clone()),
            median(case.cpu_with.clone()),
            median(case.bytes_per_s.clone()) / 1e6
        );
    }
    println!(
        "size of a {}-step walk ({:.1} s): run.mcap {:.1} MB + controller.mcap {:.1} MB = {:.1} MB; its CSV export (log.csv, psi.csv, controller.csv) {:.1} MB: {:.1}x smaller (and run.mcap also holds every state, torque, truth, event and link pose)",
        o.steps,
        o.sim_time,
        size(&dir, &["run.mcap"]) as f64 / 1e6,
        size(&dir, &["controller.mcap"]) as f64 / 1e6,
        mcap as f64 / 1e6,
        text as f64 / 1e6,
        text as f64 / mcap as f64
    );
    if let Some(path) = figure {
        let mut groups = vec!["in process".to_owned()];
        let (mut with, mut without) = (vec![inproc.cost().1], vec![inproc.cost().0]);
        for ((name, _), case) in sources.iter().zip(&lock) {
            groups.push(format!(
                "lockstep: {}",
                name.split(',').next().unwrap_or(name)
            ));
            let (wo, w, _) = case.cost();
            without.push(wo);
            with.push(w);
        }
        let speed = svg::bars(
            "Loop speed without and with the MCAP logs (medians)",
            "× real time (log scale)",
            &groups,
            &[
                svg::Bars {
                    name: "no log (run.log = false)".into(),
                    color: svg::PALETTE[0],
                    values: without,
                },
                svg::Bars {
                    name: "with the logs".into(),
                    color: svg::PALETTE[1],
                    values: with,
                },
            ],
            true,
        );
        let mb = |n: &str| size(&dir, &[n]) as f64 / 1e6;
        let sizes = svg::bars(
            &format!("A {}-step walk's logs against their CSV export", o.steps),
            "MB",
            &["MCAP (zstd)".to_owned(), "CSV export".to_owned()],
            &[
                svg::Bars {
                    name: "plant: run.mcap / log.csv + psi.csv".into(),
                    color: svg::PALETTE[2],
                    values: vec![
                        mb("run.mcap"),
                        size(&csv, &["log.csv", "psi.csv"]) as f64 / 1e6,
                    ],
                },
                svg::Bars {
                    name: "controller: controller.mcap / .csv".into(),
                    color: svg::PALETTE[4],
                    values: vec![
                        mb("controller.mcap"),
                        size(&csv, &["controller.csv"]) as f64 / 1e6,
                    ],
                },
            ],
            false,
        );
        std::fs::write(&path, svg::row(&[speed, sizes]))?;
        eprintln!("wrote {}", path.display());
    }
    let _ = std::fs::remove_dir_all(&out);
    Ok(())
}
