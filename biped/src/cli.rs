//! The `biped` command: experiments (`biped walk`) and, later, the three-process launcher.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use crate::config::RunConfig;
use crate::report::Report;
use crate::runner::{Outcome, Runner};
use crate::svg;

/// Experiments with the paper's humanoid.
#[derive(Debug, Parser)]
#[command(name = "biped", version, about)]
pub struct Args {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// The main job: plant, vision and controller as three processes over iceoryx2.
    Run(crate::launch::RunArgs),
    /// Overlay the pictures of several `biped run` outputs (D = 25 and 50).
    Compare(crate::launch::CompareArgs),
    /// Walk in-process (plant, controller and the ψ source in one loop).
    Walk(WalkArgs),
    /// Stand with τh alone (no τt, no τw, ψd fixed) for a range of K_p.
    Stand(StandArgs),
    /// The walk with vision in the loop beside the same walk with true ψ at the same rate.
    VisionVsTruth(VisionVsTruthArgs),
    /// The gait's tables: each added term switched off in turn, and the robustness variations.
    GaitTable(GaitTableArgs),
    /// Controller gaps: the walk goes silent at instants across the gait, the balance fallback
    /// holds the robot, a new walk takes over (in-process).
    FallbackTable(FallbackTableArgs),
    /// The stand laws from t = 0: the balance law and the posture hold it replaces.
    StandLaws(StandLawsArgs),
    /// How much the fallback depends on its gains: each changed in turn, 10 s gaps from the
    /// named instants of two steps, a new walk after.
    FallbackSensitivity(FallbackSensitivityArgs),
    /// The wire contract (message layouts, topics, settings, constants, joint map) as JSON, a C
    /// header or Markdown.
    Contract(ContractArgs),
    /// A run's MCAP logs as CSV: `log.csv` and `psi.csv` from `run.mcap`, `controller.csv`
    /// from `controller.mcap`.
    Export(ExportArgs),
    /// The surveyed course map an estimator needs, as JSON: every marker sphere in Σ_R, Σ_R in
    /// the world, the camera model and the starting place.
    CourseMap(ConfigArgs),
    /// A config with every key at its value (defaults filled in), as TOML: the reference of the
    /// keys, and a starting point for your own file.
    Config(ConfigArgs),
    /// The paper's Section 5 beside ours: δq, δq̇ of Figs. 4–6 at D = 25 and 50, the step
    /// period and the step lengths of Fig. 7 over several runs, the pictures side by side.
    Section5(Section5Args),
    /// Identify the body parameters the paper does not give: sweep each over its plausible
    /// range (sensitivities of the Section 5 values) and fit them to the paper's numbers.
    Identify(IdentifyArgs),
    /// The walk over many estimator seeds at each D (and harder seeing conditions): a table
    /// of the steps reached and, where a run fell, what ψ was doing.
    Sweep(crate::sweep::SweepArgs),
    /// Play a recorded run (`run.mcap`) onto a domain in place of the plant: the recorded
    /// states, and the camera frames (or motion-capture ψ) made again from the recorded truth;
    /// every torque and ψ sent back is compared with the recorded one, bit for bit.
    Replay(plant::node::replay::ReplayArgs),
    /// The files of a domain left in /dev/shm and iceoryx2's directories, one a line; exits
    /// with status 1 if there are any (the scripts' check that nothing leaked). `--clean`
    /// first removes what the domain's killed processes left.
    Leftovers(LeftoversArgs),
}

/// `biped leftovers`.
#[derive(Debug, clap::Args)]
pub struct LeftoversArgs {
    /// The domain (as given to the processes' `--domain`; `biped run` uses `run-<its pid>`).
    #[arg(long)]
    pub domain: String,
    /// First remove the resources of the domain's dead nodes (processes killed with SIGKILL),
    /// as the next process to join the domain would.
    #[arg(long)]
    pub clean: bool,
}

fn leftovers(a: &LeftoversArgs) -> Result<()> {
    let domain =
        ipc::service::Domain::new(&a.domain).with_context(|| format!("--domain {}", a.domain))?;
    if a.clean {
        let joined = ipc::Participant::new(&domain, "leftovers")
            .with_context(|| format!("cannot join domain `{}` to clean it", a.domain))?;
        eprintln!(
            "cleaned {} dead node(s) of domain `{}`",
            joined.dead_nodes_cleaned(),
            a.domain
        );
    }
    let left = ipc::domain_files(&domain);
    for f in &left {
        println!("{}", f.display());
    }
    if !left.is_empty() {
        anyhow::bail!(
            "{} file(s) of domain `{}` left behind",
            left.len(),
            a.domain
        );
    }
    Ok(())
}

/// `biped export`.
#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// The MCAP files (`run.mcap`, `controller.mcap`).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Write CSV (the one export there is; the flag says what is asked for).
    #[arg(long)]
    pub csv: bool,
    /// Where the CSV files go (default: next to each MCAP file).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

