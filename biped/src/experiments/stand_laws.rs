//! `biped stand-laws`: the stand laws from t = 0 (the balance law, and the posture hold it
//! replaces), on the presets `walk` and `paper` (or the config given), nominal and with the trunk's mass and the
//! friction changed.

use anyhow::Result;

use super::{try_parallel_map, Common, Variant};
use crate::config::RunConfig;
use crate::fallback::stand_from_start;

/// `biped stand-laws`.
#[derive(Debug, clap::Args)]
pub struct StandLawsArgs {
    /// `--config` (default: both `walk` and `paper`), `--set`, `--threads`.
    #[command(flatten)]
    pub common: Common,
    /// Seconds to stand.
    #[arg(long, default_value_t = 60.0)]
    pub seconds: f64,
}

/// The starts the stand laws are tried from.
pub fn starts() -> Vec<Variant> {
    let mass = |s: f64| move |c: &mut RunConfig| c.plant.trunk_mass_scale *= s;
    let friction = |s: f64| move |c: &mut RunConfig| c.plant.friction *= s;
    vec![
        Variant::new("nominal", |_| {}),
        Variant::new("trunk mass × 0.9", mass(0.9)),
        Variant::new("trunk mass × 1.1", mass(1.1)),
        Variant::new("friction × 0.9", friction(0.9)),
        Variant::new("friction × 1.1", friction(1.1)),
    ]
}

/// The laws tried: their names.
const LAWS: [&str; 2] = ["stand (balance)", "posture hold"];

fn law(name: &str) -> Result<Box<dyn laws::ControlLaw>> {
    Ok(if name == LAWS[0] {
        Box::new(laws::Balance::with_defaults(
            model::Humanoid::default_model()?,
        ))
    } else {
        Box::new(laws::posture::PostureHold::new())
    })
}

/// `biped stand-laws`: one Markdown row per preset, start and law.
pub fn run(a: &StandLawsArgs) -> Result<()> {
    let presets: Vec<&str> = match &a.common.config {
        Some(c) => vec![c.as_str()],
        None => vec!["walk", "paper"],
    };
    let bases: Vec<RunConfig> = presets
        .iter()
        .map(|p| RunConfig::load_set(p, &a.common.set))
        .collect::<Result<_>>()?;
    let starts = starts();
    let jobs: Vec<(&str, RunConfig, &Variant, &str)> = presets
        .iter()
        .zip(&bases)
        .flat_map(|(p, b)| {
            starts
                .iter()
                .flat_map(move |s| LAWS.iter().map(move |l| (*p, s.applied(b), s, *l)))
        })
        .collect();
    let bar = measure::progress::runs(jobs.len() as u64, "stand-laws");
    let outcomes = try_parallel_map(&jobs, a.common.threads, |(_, cfg, _, l)| {
        let o = stand_from_start(cfg, law(l)?.as_mut(), a.seconds);
        bar.inc(1);
        o
    })?;
    bar.finish_and_clear();
    println!(
        "| start | variant | law | outcome | support foot rolls onto its edge at | centre of mass \
         ahead of the support ankle then |\n|---|---|---|---|---|---|"
    );
    for ((preset, cfg, start, law_name), o) in jobs.iter().zip(outcomes) {
        let outcome = match &o.fall {
            Some((t, why)) => format!("fell at {t:.2} s ({why})"),
            None => format!("stood {} s, {} steps", a.seconds, o.switches),
        };
        let (rolled, ahead) = match o.rolled {
            Some((t, p)) => (
                format!("{t:.2} s ({})", p.name()),
                format!("{:.3} m", o.com_ahead_at_roll),
            ),
            None => ("never".into(), "—".into()),
        };
        println!(
            "| {preset} (initial speed {} m/s) | {} | {law_name} | {outcome} | {rolled} | {ahead} |",
            cfg.plant.initial_speed, start.name
        );
    }
    Ok(())
}
