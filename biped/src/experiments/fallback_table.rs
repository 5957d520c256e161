//! `biped fallback-table`: controller gaps. The walk goes silent at instants across the gait
//! (or every few ms), the plant's fallback holds the robot, a new walk takes over; a table per
//! D of how each gap ended and how large the torque steps were at the handovers.

use std::path::PathBuf;

use anyhow::{Context, Result};

use super::{check_d, try_parallel_map, Common};
use crate::config::RunConfig;
use crate::fallback::{gait_instants, max_of, run_gap, Gap, GapOutcome, Instant, Part};
use crate::svg;

/// `biped fallback-table`.
#[derive(Debug, clap::Args)]
pub struct FallbackTableArgs {
    /// `--config` (default `walk`), `--set`, `--threads`.
    #[command(flatten)]
    pub common: Common,
    /// D values, N·m.
    #[arg(long = "d", default_values_t = vec![25.0, 50.0])]
    pub d: Vec<f64>,
    /// Gap lengths, s of simulated time.
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.3, 1.0, 2.0, 10.0, 60.0])]
    pub gaps: Vec<f64>,
    /// The gaps start at the named instants of the steps from this support switch on.
    #[arg(long, default_value_t = 16)]
    pub first_switch: u32,
    /// ... over this many steps.
    #[arg(long, default_value_t = 2)]
    pub over_steps: u32,
    /// Start the gaps every this many s over those steps instead (s of simulated time; the
    /// named instants are the default).
    #[arg(long)]
    pub every: Option<f64>,
    /// Steps the new controller walks after the gap (the run stops there).
    #[arg(long, default_value_t = 20)]
    pub steps_after: u32,
    /// Handover ramp, s.
    #[arg(long, default_value_t = 0.1)]
    pub ramp: f64,
    /// Simulated time the silent controller's last torque stays in force before the fallback,
    /// s (0: lockstep; about `plant.fallback_after` in real time); several (`0,0.05`) make a
    /// table each.
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.0])]
    pub hold: Vec<f64>,
    /// Also draw the share of gaps after which the new walk went on, per gap length, as a
    /// bar chart (SVG) here.
    #[arg(long)]
    pub figure: Option<PathBuf>,
    /// Scale the trunk's mass (`plant.trunk_mass_scale`).
    #[arg(long, default_value_t = 1.0)]
    pub trunk_mass: f64,
    /// Scale the friction coefficient (`plant.friction`).
    #[arg(long, default_value_t = 1.0)]
    pub friction: f64,
    /// Override `controller.vla.restart_ramp` (s) of the new walk.
    #[arg(long)]
    pub restart_ramp: Option<f64>,
}

