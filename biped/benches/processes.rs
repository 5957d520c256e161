//! The three processes against the in-process runner, in one run on this machine:
//! 1. lockstep: a 100-step walk (config `walk`, D = 25) with plant, vision and controller as
//!    separate processes, and the same walk in-process, each as a multiple of real time
//!    (issue target: lockstep ≥ 10×);
//! 2. real time at 1 kHz for `BIPED_RT_SECONDS` (default 60) s: period-error percentiles and
//!    deadline misses (targets: p99 ≤ 50 µs, misses ≤ 0.1 %).
//!
//! `cargo build --release --workspace && cargo bench -p biped --bench processes`

use biped::launch::{run, RunArgs};
use biped::{RunConfig, Runner};

fn main() -> anyhow::Result<()> {
    let out = std::env::temp_dir().join(format!("biped-bench-{}", std::process::id()));
    let seconds: f64 = std::env::var("BIPED_RT_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60.0);
    let mut cfg = RunConfig::load("walk")?;
    cfg.controller.d = 25.0;
    let ip = Runner::new(&cfg)?.run(None, |_, _| {})?;
    let args = |mode, dir: &str, max_time: Option<f64>, steps: Option<u32>| RunArgs {
        config: "walk".into(),
        d: Some(25.0),
        steps,
        max_time,
        mode,
        law: controller::node::Law::Vla,
        source: None,
        out: out.join(dir),
    };
    let lock = run(&args(plant::node::Mode::Lockstep, "lockstep", None, None))?;
    let rt = run(&args(
        plant::node::Mode::Realtime,
        "realtime",
        Some(seconds),
        Some(u32::MAX),
    ))?;
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("realtime/timing.json"))?)?;
    let pe = &timing["plant"]["period_error"];
    let periods = timing["periods"].as_f64().unwrap_or(1.0);
    let misses = timing["deadline_misses"].as_f64().unwrap_or(0.0);
    println!("\n=== results ===");
    println!(
        "in-process walk:       {} steps, {:.1} s simulated in {:.2} s = {:.1}x real time",
        ip.steps,
        ip.sim_time,
        ip.wall_time,
        ip.sim_time / ip.wall_time
    );
    println!("three-process lockstep: {} steps, {:.1} s simulated in {:.2} s = {:.1}x real time (ratio to in-process {:.2})", lock.steps, lock.sim_time_s, lock.wall_time_s, lock.speed_x_real_time, lock.speed_x_real_time / (ip.sim_time / ip.wall_time));
    println!(
        "real time 1 kHz, {seconds} s: period error p50 {} µs, p99 {} µs, p99.9 {} µs, max {} µs; deadline misses {misses} of {periods} ({:.3} %)",
        pe["p50_us"], pe["p99_us"], pe["p999_us"], pe["max_us"], 100.0 * misses / periods
    );
    let _ = rt;
    let _ = std::fs::remove_dir_all(&out);
    Ok(())
}
