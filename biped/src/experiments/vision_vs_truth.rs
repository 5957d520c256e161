//! `biped vision-vs-truth`: the walk with ψ from the camera beside the same walk with the
//! true ψ at the same rate, per D; a side-by-side table of steps, ψ's validity and errors.

use std::path::PathBuf;

use anyhow::{Context, Result};

use crate::walk::{walk_one, WalkSelection};

/// `biped vision-vs-truth`.
#[derive(Debug, clap::Args)]
pub struct VisionVsTruthArgs {
    /// The walks.
    #[command(flatten)]
    pub walks: WalkSelection,
    /// Output directory: `d<D>/truth`, `d<D>/vision` and `vision_vs_truth.md`.
    #[arg(long, default_value = "out/vision")]
    pub out: PathBuf,
}

/// One row of the side-by-side table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SideBySide {
    /// D, N·m.
    pub d: f64,
    /// `truth` or `vision`.
    pub source: String,
    /// Forward steps.
    pub steps: u32,
    /// Why it stopped early, if it did.
    pub fall: Option<String>,
    /// Simulated time, s.
    pub sim_time: f64,
    /// Frames with a valid ψ / frames (1 for truth).
    pub psi_valid_share: f64,
    /// Mean and 95th-percentile position error of ψ, mm (0 for truth).
    pub psi_error_mean_mm: f64,
    /// See `psi_error_mean_mm`.
    pub psi_error_p95_mm: f64,
    /// Control periods on a held ψ, and with τh = 0 (ψ too old).
    pub psi_held: u64,
    /// See `psi_held`.
    pub psi_dropped: u64,
}

/// Run the walk for each D with ψ from the true head pose and from the camera, both at the
/// camera rate (`camera.rate_hz`, [`vision::config::CAMERA_RATE_HZ`] if 0), and write the
/// side-by-side table.
pub fn run(a: &VisionVsTruthArgs) -> Result<Vec<SideBySide>> {
    let mut base = a.walks.config()?;
    if base.camera.rate_hz == 0.0 {
        base.camera.rate_hz = vision::config::CAMERA_RATE_HZ;
    }
    let mut rows = Vec::new();
    for &d in &a.walks.d {
        for source in [vision::Source::Truth, vision::Source::Vision] {
            let mut cfg = base.clone();
            cfg.camera.source = source;
            let name = if source == vision::Source::Truth {
                "truth"
            } else {
                "vision"
            };
            let (o, r) = walk_one(&cfg, d, &a.out.join(format!("d{d}")).join(name))?;
            let e = o.psi_errors.clone().unwrap_or_default();
            let u = o.psi_use.unwrap_or_default();
            rows.push(SideBySide {
                d,
                source: name.into(),
                steps: r.steps,
                fall: r.fall_reason.clone(),
                sim_time: o.sim_time,
                psi_valid_share: if e.frames > 0 {
                    e.valid as f64 / e.frames as f64
                } else {
                    1.0
                },
                psi_error_mean_mm: e.position_mean_mm,
                psi_error_p95_mm: e.position_p95_mm,
                psi_held: u.held,
                psi_dropped: u.dropped,
            });
        }
    }
    let mut md = format!(
        "# The walk with ψ from the camera beside true ψ ({}, ψ at {} Hz)\n\n| D | ψ | steps | stopped | simulated s | valid ψ | error mean / p95 mm | held / τh = 0 periods |\n|---|---|---|---|---|---|---|---|\n",
        base.name, base.camera.rate_hz
    );
    for r in &rows {
        md += &format!(
            "| {} | {} | {} | {} | {:.1} | {:.1} % | {:.2} / {:.2} | {} / {} |\n",
            r.d,
            r.source,
            r.steps,
            r.fall.as_deref().unwrap_or("no"),
            r.sim_time,
            100.0 * r.psi_valid_share,
            r.psi_error_mean_mm,
            r.psi_error_p95_mm,
            r.psi_held,
            r.psi_dropped
        );
    }
    std::fs::create_dir_all(&a.out)?;
    let path = a.out.join("vision_vs_truth.md");
    std::fs::write(&path, &md).with_context(|| format!("cannot write {}", path.display()))?;
    std::fs::write(
        a.out.join("vision_vs_truth.json"),
        serde_json::to_string_pretty(&rows)? + "\n",
    )?;
    println!("{md}\ntable: {}", path.display());
    Ok(rows)
}
