//! `biped-view`: the live view of a run (see `biped-view --help`).
use clap::Parser;

/// Serve a running domain over the Foxglove WebSocket protocol on 127.0.0.1 (`ws://127.0.0.1:PORT`):
/// the robot in Foxglove's 3-D panel, joint angles, ψ, hop timings and events.
#[derive(Debug, Parser)]
#[command(name = "biped-view", version)]
struct Cli {
    #[command(flatten)]
    args: view::ViewArgs,
}

fn main() -> std::process::ExitCode {
    match view::view(&Cli::parse().args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("biped-view: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
