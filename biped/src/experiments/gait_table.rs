//! `biped gait-table`: each term the gait adds switched off in turn (its measured effect), and
//! the robustness variations (±10 % K_p, friction and trunk mass; trunk pushes).

use anyhow::{bail, Result};
use sim::Push;

use super::{check_d, try_parallel_map, Common, Variant};
use crate::config::RunConfig;
use crate::runner::Runner;

/// `biped gait-table`.
#[derive(Debug, clap::Args)]
pub struct GaitTableArgs {
    /// `--config` (default `walk`), `--set`, `--threads`.
    #[command(flatten)]
    pub common: Common,
    /// Which table: `ablation`, `robustness` or `both`.
    #[arg(long, default_value = "both")]
    pub table: String,
    /// D values, N·m.
    #[arg(long = "d", default_values_t = vec![25.0, 50.0])]
    pub d: Vec<f64>,
    /// Steps per run.
    #[arg(long, default_value_t = 100)]
    pub steps: u32,
}

/// `biped gait-table`: the tables, printed as Markdown.
pub fn run(a: &GaitTableArgs) -> Result<()> {
    if !["ablation", "robustness", "both"].contains(&a.table.as_str()) {
        bail!("--table {}: must be ablation, robustness or both", a.table);
    }
    check_d(&a.d)?;
    let name = a.common.config_name("walk");
    let base = a.common.config("walk")?;
    if a.table == "ablation" || a.table == "both" {
        println!("Each term switched off ({name}, {} steps):\n", a.steps);
        table(&base, &ablations(), &a.d, a.steps, a.common.threads)?;
        println!();
    }
    if a.table == "robustness" || a.table == "both" {
        println!("Robustness ({name}, {} steps):\n", a.steps);
        table(&base, &robustness(), &a.d, a.steps, a.common.threads)?;
    }
    Ok(())
}

fn v(name: &str, f: impl Fn(&mut RunConfig) + Send + Sync + 'static) -> Variant {
    Variant::new(name, f)
}

/// Each gait term of [`laws::gait`] switched off in turn (and the printed law itself).
pub fn ablations() -> Vec<Variant> {
    vec![
        v("walk (all terms)", |_| {}),
        v(
            "without posture (pelvis, trunk, bend, neck, twist centring)",
            |c| c.controller.vla.gait.posture.on = false,
        ),
        v("without twist centring only", |c| {
            c.controller.vla.gait.posture.twist_center_kp = 0.0
        }),
        v(
            "without the twist impedance (twist_kp = twist_kd = 0)",
            |c| {
                c.controller.vla.gait.posture.twist_kp = 0.0;
                c.controller.vla.gait.posture.twist_kd = 0.0;
            },
        ),
        v("without free-hip compensation at the support hip", |c| {
            c.controller.vla.gait.posture.compensate_free_hip = false
        }),
        v("without swing (foot placement, knee, ankle)", |c| {
            c.controller.vla.gait.swing.on = false
        }),
        v("swing without COM feedback (c_d = c_v = 0)", |c| {
            c.controller.vla.gait.swing.cd = 0.0;
            c.controller.vla.gait.swing.cv = 0.0;
        }),
        v("swing clock from t2 instead of lift-off", |c| {
            c.controller.vla.gait.swing.clock = laws::gait::SwingClock::Switch
        }),
        v(
            "without double support (the swing starts at the switch)",
            |c| c.controller.vla.gait.swing.double_support = 0.0,
        ),
        v("without stance (support knee, foot flat)", |c| {
            c.controller.vla.gait.stance.on = false
        }),
        v("stance without holding the foot flat", |c| {
            c.controller.vla.gait.stance.foot_kp = 0.0;
            c.controller.vla.gait.stance.foot_kd = 0.0;
        }),
        v(
            "without shoulder damping (Table 1's d11 = d14 = 0.03 alone)",
            |c| c.controller.vla.gait.arms.on = false,
        ),
        v("without the τh force cap", |c| {
            c.controller.vla.gait.head_force_limit = 0.0
        }),
        v("without the support-ankle cap", |c| {
            c.controller.vla.gait.support_ankle_limit = 0.0
        }),
        v("ψd as in `paper` (0.3 m/s from 1.5 s, K_p = 10⁴)", |c| {
            c.controller.vla.desired_head.speed = 0.3;
            c.controller.vla.desired_head.start = 1.5;
            c.controller.vla.kp = [1e4; 3];
        }),
        v("no initial speed", |c| c.plant.initial_speed = 0.0),
        v("without τt (Eqs. (8), (10)–(17))", |c| {
            c.controller.vla.feedforward = false
        }),
        v("without τw (Eq. (9))", |c| c.controller.vla.waist = false),
        v("without τh (Eq. (7))", |c| c.controller.vla.head = false),
    ]
}