fn export(a: &ExportArgs) -> Result<()> {
    if !a.csv {
        anyhow::bail!("say what to export: --csv");
    }
    for f in &a.files {
        let dir = a.out.clone().unwrap_or_else(|| {
            f.parent()
                .map(Path::to_path_buf)
                .unwrap_or_else(|| PathBuf::from("."))
        });
        for w in crate::analysis::export_csv(f, &dir)? {
            println!("{}", w.display());
        }
    }
    Ok(())
}

/// `biped config` and `biped course-map`: a config, keys set on top of it.
#[derive(Debug, clap::Args)]
pub struct ConfigArgs {
    /// A preset name or a TOML config.
    #[arg(long, default_value = "walk")]
    pub config: String,
    /// Set a config key, `section.key=value` (TOML value syntax, e.g.
    /// `camera.source="vision"`); repeatable.
    #[arg(long = "set")]
    pub set: Vec<String>,
}

impl ConfigArgs {
    /// The config with the keys set, validated, the camera's rate filled in as every process
    /// resolves it (200 Hz with `camera.source = "vision"` and no rate).
    pub fn load(&self) -> Result<RunConfig> {
        let mut cfg = RunConfig::load_set(&self.config, &self.set)?;
        cfg.camera.fill_camera_rate();
        cfg.validate()?;
        Ok(cfg)
    }
}

/// The course map of `cfg` as JSON: what an estimator of another language needs (spheres in
/// Σ_R, m; colours linear RGB; Σ_R in the world; the camera's size and field of view; the
/// prior head position of the first frame, world, m).
pub fn course_map(cfg: &RunConfig) -> serde_json::Value {
    let course = vision::Course::new(&cfg.course);
    let spheres: Vec<serde_json::Value> = course
        .markers
        .iter()
        .zip(&course.targets)
        .enumerate()
        .flat_map(|(k, (m, t))| {
            t.spheres.iter().map(move |s| {
                let c = m * s.centre;
                serde_json::json!({"marker": k, "centre": [c.x, c.y, c.z], "radius": s.radius, "colour": s.colour})
            })
        })
        .collect();
    let c = &cfg.camera;
    serde_json::json!({
        "reference_in_world": {"position": cfg.scene.target_position, "yaw": cfg.scene.target_yaw},
        "camera": {"width": c.width, "height": c.height, "hfov_deg": c.hfov_deg},
        "start_head": cfg.estimator.start_head,
        "max_head_speed": cfg.estimator.max_head_speed,
        "spheres": spheres,
    })
}

/// `biped contract`.
#[derive(Debug, clap::Args)]
pub struct ContractArgs {
    /// Print the C header instead of the JSON.
    #[arg(long)]
    pub c_header: bool,
    /// Write the JSON to this file instead of printing it (e.g. examples/python/wire.json).
    #[arg(long)]
    pub json_out: Option<PathBuf>,
    /// Write the C header to this file (e.g. examples/c/biped_wire.h).
    #[arg(long)]
    pub header_out: Option<PathBuf>,
    /// Print the contract as Markdown instead of the JSON (docs/wire.md).
    #[arg(long)]
    pub markdown: bool,
    /// Write the Markdown to this file (e.g. docs/wire.md).
    #[arg(long)]
    pub markdown_out: Option<PathBuf>,
}

/// The whole wire contract: the messages of `common::msg` and the plant's evaluation message,
/// the topic table, the constants and the joint map of the robot's model.
pub fn contract() -> Result<common::contract::Contract> {
    let humanoid = model::Humanoid::default_model()?;
    Ok(common::contract::contract(
        [common::contract::spec::<plant::eval::Truth>()],
        humanoid.joint_map(),
    )?)
}

/// The contract as the JSON the Python mirror loads (pretty, one trailing newline).
pub fn contract_json(c: &common::contract::Contract) -> Result<String> {
    Ok(serde_json::to_string_pretty(c)? + "\n")
}

fn contract_cmd(a: &ContractArgs) -> Result<()> {
    let c = contract()?;
    let json = contract_json(&c)?;
    let header = common::contract::c_header(&c);
    let mut printed = false;
    if let Some(p) = &a.json_out {
        std::fs::write(p, &json).with_context(|| format!("cannot write {}", p.display()))?;
        eprintln!("wrote {}", p.display());
        printed = true;
    }
    if let Some(p) = &a.header_out {
        std::fs::write(p, &header).with_context(|| format!("cannot write {}", p.display()))?;
        eprintln!("wrote {}", p.display());
        printed = true;
    }
    let markdown = common::contract::markdown(&c);
    if let Some(p) = &a.markdown_out {
        std::fs::write(p, &markdown).with_context(|| format!("cannot write {}", p.display()))?;
        eprintln!("wrote {}", p.display());
        printed = true;
    }
    if a.c_header {
        print_out(&header)?;
    } else if a.markdown {
        print_out(&markdown)?;
    } else if !printed {
        print_out(&json)?;
    }
    Ok(())
}

/// Writes `text` to stdout; a closed pipe (`| head`) is an error, not a panic.
fn print_out(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .context("cannot write to stdout")
}

