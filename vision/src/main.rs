//! `vision`: the vision process (see `vision run --help`).
use clap::Parser;

/// The vision process of the biped HIL setup.
#[derive(Debug, Parser)]
#[command(name = "vision", version, about)]
enum Cli {
    /// Estimate ψ from the plant's camera frames over iceoryx2.
    Run(vision::node::RunArgs),
}

fn main() -> std::process::ExitCode {
    let Cli::Run(args) = Cli::parse();
    match vision::node::run(&args) {
        Ok(_) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("vision: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
