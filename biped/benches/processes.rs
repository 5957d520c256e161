//! The three processes with ψ from the camera, in one run on this machine:
//!
//! 1. lockstep: a walk (config `walk`, D = 25, `BIPED_LOCKSTEP_STEPS` steps, default 30) with
//!    plant, vision and controller as separate processes, twice, beside the same walk
//!    in-process: speed as a multiple of real time (target ≥ 2×), and whether both
//!    three-process logs are byte-identical to the in-process one (determinism);
//! 2. real time at 1 kHz for `BIPED_RT_SECONDS` (default 60) s: the camera rate against
//!    200 Hz, frames dropped, ψ age when used, period error and deadline misses, drift.
//!
//! `cargo build --release --workspace && cargo bench -p biped --bench processes`
//! (`-- --quick`: 10 steps and 10 s).
//!
//! The estimator scores each pose on `estimator.threads` threads (2 in lockstep, 1 in real time),
//! so the lockstep speed depends on a second core being free: on a machine shared with other
//! jobs it varies from run to run (docs/vision-profile.md, section "Three processes in
//! lockstep"; the figures of this bench are in docs/results.md, section `processes`).

use biped::launch::{run, RunArgs};
use biped::{RunConfig, Runner};
use measure::bench::env_or;

fn main() -> anyhow::Result<()> {
    let quick = std::env::args().any(|a| a == "--quick");
    let out = std::env::temp_dir().join(format!("biped-bench-{}", std::process::id()));
    let steps = env_or("BIPED_LOCKSTEP_STEPS", if quick { 10.0 } else { 30.0 }) as u32;
    let seconds = env_or("BIPED_RT_SECONDS", if quick { 10.0 } else { 60.0 });
    let args = |mode, dir: &str, max_time: Option<f64>, steps: Option<u32>| RunArgs {
        config: "walk".into(),
        d: Some(25.0),
        steps,
        max_time,
        mode,
        law: None,
        source: biped::walk::SourceArg::Vision,
        out: out.join(dir),
        domain: None,
        set: vec![],
    };

    // The in-process reference: the same config as `biped run` resolves it.
    let mut cfg = RunConfig::load("walk")?;
    cfg.controller.vla.d = 25.0;
    cfg.run.steps = steps;
    cfg.camera.source = vision::Source::Vision;
    cfg.camera.fill_camera_rate();
    let ip_dir = out.join("in-process");
    std::fs::create_dir_all(&ip_dir)?;
    let ip = Runner::new(&cfg)?.run(Some(&ip_dir), |_, _| {})?;
    let reference = biped::analysis::log_records(&ip_dir.join("run.mcap"))?;

    let bar = measure::progress::runs(3, "processes");
    let mut lock = Vec::new();
    for k in 0..2 {
        let dir = format!("lockstep-{k}");
        let r = run(&args(plant::node::Mode::Lockstep, &dir, None, Some(steps)))?;
        let same = biped::analysis::log_records(&out.join(&dir).join("run.mcap"))? == reference;
        lock.push((r, same));
        bar.inc(1);
    }
    let rt = run(&args(
        plant::node::Mode::Realtime,
        "realtime",
        Some(seconds),
        Some(u32::MAX),
    ))?;
    bar.finish_and_clear();
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("realtime/timing.json"))?)?;
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let pe = &timing["plant"]["period_error"];
    let age = &timing["vision_path"]["psi_age_when_used"];
    let periods = f(&timing["periods"]);
    let misses = f(&timing["deadline_misses"]);
    let frames = f(&timing["camera_frames"]);

    println!("\n=== results ===");
    println!(
        "in-process, camera:       {} steps, {:.1} s simulated in {:.2} s = {:.2}x real time",
        ip.steps,
        ip.sim_time,
        ip.wall_time,
        ip.sim_time / ip.wall_time
    );
    for (k, (r, same)) in lock.iter().enumerate() {
        println!(
            "three processes, lockstep (run {}): {} steps, {:.1} s simulated in {:.2} s = {:.2}x real time; log {} the in-process log",
            k + 1,
            r.steps,
            r.sim_time_s,
            r.wall_time_s,
            r.speed_x_real_time,
            if *same { "byte-identical to" } else { "DIFFERS from" }
        );
    }
    println!(
        "real time 1 kHz, camera 200 Hz, {seconds} s: {} steps{}; camera {:.1} Hz ({:.2} % of 200, {} dropped); ψ age when used p50 {} / p99 {} ms; period error p50 {} / p99 {} / p99.9 {} µs; deadline misses {misses} of {periods} ({:.3} %); drift {:.2} ms, {} overruns",
        rt.steps,
        rt.fall_reason.as_deref().map_or(String::new(), |r| format!(" (stopped: {r})")),
        frames / rt.sim_time_s,
        100.0 * frames / (200.0 * rt.sim_time_s),
        timing["camera_frames_dropped"],
        f(&age["p50_us"]) / 1e3,
        f(&age["p99_us"]) / 1e3,
        pe["p50_us"],
        pe["p99_us"],
        pe["p999_us"],
        100.0 * misses / periods,
        f(&timing["drift_s"]) * 1e3,
        timing["overruns"],
    );
    let _ = std::fs::remove_dir_all(&out);
    Ok(())
}
