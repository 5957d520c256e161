//! `controller`: the controller process (see `controller run --help`).
use clap::Parser;

/// The controller process of the biped HIL setup.
#[derive(Debug, Parser)]
#[command(name = "controller", version, about)]
enum Cli {
    /// Answer the plant's states with torques over iceoryx2.
    Run(controller::node::RunArgs),
}

fn main() -> std::process::ExitCode {
    let Cli::Run(args) = Cli::parse();
    match controller::node::run(&args) {
        Ok(_) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("controller: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
