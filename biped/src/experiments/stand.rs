//! `biped stand`: standing with τh alone (no τt, no τw, ψd fixed) for a range of K_p, and how
//! far the head sags.

use anyhow::Result;

use super::{try_parallel_map, Common};
use crate::config::RunConfig;
use crate::runner::Runner;

/// `biped stand`.
#[derive(Debug, clap::Args)]
pub struct StandArgs {
    /// `--config` (default `paper`; its controller terms are switched off but τh), `--set`,
    /// `--threads`.
    #[command(flatten)]
    pub common: Common,
    /// K_p values to try, N/m (the same along x, y, z).
    #[arg(long, value_delimiter = ',', default_values_t = vec![1000.0, 2000.0, 3000.0, 4000.0, 6000.0, 8000.0, 10000.0, 15000.0, 20000.0, 40000.0])]
    pub kp: Vec<f64>,
    /// Seconds to stand.
    #[arg(long, default_value_t = 30.0)]
    pub seconds: f64,
}

/// The config for standing with τh alone at gain `kp`.
pub fn stand_config(base: &RunConfig, kp: f64, seconds: f64) -> RunConfig {
    let mut cfg = base.clone();
    cfg.controller.vla.kp = [kp; 3];
    cfg.controller.vla.feedforward = false;
    cfg.controller.vla.waist = false;
    cfg.controller.vla.desired_head.speed = 0.0;
    cfg.controller.vla.desired_head.height_offset = 0.0;
    cfg.run.max_time = seconds;
    cfg.run.steps = u32::MAX;
    cfg
}

/// `biped stand`: one line per K_p.
pub fn run(a: &StandArgs) -> Result<()> {
    let base = a.common.config("paper")?;
    let configs: Vec<RunConfig> =
        a.kp.iter()
            .map(|&kp| stand_config(&base, kp, a.seconds))
            .collect();
    for c in &configs {
        c.validate()?;
    }
    let bar = measure::progress::runs(a.kp.len() as u64, "stand");
    let outcomes = try_parallel_map(&configs, a.common.threads, |cfg| {
        let o = Runner::new(cfg)?.run(None, |_, _| {});
        bar.inc(1);
        o
    })?;
    bar.finish_and_clear();
    println!(
        "{:>10} {:>8} {:>10} {:>12}  outcome",
        "Kp [N/m]", "stood", "time [s]", "sag [mm]"
    );
    for (kp, o) in a.kp.iter().zip(outcomes) {
        let why = o.fall.clone().or(o.error.clone());
        println!(
            "{kp:>10} {:>8} {:>10.2} {:>12.1}  {}",
            why.is_none(),
            o.sim_time,
            (o.head_start - o.head_min) * 1000.0,
            why.unwrap_or_else(|| "stood".into())
        );
    }
    Ok(())
}
