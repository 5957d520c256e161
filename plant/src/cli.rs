//! The `plant` command line: cross-checking tools over the dynamics library.
//!
//! - `plant model --urdf` prints the model as URDF (rooted at `--support` foot).
//! - `plant dynamics` reads `{"states":[{"q":[17],"qd":[17],"qdd":[17]}]}` on stdin and writes
//!   `{"results":[{"tau":[17],"M":[[17]×17],"g":[17],"head_position":[3],"head_jacobian":[[17]×3]}]}`
//!   in the URDF's root frame, SI units. `tau` is Eq. (5): M q̈ + h + g + D q̇ (with friction).

use std::io::{Read, Write};
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use common::Side;
use serde::{Deserialize, Serialize};

use model::{
    crba, gravity_torques, inverse_dynamics_with_friction, point_jacobian, point_position, Data,
    Humanoid,
};

/// The plant: the paper's humanoid and its Newton–Euler dynamics.
#[derive(Debug, Parser)]
#[command(name = "plant", version, about)]
pub struct Args {
    /// Model file (URDF). Default: the shipped `model/humanoid.urdf`.
    #[arg(long, global = true)]
    pub model: Option<PathBuf>,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Which foot is link 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SupportArg {
    /// The right foot supports (the model file's own rooting).
    Right,
    /// The left foot supports (the tree re-rooted).
    Left,
}

impl From<SupportArg> for Side {
    fn from(s: SupportArg) -> Side {
        match s {
            SupportArg::Right => Side::Right,
            SupportArg::Left => Side::Left,
        }
    }
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print the model.
    Model {
        /// As URDF (the only format so far).
        #[arg(long)]
        urdf: bool,
        /// Root the tree at this foot.
        #[arg(long, value_enum, default_value = "right")]
        support: SupportArg,
    },
    /// The plant process: simulate behind iceoryx2 shared memory (see `plant::node`).
    Run(crate::node::RunArgs),
    /// Evaluate the dynamics of the states given as JSON on stdin.
    Dynamics {
        /// Root the tree at this foot.
        #[arg(long, value_enum, default_value = "right")]
        support: SupportArg,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Input {
    states: Vec<State>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct State {
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
}

#[derive(Debug, Serialize)]
struct Output {
    results: Vec<Result17>,
}

#[derive(Debug, Serialize)]
struct Result17 {
    tau: Vec<f64>,
    #[serde(rename = "M")]
    m: Vec<Vec<f64>>,
    g: Vec<f64>,
    head_position: [f64; 3],
    head_jacobian: Vec<Vec<f64>>,
}

/// Load the humanoid from `--model` or the shipped file.
pub fn load(model: &Option<PathBuf>) -> Result<Humanoid> {
    match model {
        None => Ok(Humanoid::default_model().context("the shipped model file is invalid")?),
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read model file {}", path.display()))?;
            Ok(Humanoid::from_urdf(&text)
                .with_context(|| format!("model file {}", path.display()))?)
        }
    }
}

/// Run a parsed command line, reading stdin and writing stdout.
pub fn run(args: Args) -> Result<()> {
    if let Command::Run(r) = &args.command {
        if args.model.is_some() {
            bail!("`plant run` simulates the shipped model; --model is for `model` and `dynamics`");
        }
        crate::node::run(r)?;
        return Ok(());
    }
    let humanoid = load(&args.model)?;
    match args.command {
        Command::Model { urdf, support } => {
            if !urdf {
                bail!("say which format: `plant model --urdf`");
            }
            print!("{}", model::urdf::write(humanoid.fixed(support.into())));
            Ok(())
        }
        Command::Run(_) => Ok(()),
        Command::Dynamics { support } => {
            let mut text = String::new();
            std::io::stdin()
                .read_to_string(&mut text)
                .context("cannot read stdin")?;
            let out = dynamics(&humanoid, support.into(), &text)?;
            let mut stdout = std::io::stdout().lock();
            serde_json::to_writer(&mut stdout, &out).context("cannot write stdout")?;
            writeln!(stdout).context("cannot write stdout")?;
            Ok(())
        }
    }
}

fn dynamics(humanoid: &Humanoid, support: Side, text: &str) -> Result<Output> {
    let input: Input = serde_json::from_str(text)
        .context("stdin is not {\"states\":[{\"q\":[17],\"qd\":[17],\"qdd\":[17]}]}")?;
    let model = humanoid.fixed(support);
    let (head_link, head_pos) = humanoid.head_point(support);
    let n = model.nq();
    let mut data = Data::new(model);
    let mut jac = vec![0.0; 3 * n];
    let mut results = Vec::with_capacity(input.states.len());
    for (k, s) in input.states.iter().enumerate() {
        let ctx = || format!("state {k}");
        gravity_torques(model, &mut data, &s.q).with_context(ctx)?;
        let g = data.tau.clone();
        crba(model, &mut data, &s.q).with_context(ctx)?;
        let head = point_position(&data, head_link, &head_pos);
        point_jacobian(model, &data, head_link, &head, &mut jac);
        let m = (0..n)
            .map(|i| (0..n).map(|j| data.mass_matrix[(i, j)]).collect())
            .collect();
        inverse_dynamics_with_friction(model, &mut data, &s.q, &s.qd, &s.qdd).with_context(ctx)?;
        results.push(Result17 {
            tau: data.tau.clone(),
            m,
            g,
            head_position: [head.x, head.y, head.z],
            head_jacobian: (0..3)
                .map(|r| (0..n).map(|c| jac[3 * c + r]).collect())
                .collect(),
        });
    }
    Ok(Output { results })
}
