//! In-process simulation speed as a multiple of real time (goal: ≥ 50×), median of
//! several runs, with the cost of one bare forward-dynamics call measured in the same run as
//! the baseline (so the ratio means something on a noisy shared machine).
//!
//! `cargo bench -p biped --bench sim_speed`

use std::hint::black_box;
use std::time::Instant;

use biped::experiments::stand::stand_config;
use biped::{RunConfig, Runner};
use common::Side;
use measure::bench::median;

fn main() -> anyhow::Result<()> {
    let paper = RunConfig::load("paper")?;
    let mut walk = RunConfig::load("walk")?;
    walk.run.max_time = 10.0;
    walk.run.steps = u32::MAX;
    let mut printed = paper.clone();
    printed.run.max_time = 10.0;
    let stand = stand_config(&paper, 10000.0, 10.0);
    let h = model::Humanoid::default_model()?;
    let model = h.floating(Side::Right);
    let mut data = model::Data::new(model);
    let (q, qd, tau) = (
        vec![0.1; model.nq()],
        vec![0.2; model.nq()],
        vec![1.0; model.nq()],
    );

    println!(
        "{:<28} {:>12} {:>12} {:>14} {:>16}",
        "case", "sim [s]", "wall [s]", "x real time", "µs per period"
    );
    let mut fd_us = vec![];
    let bar = measure::progress::runs(15, "sim_speed");
    for (name, cfg) in [
        ("walk, D = 25 (10 s walking)", &walk),
        ("paper law (falls at ~5 s)", &printed),
        ("standing, τh only", &stand),
    ] {
        let mut speeds = vec![];
        let mut per = vec![];
        let mut sim = 0.0;
        let mut fell = false;
        for _ in 0..5 {
            let mut r = Runner::new(cfg)?;
            let o = r.run(None, |_, _| {})?;
            sim = o.sim_time;
            fell = o.fall.is_some();
            speeds.push(o.sim_time / o.wall_time);
            per.push(o.wall_time / (o.sim_time / cfg.plant.dt) * 1e6);
            // Baseline in the same run: one forward-dynamics call of the 19-DOF model.
            let n = 20_000;
            let t0 = Instant::now();
            for _ in 0..n {
                model::forward_dynamics(
                    model,
                    &mut data,
                    black_box(&q),
                    black_box(&qd),
                    black_box(&tau),
                )?;
                black_box(&data.qdd);
            }
            fd_us.push(t0.elapsed().as_secs_f64() / n as f64 * 1e6);
            bar.inc(1);
        }
        let (s, p) = (median(speeds), median(per));
        println!(
            "{name:<28} {sim:>12.2} {:>12.3} {s:>14.1} {p:>16.2}{}",
            sim / s,
            if fell { "  (fell)" } else { "" }
        );
    }
    bar.finish_and_clear();
    let fd = median(fd_us);
    println!("baseline: one forward dynamics (19 DOF) = {fd:.2} µs; a control period (plant step + VLA law + observation) costs the table's µs, i.e. that many forward-dynamics calls / {fd:.2}");
    Ok(())
}
