//! The vision process: subscribes to the plant's state and publishes ψ (the head's pose in the
//! target frame) with its capture time. `--source truth` copies the true head pose (no
//! rendering); `--source vision` renders the head camera's view and estimates ψ from the image
//! ([`crate::pipeline`], the same code as the in-process runner's).

use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use common::config::ConfigFile;
use common::ipc::{monotonic_ns, Participant, WaitStrategy};
use common::msg::{state_flags, HeadPoseMsg, PlantState as StateMsg};
use common::service::{Domain, Topic};

use crate::config::{Source, VisionConfig};
use crate::pipeline::{frame_every, PsiErrorStats, PsiSource};

/// `vision run`.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// The config and the domain.
    #[command(flatten)]
    pub peer: common::cli::PeerArgs,
    /// Override `vision.source`.
    #[arg(long, value_enum)]
    pub source: Option<SourceArg>,
}

/// `--source`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SourceArg {
    /// The plant's true head pose.
    Truth,
    /// The head camera and the estimator.
    Vision,
}

impl From<SourceArg> for Source {
    fn from(s: SourceArg) -> Self {
        match s {
            SourceArg::Truth => Source::Truth,
            SourceArg::Vision => Source::Vision,
        }
    }
}

/// Run until the plant ends the run, or SIGINT/SIGTERM.
pub fn run(args: &RunArgs) -> Result<()> {
    let file = ConfigFile::load(&args.peer.config)?;
    let mut cfg: VisionConfig = file.section("vision")?;
    if let Some(s) = args.source {
        cfg.source = s.into();
        cfg.fill_camera_rate();
    }
    cfg.validate().map_err(anyhow::Error::msg)?;
    let mut source = PsiSource::new(&cfg, &file.scene).map_err(anyhow::Error::msg)?;
    let mut errors = PsiErrorStats::default();
    let dt: f64 = file
        .plant
        .get("dt")
        .and_then(|v| v.as_float())
        .unwrap_or(1e-3);
    let every = frame_every(cfg.rate_hz, dt);
    let domain =
        Domain::new(&args.peer.domain).with_context(|| format!("--domain {}", args.peer.domain))?;
    let part = Participant::new(&domain, "vision")?;
    let state_sub = part.subscriber::<StateMsg>(WaitStrategy::Hybrid {
        spin: Duration::from_micros(20),
    })?;
    let psi_pub = part.publisher::<HeadPoseMsg>()?;
    eprintln!(
        "vision: source {:?}, one ψ every {every} state(s); waiting for the plant on {}",
        cfg.source,
        domain.service_name(Topic::PlantState)
    );
    let mut seq = 0u64;
    let mut last_note = Instant::now();
    while let Some(state) = state_sub.wait_newest(&part, "vision", &mut last_note)? {
        if state.flags & state_flags::SHUTDOWN != 0 {
            break;
        }
        if state.seq % every != 0 {
            continue;
        }
        let capture = monotonic_ns();
        let mut psi = source.capture(&state);
        errors.add(&psi);
        psi.seq = seq;
        psi.stamp_capture_ns = capture;
        psi.stamp_publish_ns = monotonic_ns();
        psi_pub.publish(&psi)?;
        seq += 1;
    }
    eprintln!("vision: published {seq} ψ");
    if source.is_camera() {
        errors.finish();
        eprintln!("vision: ψ from the camera: {}", errors.line());
    }
    Ok(())
}
