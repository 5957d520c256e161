//! The command-line arguments every process of a run shares.

/// `--config` and `--domain`, the same for the plant, vision and controller processes (each
/// flattens this into its own `run` arguments).
#[derive(Debug, Clone, clap::Args)]
pub struct PeerArgs {
    /// A preset name (`walk`, `paper`) or a TOML config file.
    #[arg(long, default_value = "walk")]
    pub config: String,
    /// Run prefix of the iceoryx2 services (letters, digits, `-`).
    #[arg(long, default_value = crate::service::DEFAULT_DOMAIN)]
    pub domain: String,
}
