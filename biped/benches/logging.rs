//! What the MCAP log costs and weighs: the in-process walk (config `walk`, D = 25, ψ from the
//! motion capture: the fastest loop, so the largest share for the logger) for
//! `BIPED_LOG_SECONDS` simulated s (default 20), alternately with `run.mcap` +
//! `controller.mcap` written and without any log, `BIPED_ROUNDS` rounds (default 5): median
//! speeds and their ratio. Then one 100-step walk with its log: the MCAP files' size against
//! the CSV export of the same records (`biped export --csv`).
//!
//! `cargo bench -p biped --bench logging` (`-- --quick`: 5 s, 3 rounds, 20 steps).

use std::path::Path;
use std::time::Instant;

use biped::{RunConfig, Runner};

fn env_or(key: &str, default: f64) -> f64 {
    std::env::var(key)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn size(dir: &Path, names: &[&str]) -> u64 {
    names
        .iter()
        .filter_map(|n| std::fs::metadata(dir.join(n)).ok())
        .map(|m| m.len())
        .sum()
}

fn main() -> anyhow::Result<()> {
    let quick = std::env::args().any(|a| a == "--quick");
    let seconds = env_or("BIPED_LOG_SECONDS", if quick { 5.0 } else { 20.0 });
    let rounds = env_or("BIPED_ROUNDS", if quick { 3.0 } else { 5.0 }) as usize;
    let steps = if quick { 20 } else { 100 };
    let out = std::env::temp_dir().join(format!("biped-logging-{}", std::process::id()));
    let mut cfg = RunConfig::load("walk")?;
    cfg.controller.d = 25.0;
    cfg.run.max_time = seconds;
    cfg.run.steps = u32::MAX;
    let (mut with, mut without) = (vec![], vec![]);
    for k in 0..rounds {
        for logged in [false, true] {
            let dir = out.join(format!("r{k}-{logged}"));
            std::fs::create_dir_all(&dir)?;
            let t0 = Instant::now();
            let o = Runner::new(&cfg)?.run(logged.then_some(dir.as_path()), |_, _| {})?;
            let speed = o.sim_time / t0.elapsed().as_secs_f64();
            println!("round {k}, log {logged}: {speed:.2}x real time");
            if logged { &mut with } else { &mut without }.push(speed);
            std::fs::remove_dir_all(&dir)?;
        }
    }
    let (w, wo) = (median(with), median(without));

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
    println!(
        "logger cost (medians of {rounds} in-process runs of {seconds} s): {wo:.2}x real time without a log, {w:.2}x with run.mcap + controller.mcap: {:.1} % slower",
        100.0 * (1.0 - w / wo)
    );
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