/// `biped identify`.
#[derive(Debug, clap::Args)]
pub struct IdentifyArgs {
    /// A preset name (`walk`, `paper`) or a TOML config.
    #[arg(long, default_value = "walk")]
    pub config: String,
    /// Set a config key, `section.key=value`; repeatable.
    #[arg(long = "set")]
    pub set: Vec<String>,
    /// The parameters (comma-separated): trunk_yaw, trunk_transverse, arms, arm_com, legs,
    /// head, foot_length, heel; all of them when not given.
    #[arg(long, value_delimiter = ',')]
    pub params: Vec<String>,
    /// Values per parameter, evenly over its plausible range.
    #[arg(long, default_value_t = 5)]
    pub points: usize,
    /// Runs per D and value (initial speeds 0, ±0.02 m/s, … off the config's).
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Fit: coordinate descent over the parameters this many passes (0: sweep each about the
    /// shipped body only).
    #[arg(long, default_value_t = 0)]
    pub passes: usize,
    /// Threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Output directory (`identify.md`, `identify.json`).
    #[arg(long, default_value = "out/identify")]
    pub out: PathBuf,
}

fn identify(a: &IdentifyArgs) -> Result<()> {
    use crate::identify::{fit, markdown, sweep};
    let cfg = RunConfig::load_set(&a.config, &a.set)?;
    cfg.validate()?;
    let params: Vec<crate::body::Param> = if a.params.is_empty() {
        crate::body::PARAMS.to_vec()
    } else {
        a.params
            .iter()
            .map(|p| crate::body::Param::from_name(p.trim()))
            .collect::<Result<_>>()?
    };
    let steps = cfg.run.steps;
    // Runs: both D, `runs` each, per reading; a reading per grid point (and the fit's start).
    let per_reading = 2 * a.runs.max(1) as u64;
    let per_sweep = a.points as u64 * per_reading;
    let (md, json) = if a.passes == 0 {
        let base = crate::body::Body::default();
        let bar = measure::progress::runs(params.len() as u64 * per_sweep, "identify");
        let sweeps: Vec<_> = params
            .iter()
            .map(|p| sweep(&cfg, &base, *p, a.points, a.runs, a.threads, &bar))
            .collect::<Result<_>>()?;
        bar.finish_and_clear();
        (
            format!(
                "Each parameter swept alone about the shipped body ({}, {} runs per D and value):\n\n{}",
                cfg.name,
                a.runs,
                markdown(&sweeps, steps)
            ),
            serde_json::to_string_pretty(&sweeps)?,
        )
    } else {
        let total = per_reading + a.passes as u64 * params.len() as u64 * per_sweep;
        let bar = measure::progress::runs(total, "identify");
        let (body, err, sweeps) = fit(&cfg, &params, a.points, a.runs, a.passes, a.threads, &bar)?;
        bar.finish_and_clear();
        (
            format!(
                "Fit ({}, {} passes, {} runs per D and value): {} (error {err:.3})\n\nThe last pass, each parameter about the fitted body:\n\n{}",
                cfg.name,
                a.passes,
                a.runs,
                body.label(),
                markdown(&sweeps, steps)
            ),
            serde_json::to_string_pretty(&(body, err, sweeps))?,
        )
    };
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    std::fs::write(a.out.join("identify.md"), &md)?;
    std::fs::write(a.out.join("identify.json"), json + "\n")?;
    println!("{md}");
    Ok(())
}

/// `biped section5`.
#[derive(Debug, clap::Args)]
pub struct Section5Args {
    /// A preset name (`walk`, `paper`) or a TOML config.
    #[arg(long, default_value = "walk")]
    pub config: String,
    /// Set a config key, `section.key=value` (TOML value syntax); repeatable.
    #[arg(long = "set")]
    pub set: Vec<String>,
    /// Runs per D; the first is the nominal run of the table and the pictures. With ψ from
    /// the camera they differ by the seed (`camera.seed` = `estimator.seed`) (the config's, +1, +2, …: independent samples);
    /// with true ψ by the initial speed (0, −s, +s, −2s, … off the config's).
    #[arg(long, default_value_t = 10)]
    pub runs: usize,
    /// s: the initial-speed step between runs with true ψ, m/s.
    #[arg(long, default_value_t = 0.02)]
    pub speed_step: f64,
    /// Where ψ comes from; give it twice (`--source truth --source vision`) for both.
    #[arg(long, value_enum, default_values_t = vec![SourceArg::Truth])]
    pub source: Vec<SourceArg>,
    /// Output directory: `section5_<source>.md` / `.json` and the pictures in `<source>/`.
    #[arg(long, default_value = "out/section5")]
    pub out: PathBuf,
    /// Threads (runs in parallel).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Set a body parameter, `name=value` (`biped identify` lists them); repeatable.
    #[arg(long = "body")]
    pub body: Vec<String>,
}

/// `name=value` body parameters.
pub fn parse_body(items: &[String]) -> Result<crate::body::Body> {
    let mut b = crate::body::Body::default();
    for kv in items {
        let (k, v) = kv
            .split_once('=')
            .with_context(|| format!("--body `{kv}`: expected NAME=VALUE"))?;
        let v: f64 = v
            .trim()
            .parse()
            .with_context(|| format!("--body `{kv}`: not a number"))?;
        b.set.push((crate::body::Param::from_name(k.trim())?, v));
    }
    b.humanoid()?;
    Ok(b)
}

fn section5(a: &Section5Args) -> Result<()> {
    use crate::section5::{run_d, write_figures, Comparison, PAPER_D};
    let base = RunConfig::load_set(&a.config, &a.set)?;
    let limit = crate::section5::twist_limit()?;
    let body = parse_body(&a.body)?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let mut done = Vec::new();
    for src in &a.source {
        let mut cfg = base.clone();
        cfg.camera.source = (*src).into();
        cfg.camera.fill_camera_rate();
        let name = match src {
            SourceArg::Truth => "truth",
            SourceArg::Vision => "vision",
        };
        let mut sets = Vec::new();
        let mut nominal = Vec::new();
        let bar = measure::progress::runs(
            (PAPER_D.len() * a.runs.max(1)) as u64,
            format!("section5, ψ from {name}"),
        );
        for d in PAPER_D {
            bar.set_message(format!("D = {d}"));
            let (set, o) = run_d(&cfg, &body, d, a.runs, a.speed_step, a.threads, &bar)?;
            sets.push(set);
            nominal.push(o);
        }
        bar.finish_and_clear();
        write_figures(&a.out.join(name), &sets, &nominal, name)?;
        let c = Comparison::new(name, &cfg.name, sets, limit, cfg.run.steps);
        let md = c.markdown();
        println!("{md}");
        std::fs::write(a.out.join(format!("section5_{name}.md")), &md)?;
        std::fs::write(a.out.join(format!("section5_{name}.svg")), c.ratio_plot())?;
        std::fs::write(
            a.out.join(format!("section5_{name}.json")),
            serde_json::to_string_pretty(&c)? + "\n",
        )?;
        println!(
            "pictures: {}/{{phase_waist,phase_shoulder_right,phase_shoulder_left,step_lengths}}.svg, the table: {}\n",
            a.out.join(name).display(),
            a.out.join(format!("section5_{name}.svg")).display()
        );
        done.push(c);
    }
    if let [t, v] = done.as_slice() {
        let md = crate::section5::side_by_side(t, v);
        println!("Side by side (peak-to-peak / per cycle, the nominal runs):\n\n{md}");
        std::fs::write(
            a.out
                .join(format!("section5_{}_vs_{}.md", t.source, v.source)),
            md,
        )?;
    }
    Ok(())
}

/// `biped fallback-sensitivity`.
#[derive(Debug, clap::Args)]
pub struct FallbackSensitivityArgs {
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

fn fallback_sensitivity(a: &FallbackSensitivityArgs) -> Result<()> {
    use crate::fallback::{balance_variants, gait_instants, run_gap, Gap, Part};
    let cfg = RunConfig::load("walk")?;
    let mut head = "| fallback's gains |".to_string();
    let mut rule = "|---|".to_string();
    for d in &a.d {
        head += &format!(" D = {d}: gaps held | new walk {} steps |", a.steps_after);
        rule += "---|---|";
    }
    println!("{head}\n{rule}");
    let instants: Vec<_> =
        a.d.iter()
            .map(|&d| gait_instants(&cfg, d, 16, 2, 0.05).map(|(_, named)| named))
            .collect::<Result<_>>()?;
    let variants = balance_variants();
    let runs = variants.len() * instants.iter().map(Vec::len).sum::<usize>();
    let bar = measure::progress::runs(runs as u64, "fallback-sensitivity");
    for v in variants {
        let mut line = format!("| {} |", v.name);
        for (&d, named) in a.d.iter().zip(&instants) {
            let (mut held, mut walked) = (0, 0);
            let mut cfg = cfg.clone();
            (v.apply)(&mut cfg.plant.fallback);
            for i in named {
                let gap = Gap {
                    steps_after: a.steps_after,
                    ..Gap::new(i.t, a.gap)
                };
                let o = run_gap(&cfg, d, &gap)?;
                let ok = !matches!(o.fall, Some((_, Part::Fallback | Part::Before, _)));
                held += usize::from(ok);
                walked += usize::from(o.fall.is_none() && o.steps_after >= a.steps_after);
                bar.inc(1);
            }
            line += &format!(" {held} of {} | {walked} of {} |", named.len(), named.len());
        }
        println!("{line}");
    }
    bar.finish_and_clear();
    Ok(())
}

/// `biped stand-laws`.
#[derive(Debug, clap::Args)]
pub struct StandLawsArgs {
    /// Seconds to stand.
    #[arg(long, default_value_t = 60.0)]
    pub seconds: f64,
}

fn stand_laws(a: &StandLawsArgs) -> Result<()> {
    use crate::fallback::stand_from_start;
    println!(
        "| start | variant | law | outcome | support foot rolls onto its edge at | centre of mass \
         ahead of the support ankle then |\n|---|---|---|---|---|---|"
    );
    for preset in ["walk", "paper"] {
        let base = RunConfig::load(preset)?;
        let variants: [(&str, f64, f64); 5] = [
            ("nominal", 1.0, 1.0),
            ("trunk mass × 0.9", 0.9, 1.0),
            ("trunk mass × 1.1", 1.1, 1.0),
            ("friction × 0.9", 1.0, 0.9),
            ("friction × 1.1", 1.0, 1.1),
        ];
        for (name, mass, friction) in variants {
            let mut cfg = base.clone();
            cfg.plant.trunk_mass_scale *= mass;
            cfg.plant.friction *= friction;
            let humanoid = model::Humanoid::default_model()?;
            let laws: [(&str, Box<dyn laws::ControlLaw>); 2] = [
                (
                    "stand (balance)",
                    Box::new(laws::Balance::with_defaults(humanoid)),
                ),
                ("posture hold", Box::new(laws::posture::PostureHold::new())),
            ];
            for (law_name, mut law) in laws {
                let o = stand_from_start(&cfg, law.as_mut(), a.seconds)?;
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
                    "| {preset} (initial speed {} m/s) | {name} | {law_name} | {outcome} | {rolled} | {ahead} |",
                    cfg.plant.initial_speed
                );
            }
        }
    }
    Ok(())
}

/// `biped fallback-table`.
#[derive(Debug, clap::Args)]
pub struct FallbackTableArgs {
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
    /// A preset name or a TOML config.
    #[arg(long, default_value = "walk")]
    pub config: String,
}

fn fallback_table(a: &FallbackTableArgs) -> Result<()> {
    use crate::fallback::{gait_instants, table, Gap};
    let mut cfg = RunConfig::load(&a.config)?;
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
            a.config,
            a.trunk_mass,
            a.friction,
            a.ramp,
            hold,
            cfg.controller.vla.restart_ramp,
            a.steps_after
        );
        for (&d, named) in a.d.iter().zip(&named) {
            let (md, sum) = table(&cfg, d, named, &a.gaps, &base, |_| bar.inc(1))?;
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

/// `biped gait-table`.
#[derive(Debug, clap::Args)]
pub struct GaitTableArgs {
    /// Which table: `ablation`, `robustness` or `both`.
    #[arg(long, default_value = "both")]
    pub table: String,
    /// D values, N·m.
    #[arg(long = "d", default_values_t = vec![25.0, 50.0])]
    pub d: Vec<f64>,
    /// Steps per run.
    #[arg(long, default_value_t = 100)]
    pub steps: u32,
    /// A preset name or a TOML config.
    #[arg(long, default_value = "walk")]
    pub config: String,
    /// Set a config key, `section.key=value`; repeatable.
    #[arg(long = "set")]
    pub set: Vec<String>,
}

fn gait_table(a: &GaitTableArgs) -> Result<()> {
    use crate::experiments::{ablations, robustness, table};
    let base = RunConfig::load_set(&a.config, &a.set)?;
    if a.table == "ablation" || a.table == "both" {
        println!(
            "Each term switched off ({}, {} steps):\n",
            a.config, a.steps
        );
        table(&base, &ablations(), &a.d, a.steps)?;
        println!();
    }
    if a.table == "robustness" || a.table == "both" {
        println!("Robustness ({}, {} steps):\n", a.config, a.steps);
        table(&base, &robustness(), &a.d, a.steps)?;
    }
    if !["ablation", "robustness", "both"].contains(&a.table.as_str()) {
        anyhow::bail!("--table {}: must be ablation, robustness or both", a.table);
    }
    Ok(())
}

/// `biped stand`.
#[derive(Debug, clap::Args)]
pub struct StandArgs {
    /// K_p values to try, N/m (the same along x, y, z).
    #[arg(long, value_delimiter = ',', default_values_t = vec![1000.0, 2000.0, 3000.0, 4000.0, 6000.0, 8000.0, 10000.0, 15000.0, 20000.0, 40000.0])]
    pub kp: Vec<f64>,
    /// Seconds to stand.
    #[arg(long, default_value_t = 30.0)]
    pub seconds: f64,
    /// A preset name or a TOML config (its controller terms are switched off but τh).
    #[arg(long, default_value = "paper")]
    pub config: String,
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

fn stand(a: &StandArgs) -> Result<()> {
    let base = RunConfig::load(&a.config)?;
    println!(
        "{:>10} {:>8} {:>10} {:>12}  outcome",
        "Kp [N/m]", "stood", "time [s]", "sag [mm]"
    );
    let bar = measure::progress::runs(a.kp.len() as u64, "stand");
    for &kp in &a.kp {
        let cfg = stand_config(&base, kp, a.seconds);
        cfg.validate()?;
        let mut r = Runner::new(&cfg)?;
        let o = r.run(None, |_, _| {})?;
        bar.inc(1);
        let why = o.fall.clone().or(o.error.clone());
        println!(
            "{kp:>10} {:>8} {:>10.2} {:>12.1}  {}",
            why.is_none(),
            o.sim_time,
            (o.head_start - o.head_min) * 1000.0,
            why.unwrap_or_else(|| "stood".into())
        );
    }
    bar.finish_and_clear();
    Ok(())
}

/// Which walks: the D values, the step limit and the configuration (`biped walk` and
/// `biped vision-vs-truth`).
#[derive(Debug, clap::Args)]
pub struct WalkSelection {
    /// D of Eq. (9), N·m; give it twice (`--d 25 --d 50`) to run both.
    #[arg(long = "d", default_values_t = vec![25.0, 50.0])]
    pub d: Vec<f64>,
    /// Stop after this many steps (overrides the config's `run.steps`).
    #[arg(long)]
    pub steps: Option<u32>,
    /// A preset name (`walk`, the gait; `paper`, the law as printed) or a TOML config file.
    #[arg(long, default_value = "walk")]
    pub config: String,
    /// Set a config key, `section.key=value` (TOML value syntax); repeatable.
    #[arg(long = "set")]
    pub set: Vec<String>,
}

impl WalkSelection {
    /// The configuration: the preset or file, `--set` applied, `--steps` if given.
    pub fn config(&self) -> Result<RunConfig> {
        let mut cfg = RunConfig::load_set(&self.config, &self.set)?;
        if let Some(s) = self.steps {
            cfg.run.steps = s;
        }
        Ok(cfg)
    }
}

/// `biped vision-vs-truth`.
#[derive(Debug, clap::Args)]
pub struct VisionVsTruthArgs {
    /// The walks.
    #[command(flatten)]
    pub walks: WalkSelection,
    /// Output directory: `d<D>/truth`, `d<D>/vision` and `vision_vs_truth.md`.
    #[arg(long, default_value = "out/vision")]
    pub out: PathBuf,
}

/// One row of the side-by-side table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SideBySide {
    /// D, N·m.
    pub d: f64,
    /// `truth` or `vision`.
    pub source: String,
    /// Forward steps.
    pub steps: u32,
    /// Why it stopped early, if it did.
    pub fall: Option<String>,
    /// Simulated time, s.
    pub sim_time: f64,
    /// Frames with a valid ψ / frames (1 for truth).
    pub psi_valid_share: f64,
    /// Mean and 95th-percentile position error of ψ, mm (0 for truth).
    pub psi_error_mean_mm: f64,
    /// See `psi_error_mean_mm`.
    pub psi_error_p95_mm: f64,
    /// Control periods on a held ψ, and with τh = 0 (ψ too old).
    pub psi_held: u64,
    /// See `psi_held`.
    pub psi_dropped: u64,
}

/// Run the walk for each D with ψ from the true head pose and from the camera, both at the
/// camera rate (`camera.rate_hz`, [`vision::config::CAMERA_RATE_HZ`] if 0), and write the
/// side-by-side table.
pub fn vision_vs_truth(a: &VisionVsTruthArgs) -> Result<Vec<SideBySide>> {
    let mut base = a.walks.config()?;
    if base.camera.rate_hz == 0.0 {
        base.camera.rate_hz = vision::config::CAMERA_RATE_HZ;
    }
    let mut rows = Vec::new();
    for &d in &a.walks.d {
        for source in [vision::Source::Truth, vision::Source::Vision] {
            let mut cfg = base.clone();
            cfg.camera.source = source;
            let name = if source == vision::Source::Truth {
                "truth"
            } else {
                "vision"
            };
            let (o, r) = walk_one(&cfg, d, &a.out.join(format!("d{d}")).join(name))?;
            let e = o.psi_errors.clone().unwrap_or_default();
            let u = o.psi_use.unwrap_or_default();
            rows.push(SideBySide {
                d,
                source: name.into(),
                steps: r.steps,
                fall: r.fall_reason.clone(),
                sim_time: o.sim_time,
                psi_valid_share: if e.frames > 0 {
                    e.valid as f64 / e.frames as f64
                } else {
                    1.0
                },
                psi_error_mean_mm: e.position_mean_mm,
                psi_error_p95_mm: e.position_p95_mm,
                psi_held: u.held,
                psi_dropped: u.dropped,
            });
        }
    }
    let mut md = format!(
        "# The walk with ψ from the camera beside true ψ ({}, ψ at {} Hz)\n\n| D | ψ | steps | stopped | simulated s | valid ψ | error mean / p95 mm | held / τh = 0 periods |\n|---|---|---|---|---|---|---|---|\n",
        base.name, base.camera.rate_hz
    );
    for r in &rows {
        md += &format!(
            "| {} | {} | {} | {} | {:.1} | {:.1} % | {:.2} / {:.2} | {} / {} |\n",
            r.d,
            r.source,
            r.steps,
            r.fall.as_deref().unwrap_or("no"),
            r.sim_time,
            100.0 * r.psi_valid_share,
            r.psi_error_mean_mm,
            r.psi_error_p95_mm,
            r.psi_held,
            r.psi_dropped
        );
    }
    std::fs::create_dir_all(&a.out)?;
    let path = a.out.join("vision_vs_truth.md");
    std::fs::write(&path, &md).with_context(|| format!("cannot write {}", path.display()))?;
    std::fs::write(
        a.out.join("vision_vs_truth.json"),
        serde_json::to_string_pretty(&rows)? + "\n",
    )?;
    println!("{md}\ntable: {}", path.display());
    Ok(rows)
}

/// `--source`: where ψ comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SourceArg {
    /// The plant's motion capture: the true head pose, no camera.
    Truth,
    /// The head camera (rendered by the plant) and the estimator (the vision process).
    Vision,
}

impl From<SourceArg> for vision::Source {
    fn from(s: SourceArg) -> Self {
        match s {
            SourceArg::Truth => vision::Source::Truth,
            SourceArg::Vision => vision::Source::Vision,
        }
    }
}

/// `biped walk`.
#[derive(Debug, clap::Args)]
pub struct WalkArgs {
    /// The walks (several D values are overlaid).
    #[command(flatten)]
    pub walks: WalkSelection,
    /// Output directory.
    #[arg(long, default_value = "out/walk")]
    pub out: PathBuf,
    /// Override `camera.source`: `truth` (the true head pose) or `vision` (the head camera
    /// and the estimator in the loop).
    #[arg(long, value_enum)]
    pub source: Option<SourceArg>,
    /// Override `camera.rate_hz`, frames per simulated second (`--source vision` with a rate
    /// of 0 in the config uses 200).
    #[arg(long)]
    pub rate_hz: Option<f64>,
}

/// Run a parsed command line.
pub fn run(args: Args) -> Result<()> {
    match args.command {
        Command::Run(a) => crate::launch::run(&a).map(|_| ()),
        Command::Compare(a) => crate::launch::compare(&a),
        Command::Walk(w) => walk(&w),
        Command::VisionVsTruth(a) => vision_vs_truth(&a).map(|_| ()),
        Command::Contract(a) => contract_cmd(&a),
        Command::Export(a) => export(&a),
        Command::Replay(a) => {
            let s = plant::node::replay::run(&a)?;
            if s.differing > 0 || s.unanswered > 0 {
                eprintln!("replay: the answers differ from the recording (see above)");
            }
            Ok(())
        }
        Command::CourseMap(a) => {
            let cfg = a.load()?;
            print_out(&(serde_json::to_string_pretty(&course_map(&cfg))? + "\n"))
        }
        Command::Config(a) => {
            let cfg = a.load()?;
            print_out(&cfg.to_toml()?)
        }
        Command::Stand(a) => stand(&a),
        Command::GaitTable(a) => gait_table(&a),
        Command::FallbackTable(a) => fallback_table(&a),
        Command::StandLaws(a) => stand_laws(&a),
        Command::FallbackSensitivity(a) => fallback_sensitivity(&a),
        Command::Section5(a) => section5(&a),
        Command::Identify(a) => identify(&a),
        Command::Sweep(a) => crate::sweep::sweep(&a).map(|_| ()),
        Command::Leftovers(a) => leftovers(&a),
    }
}

/// One D: run, write the log, report and pictures into `dir`. Returns the outcome and report.
pub fn walk_one(cfg: &RunConfig, d: f64, dir: &Path) -> Result<(Outcome, Report)> {
    let mut cfg = cfg.clone();
    cfg.controller.vla.d = d;
    cfg.validate()?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    // The report takes its space now: a log that fills the disk does not take it.
    let path = dir.join("report.json");
    common::outfile::reserve(&path, common::outfile::SUMMARY_BYTES)
        .with_context(|| format!("cannot reserve {}", path.display()))?;
    let mut runner = Runner::new(&cfg)?;
    let outcome = runner.run(Some(dir), |s, steps| {
        eprint!(
            "\r  D = {d}: t = {:6.1} s, {steps} steps, support {}   ",
            s.t,
            s.support.name()
        );
    })?;
    eprintln!();
    let mut report = Report::new(&cfg.name, d, &outcome, cfg.run.steady_after_switches);
    report.psi_source = match cfg.camera.source {
        vision::Source::Vision => "vision",
        vision::Source::Truth => "truth",
    }
    .into();
    common::outfile::write(&path, serde_json::to_string_pretty(&report)? + "\n")?;
    let pictures = write_pictures(
        dir,
        &[(d, &outcome)],
        cfg.run.frame_rate,
        report.steady_from_s,
    )
    .and_then(|()| {
        std::fs::write(
            dir.join("gait.svg"),
            svg::strobe(
                &outcome.frames,
                (cfg.run.frame_rate / 4.0).max(1.0) as usize,
            ),
        )?;
        std::fs::write(
            dir.join("gait.html"),
            svg::animation(
                &format!("{} D = {d}", cfg.name),
                &outcome.frames,
                &crate::runner::box_sizes(runner.plant.humanoid()),
                cfg.run.frame_rate,
            ),
        )?;
        Ok(())
    });
    pictures_written(pictures)?;
    Ok((outcome, report))
}

/// The pictures of a run are its last output: a full disk leaves them out (said, and the run
/// still succeeds: its report and logs are written); any other failure is an error.
pub fn pictures_written(r: Result<()>) -> Result<()> {
    match r {
        Err(e)
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.raw_os_error() == Some(28))
            }) =>
        {
            eprintln!("biped: pictures not written (the disk is full): {e:#}");
            Ok(())
        }
        r => r,
    }
}

