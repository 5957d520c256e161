//! `biped`: experiments and the launcher (see `biped --help`).
use clap::Parser;

fn main() -> std::process::ExitCode {
    match biped::cli::run(biped::cli::Args::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("biped: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