/// `biped fallback-table`: the tables (one per D and hold), their summaries and the figure.
pub fn run(a: &FallbackTableArgs) -> Result<()> {
    check_d(&a.d)?;
    let mut cfg = a.common.config("walk")?;
    cfg.plant.trunk_mass_scale *= a.trunk_mass;
    cfg.plant.friction *= a.friction;
    if let Some(r) = a.restart_ramp {
        cfg.controller.vla.restart_ramp = r;
    }
    let mut named = vec![];
    for &d in &a.d {
        let (periodic, named_d) = gait_instants(
            &cfg,
            d,
            a.first_switch,
            a.over_steps,
            a.every.unwrap_or(0.05),
        )?;
        named.push(if a.every.is_some() { periodic } else { named_d });
    }
    let runs: usize = named.iter().map(Vec::len).sum::<usize>() * a.gaps.len() * a.hold.len();
    let bar = measure::progress::runs(runs as u64, "fallback-table");
    let mut series = vec![];
    for &hold in &a.hold {
        let base = Gap {
            ramp: a.ramp,
            hold,
            steps_after: a.steps_after,
            ..Gap::new(0.0, 0.0)
        };
        println!(
            "Controller gaps ({}, trunk mass × {}, friction × {}, ramp {} s, hold {} s, restart ramp \
             {} s; a new walk to {} steps after the gap). Cells: steps the new walk took; Δτ = largest torque step \
             from one period to the next (N·m, any joint) over the ramp + 50 ms after the fallback \
             took over / after the new walk did; ‡: a support switch fell in that window (the \
             walk's own torque jumps at a switch count too).\n",
            a.common.config_name("walk"),
            a.trunk_mass,
            a.friction,
            a.ramp,
            hold,
            cfg.controller.vla.restart_ramp,
            a.steps_after
        );
        for (&d, named) in a.d.iter().zip(&named) {
            let (md, sum) = table(&cfg, d, named, &a.gaps, &base, a.common.threads, || {
                bar.inc(1)
            })?;
            println!("D = {d} N·m:\n\n{md}");
            println!(
                "D = {d}: the fallback held {} of {} gaps, the new walk took {} steps after {} of \
                 them; largest torque step {:.0} N·m when the fallback took over, {:.0} N·m when \
                 the new walk did ({:.0} and {:.0} N·m without a support switch in the window; \
                 {:.0} N·m during the walk before).\n",
                sum.held,
                sum.runs,
                a.steps_after,
                sum.walked_on,
                sum.step_in,
                sum.step_out,
                sum.step_in_no_switch,
                sum.step_out_no_switch,
                sum.step_walk
            );
            let mode = if hold > 0.0 {
                format!("real time (hold {hold} s)")
            } else {
                "lockstep".to_owned()
            };
            series.push((
                format!("{mode}, D = {d}"),
                sum.per_length
                    .iter()
                    .map(|&(n, ok)| 100.0 * ok as f64 / n.max(1) as f64)
                    .collect::<Vec<f64>>(),
            ));
        }
    }
    bar.finish_and_clear();
    if let Some(path) = &a.figure {
        let groups: Vec<String> = a.gaps.iter().map(|g| format!("{g} s gap")).collect();
        let bars: Vec<svg::Bars> = series
            .into_iter()
            .enumerate()
            .map(|(k, (name, values))| svg::Bars {
                name,
                color: svg::PALETTE[k % svg::PALETTE.len()],
                values,
            })
            .collect();
        std::fs::write(
            path,
            svg::bars(
                &format!(
                    "A new walk took {} steps after a controller gap, per gap length",
                    a.steps_after
                ),
                "% of the gap start instants",
                &groups,
                &bars,
                false,
            ),
        )
        .with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// One cell of the table: how a gap ended.
pub fn cell(o: &GapOutcome, steps_after: u32) -> String {
    let mark = |s: bool| if s { "‡" } else { "" };
    let dtau = format!(
        "Δτ {:.0}{} / {:.0}{}",
        max_of(&o.step_in),
        mark(o.switch_in_window[0]),
        max_of(&o.step_out),
        mark(o.switch_in_window[1])
    );
    match (&o.fall, &o.error) {
        (Some((t, Part::Fallback, why)), _) => format!("**fell** in the gap at {t:.1} s ({why})"),
        (Some((_, Part::After, _)), _) => format!("{} steps, then fell; {dtau}", o.steps_after),
        (Some((_, Part::Before, why)), _) => format!("fell before the gap ({why})"),
        (None, Some(e)) => format!("error: {e}"),
        (None, None) if o.steps_after >= steps_after => format!("{} steps; {dtau}", o.steps_after),
        (None, None) => format!("{} steps (time limit); {dtau}", o.steps_after),
    }
}

/// What a table measured, for its summary line and for tests.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    /// Gaps run.
    pub runs: usize,
    /// Gaps the fallback held without a fall.
    pub held: usize,
    /// Gaps after which the new controller walked the steps asked for.
    pub walked_on: usize,
    /// Largest torque step per period over the ramp after the fallback took over, and after the
    /// new controller did, N·m (any joint, any gap).
    pub step_in: f64,
    /// See `step_in`.
    pub step_out: f64,
    /// The same, over the gaps with no support switch inside the window.
    pub step_in_no_switch: f64,
    /// See `step_in_no_switch`.
    pub step_out_no_switch: f64,
    /// Largest torque step per period of the walks before the gaps, N·m.
    pub step_walk: f64,
    /// Per gap length (in the order asked for): gaps run, and gaps after which the new
    /// controller walked the steps asked for.
    pub per_length: Vec<(usize, usize)>,
}

/// The Markdown table of gaps of each length in `lengths` (s) starting at each of `instants`,
/// at `d`, with `base` the gap's other settings, `threads` gaps at once; and its summary.
/// `progress` is called after each gap.
pub fn table(
    cfg: &RunConfig,
    d: f64,
    instants: &[Instant],
    lengths: &[f64],
    base: &Gap,
    threads: usize,
    progress: impl Fn() + Sync,
) -> Result<(String, Summary)> {
    let mut md = "| gap starts at t [s] | support, free foot, since switch |".to_string();
    let mut rule = "|---|---|".to_string();
    for l in lengths {
        md += &format!(" {l} s gap |");
        rule += "---|";
    }
    md += &format!("\n{rule}\n");
    let mut sum = Summary {
        per_length: vec![(0, 0); lengths.len()],
        ..Summary::default()
    };
    let jobs: Vec<Gap> = instants
        .iter()
        .flat_map(|i| {
            lengths.iter().map(|&length| Gap {
                start: i.t,
                length,
                ..base.clone()
            })
        })
        .collect();
    let outcomes = try_parallel_map(&jobs, threads, |gap| {
        let o = run_gap(cfg, d, gap);
        progress();
        o
    })?;
    let mut runs = jobs.iter().zip(&outcomes);
    for i in instants {
        md += &format!("| {:.3} | {} |", i.t, i.label);
        for (n, (gap, o)) in runs.by_ref().take(lengths.len()).enumerate() {
            sum.runs += 1;
            let held =
                !matches!(o.fall, Some((_, Part::Fallback | Part::Before, _))) && o.error.is_none();
            sum.held += usize::from(held);
            let walked = held && o.fall.is_none() && o.steps_after >= gap.steps_after;
            sum.walked_on += usize::from(walked);
            sum.per_length[n].0 += 1;
            sum.per_length[n].1 += usize::from(walked);
            sum.step_in = sum.step_in.max(max_of(&o.step_in));
            sum.step_out = sum.step_out.max(max_of(&o.step_out));
            if !o.switch_in_window[0] {
                sum.step_in_no_switch = sum.step_in_no_switch.max(max_of(&o.step_in));
            }
            if !o.switch_in_window[1] {
                sum.step_out_no_switch = sum.step_out_no_switch.max(max_of(&o.step_out));
            }
            sum.step_walk = sum.step_walk.max(max_of(&o.step_walk));
            md += &format!(" {} |", cell(o, gap.steps_after));
        }
        md += "\n";
    }
    Ok((md, sum))
}
