//! The command-line arguments every process of a run shares.

/// `--config`, `--domain` and `--no-log`, the same for the plant, vision and controller
/// processes (each flattens this into its own `run` arguments).
#[derive(Debug, Clone, clap::Args)]
pub struct PeerArgs {
    /// A preset name (`walk`, `paper`) or a TOML config file.
    #[arg(long, default_value = "walk")]
    pub config: String,
    /// Run prefix of the iceoryx2 services (letters, digits, `-`).
    #[arg(long, default_value = crate::service::DEFAULT_DOMAIN)]
    pub domain: String,
    /// Write no MCAP log (as `run.log = false`, for this process only).
    #[arg(long)]
    pub no_log: bool,
}

impl PeerArgs {
    /// Whether this process writes its MCAP log: `run.log` of `file` and no `--no-log`.
    pub fn logs(&self, file: &crate::config::ConfigFile) -> bool {
        file.run.log && !self.no_log
    }
}