fn push(force_x: f64, at: f64) -> Push {
    Push {
        link: "upper_body".into(),
        start: at,
        duration: 0.1,
        force: [force_x, 0.0, 0.0],
    }
}

/// The robustness variations: ±10 % K_p, friction and trunk mass; trunk pushes.
pub fn robustness() -> Vec<Variant> {
    let mut out = vec![v("nominal", |_| {})];
    for s in [0.9, 1.1] {
        out.push(v(&format!("K_p × {s}"), move |c| {
            c.controller.vla.kp.iter_mut().for_each(|k| *k *= s)
        }));
    }
    for s in [0.9, 1.1] {
        out.push(v(&format!("friction × {s}"), move |c| {
            c.plant.friction *= s
        }));
    }
    for s in [0.9, 1.1] {
        out.push(v(&format!("trunk mass × {s}"), move |c| {
            c.plant.trunk_mass_scale = s
        }));
    }
    for f in [50.0, 100.0, 150.0, -50.0, -100.0, -150.0] {
        out.push(v(
            &format!("push {f:+} N × 0.1 s on the upper body at t = 20 s"),
            move |c| c.plant.pushes.push(push(f, 20.0)),
        ));
    }
    out
}

/// One row: steps, whether it fell (and how), simulated time, speed.
pub struct Row {
    /// Forward steps.
    pub steps: u32,
    /// How it fell or stopped early.
    pub fall: Option<String>,
    /// Simulated time, s.
    pub sim_time: f64,
    /// Simulated / wall time.
    pub speed: f64,
    /// Mean step length, m.
    pub mean_step: f64,
    /// Mean time between support switches, s.
    pub period: f64,
}

/// Run `base` changed by `variant` at D = `d` for `steps` steps (no log).
pub fn run_variant(base: &RunConfig, variant: &Variant, d: f64, steps: u32) -> Result<Row> {
    let mut cfg = base.clone();
    cfg.controller.vla.d = d;
    cfg.run.steps = steps;
    variant.apply(&mut cfg);
    cfg.validate()?;
    let o = Runner::new(&cfg)?.run(None, |_, _| {})?;
    let n = o.step_lengths.len().max(1) as f64;
    Ok(Row {
        steps: o.steps,
        fall: o.fall.or(o.error),
        sim_time: o.sim_time,
        speed: o.sim_time / o.wall_time.max(1e-9),
        mean_step: o.step_lengths.iter().sum::<f64>() / n,
        period: crate::report::mean_period(&o.switch_times, 0.0).unwrap_or(f64::NAN),
    })
}

/// Print a Markdown table of `variants` at each D, `threads` runs at once.
pub fn table(
    base: &RunConfig,
    variants: &[Variant],
    ds: &[f64],
    steps: u32,
    threads: usize,
) -> Result<()> {
    let mut head = "| variant |".to_string();
    let mut rule = "|---|".to_string();
    for d in ds {
        head += &format!(" D = {d}: steps | outcome |");
        rule += "---|---|";
    }
    println!("{head}\n{rule}");
    let jobs: Vec<(&Variant, f64)> = variants
        .iter()
        .flat_map(|v| ds.iter().map(move |&d| (v, d)))
        .collect();
    let bar = measure::progress::runs(jobs.len() as u64, "gait-table");
    let rows = try_parallel_map(&jobs, threads, |(var, d)| {
        let r = run_variant(base, var, *d, steps);
        bar.inc(1);
        r
    })?;
    bar.finish_and_clear();
    for (var, rows) in variants.iter().zip(rows.chunks(ds.len().max(1))) {
        let mut line = format!("| {} |", var.name);
        for r in rows {
            let what = match &r.fall {
                Some(f) => format!("fell at {:.1} s: {f}", r.sim_time),
                None => format!(
                    "walked ({:.1} s, mean step {:.2} m every {:.2} s, {:.0}× real time)",
                    r.sim_time, r.mean_step, r.period, r.speed
                ),
            };
            line += &format!(" {} | {what} |", r.steps);
        }
        println!("{line}");
    }
    Ok(())
}
