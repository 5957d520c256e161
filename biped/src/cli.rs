//! The `biped` command line: the launcher of the main job (`biped run`, [`crate::launch`]), the
//! in-process walk ([`crate::walk`]), the experiments ([`crate::experiments`], one file each)
//! and the tools (contract, config, course map, export, replay, leftovers).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use crate::config::RunConfig;
use crate::experiments;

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
    Walk(crate::walk::WalkArgs),
    /// Stand with τh alone (no τt, no τw, ψd fixed) for a range of K_p.
    Stand(crate::experiments::stand::StandArgs),
    /// The walk with vision in the loop beside the same walk with true ψ at the same rate.
    VisionVsTruth(crate::experiments::vision_vs_truth::VisionVsTruthArgs),
    /// The gait's tables: each added term switched off in turn, and the robustness variations.
    GaitTable(crate::experiments::gait_table::GaitTableArgs),
    /// Controller gaps: the walk goes silent at instants across the gait, the balance fallback
    /// holds the robot, a new walk takes over (in-process).
    FallbackTable(crate::experiments::fallback_table::FallbackTableArgs),
    /// The stand laws from t = 0: the balance law and the posture hold it replaces.
    StandLaws(crate::experiments::stand_laws::StandLawsArgs),
    /// How much the fallback depends on its gains: each changed in turn, 10 s gaps from the
    /// named instants of two steps, a new walk after.
    FallbackSensitivity(crate::experiments::fallback_sensitivity::FallbackSensitivityArgs),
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
    Section5(crate::experiments::section5::Section5Args),
    /// Identify the body parameters the paper does not give: sweep each over its plausible
    /// range (sensitivities of the Section 5 values) and fit them to the paper's numbers.
    Identify(crate::experiments::identify::IdentifyArgs),
    /// The walk over many estimator seeds at each D (and harder seeing conditions): a table
    /// of the steps reached and, where a run fell, what ψ was doing.
    Sweep(crate::experiments::sweep::SweepArgs),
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

/// Run a parsed command line.
pub fn run(args: Args) -> Result<()> {
    match args.command {
        Command::Run(a) => crate::launch::run(&a).map(|_| ()),
        Command::Compare(a) => crate::launch::compare(&a),
        Command::Walk(w) => crate::walk::run(&w),
        Command::VisionVsTruth(a) => experiments::vision_vs_truth::run(&a).map(|_| ()),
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
        Command::Stand(a) => experiments::stand::run(&a),
        Command::GaitTable(a) => experiments::gait_table::run(&a),
        Command::FallbackTable(a) => experiments::fallback_table::run(&a),
        Command::StandLaws(a) => experiments::stand_laws::run(&a),
        Command::FallbackSensitivity(a) => experiments::fallback_sensitivity::run(&a),
        Command::Section5(a) => experiments::section5::run(&a),
        Command::Identify(a) => experiments::identify::run(&a),
        Command::Sweep(a) => experiments::sweep::run(&a).map(|_| ()),
        Command::Leftovers(a) => leftovers(&a),
    }
}
