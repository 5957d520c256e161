//! `plant`: the humanoid dynamics command line (see `plant --help`).
use clap::Parser;

fn main() -> std::process::ExitCode {
    match plant::cli::run(plant::cli::Args::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("plant: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
