//! In-process speed of the walk with vision in the loop, as a multiple of real time (issue
//! target: ≥ 3×), beside the same walk with true ψ at the same camera rate (the plant and the
//! controller alone), measured in the same run: the two are run in turn (truth, vision,
//! truth, …) so that other load on the machine falls on both alike, and the medians are
//! shown, of wall-clock time and of the loop thread's CPU time (which load from other
//! processes does not inflate), with the camera's share (render + estimate) per frame.
//!
//! `cargo bench -p biped --bench vision_loop` (`-- --quick`: one run each, 10 steps;
//! `-- --runs N --steps S`).

use biped::{RunConfig, Runner};
use measure::bench::{arg_after, median, thread_cpu_s};

fn arg(args: &[String], name: &str) -> Option<u32> {
    arg_after(args, name)?.parse().ok()
}

/// Per source: (simulated s, wall s, CPU s) of each run, steps reached, estimator work.
#[derive(Default)]
struct Runs {
    sim: Vec<f64>,
    wall: Vec<f64>,
    cpu: Vec<f64>,
    steps: u32,
    work: Option<vision::TrackerWork>,
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let (mut runs, mut steps) = if quick { (1, 10) } else { (5, 30) };
    runs = arg(&args, "--runs").unwrap_or(runs).max(1);
    steps = arg(&args, "--steps").unwrap_or(steps).max(1);
    let mut base = RunConfig::load("walk")?;
    base.controller.vla.d = 25.0;
    base.run.steps = steps;
    base.camera.rate_hz = vision::config::CAMERA_RATE_HZ;
    // Truth; vision as configured; vision with every refinement sweep run to the end
    // (`refine_halvings` = 0, the estimator before the pattern search settled coordinates).
    let rows = ["truth", "vision", "vision, all sweeps"];
    let mut cfgs = Vec::new();
    for row in rows {
        let mut cfg = base.clone();
        cfg.camera.source = if row == "truth" {
            vision::Source::Truth
        } else {
            vision::Source::Vision
        };
        if row == "vision, all sweeps" {
            cfg.estimator.ga.refine_halvings = 0;
        }
        cfg.validate()?;
        cfgs.push(cfg);
    }
    let mut out: [Runs; 3] = Default::default();
    let bar = measure::progress::runs(u64::from(runs) * cfgs.len() as u64, "vision_loop");
    for _ in 0..runs {
        for (cfg, o) in cfgs.iter().zip(out.iter_mut()) {
            let mut r = Runner::new(cfg)?;
            let c0 = thread_cpu_s();
            let res = r.run(None, |_, _| {})?;
            o.cpu.push(thread_cpu_s() - c0);
            o.sim.push(res.sim_time);
            o.wall.push(res.wall_time);
            o.steps = res.steps;
            if let biped::runner::PsiFeed::Camera(c) = &r.psi_source {
                o.work = Some(c.tracker.work());
            }
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    println!(
        "walk preset, D = 25, {steps} steps, ψ at {} Hz, the rows run in turn, median of {runs}:",
        base.camera.rate_hz
    );
    println!();
    println!("| ψ source           | steps | simulated s | wall s | × real time (wall) | CPU s | × real time (CPU) | CPU ms per camera frame |");
    println!("|--------------------|-------|-------------|--------|--------------------|-------|-------------------|-------------------------|");
    let mut per_frame = Vec::new();
    let mut speed = Vec::new();
    for (row, o) in rows.iter().zip(&out) {
        let x_wall: Vec<f64> = o.sim.iter().zip(&o.wall).map(|(s, w)| s / w).collect();
        let x_cpu: Vec<f64> = o.sim.iter().zip(&o.cpu).map(|(s, c)| s / c).collect();
        let ms: Vec<f64> = o
            .sim
            .iter()
            .zip(&o.cpu)
            .map(|(s, c)| c / (s * base.camera.rate_hz) * 1e3)
            .collect();
        let (xw, xc, m) = (median(x_wall), median(x_cpu), median(ms));
        per_frame.push(m);
        speed.push((xw, xc));
        println!(
            "| {row:<18} | {:>5} | {:>11.2} | {:>6.2} | {xw:>18.2} | {:>5.2} | {xc:>17.2} | {m:>23.3} |",
            o.steps,
            median(o.sim.clone()),
            median(o.wall.clone()),
            median(o.cpu.clone()),
        );
    }
    println!();
    for k in [1, 2] {
        println!(
            "{} over truth: {:.3} of the speed (wall), {:.3} (CPU); the camera (render + estimate) costs {:.3} CPU ms per frame (the difference)",
            rows[k],
            speed[k].0 / speed[0].0,
            speed[k].1 / speed[0].1,
            per_frame[k] - per_frame[0]
        );
    }
    println!(
        "vision over vision with all sweeps: {:.3}× the speed (wall), {:.3}× (CPU)",
        speed[1].0 / speed[2].0,
        speed[1].1 / speed[2].1
    );
    for (row, w) in rows
        .iter()
        .zip(&out)
        .filter_map(|(r, o)| Some((r, o.work?)))
    {
        // Deterministic counts of the last run: where a frame's estimate goes beyond the
        // tracking search.
        let f = w.frames.max(1) as f64;
        println!(
            "{row}: estimator work per frame (last run, {} frames): {:.1} fitness evaluations tracking + {:.1} in re-seeds and relocalisations; {:.1} % of frames searched again ({:.2} rounds each); {} relocalisations ({} tries), {} re-seed tries",
            w.frames,
            w.evaluations as f64 / f,
            w.extra_evaluations as f64 / f,
            100.0 * w.retried_frames as f64 / f,
            w.retry_rounds as f64 / w.retried_frames.max(1) as f64,
            w.relocations,
            w.relocation_tries,
            w.reseed_tries,
        );
    }
    Ok(())
}
