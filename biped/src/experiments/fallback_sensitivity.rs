//! `biped fallback-sensitivity`: how much the plant's fallback depends on its gains
//! (`[plant.fallback]`): each changed in turn, gaps from the named instants of two steps, a
//! new walk after.

use anyhow::Result;
use laws::BalanceConfig;

use super::{check_d, try_parallel_map, Common, Variant};
use crate::fallback::{gait_instants, run_gap, Gap, Part};

/// `biped fallback-sensitivity`.
#[derive(Debug, clap::Args)]
pub struct FallbackSensitivityArgs {
    /// `--config` (default `walk`), `--set`, `--threads`.
    #[command(flatten)]
    pub common: Common,
    /// D values, N·m.
    #[arg(long = "d", default_values_t = vec![25.0, 50.0])]
    pub d: Vec<f64>,
    /// Gap length, s.
    #[arg(long, default_value_t = 10.0)]
    pub gap: f64,
    /// Steps the new walk takes after the gap.
    #[arg(long, default_value_t = 20)]
    pub steps_after: u32,
}

/// `biped fallback-sensitivity`: one Markdown row per variant of the gains.
pub fn run(a: &FallbackSensitivityArgs) -> Result<()> {
    check_d(&a.d)?;
    let cfg = a.common.config("walk")?;
    let instants: Vec<_> =
        a.d.iter()
            .map(|&d| gait_instants(&cfg, d, 16, 2, 0.05).map(|(_, named)| named))
            .collect::<Result<_>>()?;
    let variants = gain_variants();
    let jobs: Vec<(usize, usize, f64)> = (0..variants.len())
        .flat_map(|v| {
            a.d.iter()
                .zip(&instants)
                .enumerate()
                .flat_map(move |(k, (_, named))| named.iter().map(move |i| (v, k, i.t)))
        })
        .collect();
    let bar = measure::progress::runs(jobs.len() as u64, "fallback-sensitivity");
    // Per run: whether the fallback held, whether the new walk went on.
    let results = try_parallel_map(&jobs, a.common.threads, |&(v, k, t)| {
        let gap = Gap {
            steps_after: a.steps_after,
            ..Gap::new(t, a.gap)
        };
        let o = run_gap(&variants[v].applied(&cfg), a.d[k], &gap)?;
        bar.inc(1);
        let held = !matches!(o.fall, Some((_, Part::Fallback | Part::Before, _)));
        Ok((held, o.fall.is_none() && o.steps_after >= a.steps_after))
    })?;
    bar.finish_and_clear();
    let mut head = "| fallback's gains |".to_string();
    let mut rule = "|---|".to_string();
    for d in &a.d {
        head += &format!(" D = {d}: gaps held | new walk {} steps |", a.steps_after);
        rule += "---|---|";
    }
    println!("{head}\n{rule}");
    for (v, var) in variants.iter().enumerate() {
        let mut line = format!("| {} |", var.name);
        for (k, named) in instants.iter().enumerate() {
            let mine = jobs
                .iter()
                .zip(&results)
                .filter(|((jv, jk, _), _)| *jv == v && *jk == k);
            let (held, walked) = mine.fold((0, 0), |(h, w), (_, (held, walked))| {
                (h + usize::from(*held), w + usize::from(*walked))
            });
            line += &format!(" {held} of {} | {walked} of {} |", named.len(), named.len());
        }
        println!("{line}");
    }
    Ok(())
}

fn variant(name: &str, f: impl Fn(&mut BalanceConfig) + Send + Sync + 'static) -> Variant {
    Variant::new(name, move |c| f(&mut c.plant.fallback))
}

/// Every PD gain and damping of `c` times `s`.
pub fn scale_gains(c: &mut BalanceConfig, s: f64) {
    for g in [
        &mut c.com_kp,
        &mut c.com_kd,
        &mut c.height_kd,
        &mut c.knee_kp,
        &mut c.knee_kd,
        &mut c.pelvis_kp,
        &mut c.pelvis_kd,
        &mut c.trunk_kp,
        &mut c.trunk_kd,
        &mut c.spine_kp,
        &mut c.spine_kd,
        &mut c.neck_kp,
        &mut c.neck_kd,
        &mut c.arm_kp,
        &mut c.arm_kd,
        &mut c.swing_hip_kp,
        &mut c.swing_hip_kd,
        &mut c.swing_knee_kp,
        &mut c.swing_knee_kd,
        &mut c.free_leg_kd,
        &mut c.foot_kp,
        &mut c.foot_kd,
        &mut c.support_foot_kp,
        &mut c.support_foot_kd,
    ] {
        *g *= s;
    }
}

/// The fallback's gains and set-points changed one at a time (how much it depends on them).
pub fn gain_variants() -> Vec<Variant> {
    vec![
        variant("defaults", |_| {}),
        variant("all gains × 0.7", |c| scale_gains(c, 0.7)),
        variant("all gains × 1.4", |c| scale_gains(c, 1.4)),
        variant("centre-of-mass spring × 0.5 (com_kp, com_kd)", |c| {
            c.com_kp *= 0.5;
            c.com_kd *= 0.5;
        }),
        variant("centre-of-mass spring × 2", |c| {
            c.com_kp *= 2.0;
            c.com_kd *= 2.0;
        }),
        variant("swing leg gains × 0.5", |c| {
            c.swing_hip_kp *= 0.5;
            c.swing_hip_kd *= 0.5;
            c.swing_knee_kp *= 0.5;
            c.swing_knee_kd *= 0.5;
        }),
        variant("swing leg gains × 2", |c| {
            c.swing_hip_kp *= 2.0;
            c.swing_hip_kd *= 2.0;
            c.swing_knee_kp *= 2.0;
            c.swing_knee_kd *= 2.0;
        }),
        variant("free leg damping 0 (free_leg_kd)", |c| c.free_leg_kd = 0.0),
        variant("free leg damping 40", |c| c.free_leg_kd = 40.0),
        variant("step lead 0 (the sole centre on ξ)", |c| c.step_lead = 0.0),
        variant("step lead 0.06 m", |c| c.step_lead = 0.06),
        variant("capture margin 0.01 m", |c| c.capture_margin = 0.01),
        variant("capture margin 0.05 m", |c| c.capture_margin = 0.05),
        variant("stepping knee 0.35 rad", |c| c.step_knee = 0.35),
        variant("stepping knee 0.65 rad", |c| c.step_knee = 0.65),
        variant("standing knee 0.1 rad", |c| c.stand_knee = 0.1),
        variant("standing knee 0.35 rad", |c| c.stand_knee = 0.35),
        variant("no torque slew limit", |c| c.slew_rate = 0.0),
        variant("least share 0 (min_share)", |c| c.min_share = 0.0),
        variant("least share 0.3", |c| c.min_share = 0.3),
        variant("no closing step", |c| c.feet_apart = f64::MAX),
    ]
}
