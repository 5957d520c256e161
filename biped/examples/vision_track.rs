//! Diagnose the camera source on a recorded walk: run the walk (true ψ; with `LOOP=1` vision
//! in the loop, replayed bit for bit), then feed its head poses to a fresh camera (renderer and tracker) and
//! print the error per frame (every `print_every`-th line) and save frames as PNG under
//! target/vision_track/ (every 50th, every 5th invalid one, and `SAVE=a-b`).
//!
//! `cargo run --release -p biped --example vision_track -- [seconds] [print_every]`
//!
//! Overrides for experiments: `RATE`, `HFOV`, `SCALE`, `SPACING`, `LATERAL`, `WIDTH` (camera
//! and course), `VPOP`, `VGEN`, `VREF`, `VMINR`, `VMINQ`, `VPOLISH` (estimator).

use anyhow::Result;
use biped::{RunConfig, Runner};
use vision::pipeline::psi_error;
use vision::InProcessCamera;

fn main() -> Result<()> {
    let secs: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let every: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let mut cfg = RunConfig::load("walk")?;
    cfg.run.max_time = secs;
    if std::env::var_os("LOOP").is_some() {
        // Record the head of a walk with vision in the loop (replayed below bit for bit).
        cfg.camera.source = vision::Source::Vision;
        cfg.camera.rate_hz = vision::config::CAMERA_RATE_HZ;
    }
    let mut r = Runner::new(&cfg)?;
    r.record_head = true;
    let o = r.run(None, |_, _| {})?;
    let mut vcfg = cfg.clone();
    vcfg.camera.source = vision::Source::Vision;
    vcfg.camera.rate_hz = std::env::var("RATE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100.0);
    let stride = common::config::frame_every(vcfg.camera.rate_hz, cfg.plant.dt) as usize;
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<f64>().ok());
    if let Some(v) = env("HFOV") {
        vcfg.camera.hfov_deg = v;
    }
    if let Some(v) = env("SCALE") {
        vcfg.course.marker_scale = v;
    }
    if let Some(v) = env("SPACING") {
        vcfg.course.spacing = v;
    }
    if let Some(v) = env("LATERAL") {
        vcfg.course.lateral = v;
    }
    if let Some(v) = env("WIDTH") {
        vcfg.camera.width = v as u32;
        vcfg.camera.height = (v * 0.75) as u32;
    }
    let envu = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<usize>().ok());
    if let Some(v) = envu("VPOP") {
        vcfg.estimator.ga.population = v;
    }
    if let Some(v) = envu("VGEN") {
        vcfg.estimator.ga.generations = v;
    }
    if let Some(v) = envu("VREF") {
        vcfg.estimator.ga.refine_sweeps = v;
    }
    if let Some(v) = env("VMINR") {
        vcfg.estimator.ga.min_radius_px = v;
    }
    if let Some(v) = env("VMINQ") {
        vcfg.estimator.ga.min_quality = v;
    }
    if let Some(v) = envu("VPOLISH") {
        vcfg.estimator.ga.polish = v != 0;
    }
    let mut stats = vision::PsiErrorStats::default();
    let t0 = std::time::Instant::now();
    let mut cam = InProcessCamera::new(&vcfg.estimator, &vcfg.camera, &vcfg.course, &cfg.scene)
        .map_err(anyhow::Error::msg)?;
    let target_inv = cfg.scene.target_pose().inverse();
    let dir = std::path::Path::new("target/vision_track");
    std::fs::create_dir_all(dir)?;
    for (n, (k, (t, head))) in o.head_track.iter().enumerate().step_by(stride).enumerate() {
        let m = cam.capture(head, k as u64, *t);
        let truth = target_inv * head;
        let (pe, re) = psi_error(&m, &truth);
        stats.add(&m, &truth);
        if n % every == 0 {
            let (r, p, y) = head.rotation.euler_angles();
            println!(
                "t {t:6.2} act {:2} inv {:2} valid {} reason {} q {:.3} err {:7.2} mm {:6.3}° head x {:6.3} y {:6.3} z {:6.3} rpy {:5.1} {:5.1} {:5.1}",
                cam.tracker.last_estimate().map_or(0, |e| e.active),
                cam.tracker.last_estimate().map_or(0, |e| e.in_view),
                m.valid,
                m.invalid_reason,
                m.quality,
                pe * 1e3,
                re.to_degrees(),
                head.translation.x,
                head.translation.y,
                head.translation.z,
                r.to_degrees(),
                p.to_degrees(),
                y.to_degrees()
            );
        }
        let save = std::env::var("SAVE").ok().and_then(|v| {
            let (a, b) = v.split_once('-')?;
            Some((a.parse::<usize>().ok()?, b.parse::<usize>().ok()?))
        });
        if n % 50 == 0
            || (m.valid == 0 && n % 5 == 0)
            || save.is_some_and(|(a, b)| (a..=b).contains(&n))
        {
            cam.head
                .image()
                .save_png(dir.join(format!("f{n:05}.png")))?;
        }
    }
    stats.finish();
    println!(
        "{} ({:.2} ms per frame)",
        stats.line(),
        t0.elapsed().as_secs_f64() * 1e3 / stats.frames as f64
    );
    Ok(())
}
