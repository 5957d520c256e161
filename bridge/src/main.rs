//! `bridge run --domain A --listen tcp/127.0.0.1:7447` / `bridge run --domain B --connect
//! tcp/HOST:7447`: see the crate documentation.

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "bridge",
    about = "Join an iceoryx2 domain to a peer bridge over Zenoh"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Forward this domain's services to the peer bridge and the peer's into this domain,
    /// until SIGINT/SIGTERM.
    Run(bridge::run::RunArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run(args) => match bridge::run::run(&args) {
            Ok(_) => std::process::ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("bridge: error: {e:#}");
                std::process::ExitCode::FAILURE
            }
        },
    }
}