const COLORS: [&str; 4] = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd"];

/// Phase portraits (Figs. 4–6) and step lengths (Fig. 7) of one or more runs, overlaid.
pub fn write_pictures(
    dir: &Path,
    runs: &[(f64, &Outcome)],
    _fps: f64,
    steady_from: f64,
) -> Result<()> {
    let portraits = [
        ("phase_waist.svg", "Waist joint 8 (Fig. 4)", 0usize),
        (
            "phase_shoulder_right.svg",
            "Right shoulder joint 11 (Fig. 5)",
            1,
        ),
        (
            "phase_shoulder_left.svg",
            "Left shoulder joint 14 (Fig. 6)",
            2,
        ),
    ];
    for (file, title, which) in portraits {
        let lines: Vec<svg::Line> = runs
            .iter()
            .enumerate()
            .map(|(k, (d, o))| {
                let s = [&o.waist, &o.shoulder_right, &o.shoulder_left][which];
                let from = if runs.len() == 1 { steady_from } else { 0.0 };
                let points =
                    s.t.iter()
                        .zip(s.q.iter().zip(&s.qd))
                        .filter(|(t, _)| **t >= from)
                        .map(|(_, (q, v))| (*q, *v))
                        .collect();
                svg::Line {
                    name: format!("D = {d} N·m"),
                    color: COLORS[k % 4],
                    points,
                    markers: false,
                }
            })
            .collect();
        std::fs::write(
            dir.join(file),
            svg::plot(title, "angle [rad]", "angular velocity [rad/s]", &lines),
        )?;
    }
    let lines: Vec<svg::Line> = runs
        .iter()
        .enumerate()
        .map(|(k, (d, o))| svg::Line {
            name: format!("D = {d} N·m"),
            color: COLORS[k % 4],
            points: o
                .step_lengths
                .iter()
                .enumerate()
                .map(|(i, l)| ((i + 1) as f64, *l))
                .collect(),
            markers: true,
        })
        .collect();
    std::fs::write(
        dir.join("step_lengths.svg"),
        svg::plot("Step length (Fig. 7)", "step", "step length [m]", &lines),
    )?;
    Ok(())
}

