//! What the MCAP logs cost and weigh, all measured in one run on this machine (config `walk`,
//! D = 25), each case alternately with its logs written and with `run.log = false`,
//! `BIPED_ROUNDS` rounds (default 5): median speeds and their ratio.
//!
//! 1. **In process**, ψ from the motion capture (the fastest loop, so the largest share for
//!    the logger), `BIPED_LOG_SECONDS` simulated s (default 20): `run.mcap` +
//!    `controller.mcap` against no log.
//! 2. **Three processes in lockstep** (`biped run`, ψ from the camera: plant, vision and
//!    controller, each writing its log), `BIPED_LOCKSTEP_SECONDS` simulated s (default 10), and
//!    **plant + controller in lockstep** with ψ from the motion capture (the fastest
//!    multi-process loop), the same time: speed from the plant's first controller answer to
//!    its end, against the same run with `run.log = false`. The logs' size per simulated
//!    second.
//! 3. One 100-step in-process walk with its log: the MCAP files' size against the CSV export
//!    of the same records (`biped export --csv`).
//!
//! `cargo build --release --workspace && cargo bench -p biped --bench logging` (`-- --quick`:
//! 5 s, 3 rounds, 20 steps). Progress on stderr.

use std::path::Path;
use std::time::Instant;

use biped::launch::{run, RunArgs};
use biped::{RunConfig, Runner};

fn env_or(key: &str, default: f64) -> f64 {
    std::env::var(key)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

fn size(dir: &Path, names: &[&str]) -> u64 {
    names
        .iter()
        .filter_map(|n| std::fs::metadata(dir.join(n)).ok())
        .map(|m| m.len())
        .sum()
}

const LOGS: [&str; 3] = ["run.mcap", "controller.mcap", "vision.mcap"];

/// One case's speeds (× real time) with and without its logs, and the logs' bytes per
/// simulated second of the logged runs.
#[derive(Default)]
struct Case {
    with: Vec<f64>,
    without: Vec<f64>,
    bytes_per_s: Vec<f64>,
}

impl Case {
    fn cost(&self) -> (f64, f64, f64) {
        let (w, wo) = (median(self.with.clone()), median(self.without.clone()));
        (wo, w, 100.0 * (1.0 - w / wo))
    }
}

fn main() -> anyhow::Result<()> {
    let quick = std::env::args().any(|a| a == "--quick");
    let seconds = env_or("BIPED_LOG_SECONDS", if quick { 5.0 } else { 20.0 });
    let lock_seconds = env_or("BIPED_LOCKSTEP_SECONDS", if quick { 5.0 } else { 10.0 });
    let rounds = env_or("BIPED_ROUNDS", if quick { 3.0 } else { 5.0 }) as usize;
    let steps = if quick { 20 } else { 100 };
    let out = std::env::temp_dir().join(format!("biped-logging-{}", std::process::id()));
    let mut cfg = RunConfig::load("walk")?;
    cfg.controller.d = 25.0;
    cfg.run.max_time = seconds;
    cfg.run.steps = u32::MAX;
    let sources = [
        (
            "three processes, ψ from the camera",
            biped::cli::SourceArg::Vision,
        ),
        (
            "plant + controller, ψ from the motion capture",
            biped::cli::SourceArg::Truth,
        ),
    ];
    let mut inproc = Case::default();
    let mut lock: Vec<Case> = sources.iter().map(|_| Case::default()).collect();
    let bar = biped::progress::runs(2 * rounds as u64 * (1 + sources.len() as u64), "logging");
    for k in 0..rounds {
        // Alternately without and with, so that the machine's drift falls on both alike.
        for logged in [false, true] {
            let dir = out.join(format!("r{k}-{logged}"));
            std::fs::create_dir_all(&dir)?;
            let t0 = Instant::now();
            let o = Runner::new(&cfg)?.run(logged.then_some(dir.as_path()), |_, _| {})?;
            let speed = o.sim_time / t0.elapsed().as_secs_f64();
            bar.println(format!(
                "in process, round {k}, log {logged}: {speed:.2}x real time"
            ));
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
            for logged in [false, true] {
                let dir = out.join(format!("lock-{k}-{logged}"));
                let args = RunArgs {
                    config: "walk".into(),
                    d: Some(25.0),
                    steps: Some(u32::MAX),
                    max_time: Some(lock_seconds),
                    mode: plant::node::Mode::Lockstep,
                    law: controller::node::Law::Vla,
                    source: *source,
                    out: dir.clone(),
                    domain: Some(format!("log-{}-{k}-{logged}", std::process::id())),
                    set: if logged {
                        vec![]
                    } else {
                        vec!["run.log=false".into()]
                    },
                };
                // biped run's own table goes to stdout: keep this one's results clean.
                let r = run(&args)?;
                bar.println(format!(
                    "{name}, lockstep, round {k}, log {logged}: {:.2}x real time",
                    r.speed_x_real_time
                ));
                if logged {
                    case.with.push(r.speed_x_real_time);
                    case.bytes_per_s
                        .push(size(&dir, &LOGS) as f64 / r.sim_time_s.max(1e-9));
                } else {
                    anyhow::ensure!(
                        size(&dir, &LOGS) == 0,
                        "run.log = false still wrote a log in {}",
                        dir.display()
                    );
                    case.without.push(r.speed_x_real_time);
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
        "logger cost in process (medians of {rounds} runs of {seconds} s): {wo:.2}x real time without a log, {w:.2}x with run.mcap + controller.mcap: {pct:.1} % slower"
    );
    for ((name, _), case) in sources.iter().zip(&lock) {
        let (wo, w, pct) = case.cost();
        println!(
            "logger cost, {name}, lockstep (medians of {rounds} runs of {lock_seconds} s): {wo:.2}x real time with run.log = false, {w:.2}x with the logs: {pct:.1} % slower; logs {:.2} MB per simulated s",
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
    let _ = std::fs::remove_dir_all(&out);
    Ok(())
}