fn walk(w: &WalkArgs) -> Result<()> {
    let mut cfg = w.walks.config()?;
    if let Some(s) = w.source {
        cfg.camera.source = s.into();
        cfg.camera.fill_camera_rate();
    }
    if let Some(r) = w.rate_hz {
        cfg.camera.rate_hz = r;
    }
    for d in &w.walks.d {
        if !d.is_finite() {
            anyhow::bail!("--d {d}: must be finite");
        }
    }
    let single = w.walks.d.len() == 1;
    let mut runs = Vec::new();
    for &d in &w.walks.d {
        let dir = if single {
            w.out.clone()
        } else {
            w.out.join(format!("d{d}"))
        };
        let (o, r) = walk_one(&cfg, d, &dir)?;
        println!(
            "D = {d}: {} steps, {}; {:.1} s simulated in {:.2} s ({:.0}x real time)",
            r.steps,
            r.fall_reason
                .as_deref()
                .map_or("did not fall".to_string(), |f| format!("stopped: {f}")),
            r.sim_time_s,
            r.wall_time_s,
            r.speed_x_real_time
        );
        if let Some(e) = &r.psi_errors {
            println!("  ψ from the camera: {}", e.line());
        }
        if let Some(u) = &r.psi_use {
            println!("  ψ used: {}", u.line());
        }
        if let Some(e) = &r.psi_used_errors {
            println!(
                "  ψ used by the controller against the truth: {}",
                e.error_line()
            );
        }
        println!("  report   {}", dir.join("report.json").display());
        if cfg.run.log {
            println!(
                "  logs     {}, {} (biped export --csv turns them into CSV)",
                dir.join("run.mcap").display(),
                dir.join("controller.mcap").display()
            );
        } else {
            println!("  no logs (run.log = false)");
        }
        println!("  pictures {}/{{phase_waist,phase_shoulder_right,phase_shoulder_left,step_lengths,gait}}.svg, gait.html", dir.display());
        runs.push((d, o));
    }
    if !single {
        let refs: Vec<(f64, &Outcome)> = runs.iter().map(|(d, o)| (*d, o)).collect();
        pictures_written(write_pictures(&w.out, &refs, cfg.run.frame_rate, 0.0))?;
        println!("overlaid pictures: {}/{{phase_waist,phase_shoulder_right,phase_shoulder_left,step_lengths}}.svg", w.out.display());
    }
    Ok(())
}
