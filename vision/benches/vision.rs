//! Vision benchmark: ms per frame (render, estimate, both) and pose error against the
//! truth, at 320×240 and 640×480, for a still head and a synthetic walking head.
//!
//! `cargo bench -p vision` (add `-- --quick` for fewer repeats). Single-threaded; pin it to
//! one core with `taskset -c 0` for steadier numbers.
//!
//! Each sequence is 120 frames at 100 Hz with σ = 3 grey-level noise; the target stands
//! 1 m ahead of the still head, and the walking head goes from 1.3 m to 0.7 m from it
//! (0.5 m/s, 2 Hz bob ±2.5 cm, sway ±2 cm, pitch ±3°, roll ±1.5°, yaw ±1°). Errors are of the
//! target pose in the camera frame, over all frames after the first three (acquisition from
//! the 1 m prior). Timings are per frame, median and 90th percentile over all repeats; the
//! estimator is restarted from the same state for each repeat, so every repeat does the
//! same work. "both CPU ms" is the thread's CPU time per render + estimate frame (mean),
//! which other load on the machine does not inflate.

use std::hint::black_box;
use std::time::Instant;

use nalgebra::Isometry3;
use vision::estimate::{position_error, rotation_error};
use vision::trajectory::{still_head, Walk};
use vision::{Camera, Estimator, EstimatorConfig, Image, Mount, Noise, Renderer, Scene};

const RATE_HZ: f64 = 100.0;
const FRAMES: usize = 120;
const WARMUP: usize = 3;

/// Head pose in the world as a function of time, s.
type HeadPath = Box<dyn Fn(f64) -> Isometry3<f64>>;

/// CPU time this thread has run, ns, from `/proc/thread-self/schedstat` (Linux); `None`
/// elsewhere. Unlike wall-clock time it does not count time lost to other processes.
fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

struct Stats {
    median: f64,
    p90: f64,
}

fn stats(mut ms: Vec<f64>) -> Stats {
    ms.sort_by(f64::total_cmp);
    let at = |q: f64| ms[((ms.len() - 1) as f64 * q).round() as usize];
    Stats {
        median: at(0.5),
        p90: at(0.9),
    }
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let repeats = if quick { 2 } else { 7 };
    let scene = Scene::ahead(1.0, vision::trajectory::HEAD_HEIGHT);
    let mount = Mount::default();
    let walk = Walk::default();
    let trajectories: [(&str, HeadPath); 2] = [
        ("still", Box::new(|_| still_head(0.0))),
        ("walking", Box::new(move |t| walk.head(t))),
    ];

    println!(
        "vision benchmark: {FRAMES} frames at {RATE_HZ} Hz, {repeats} timing repeats, noise σ = 3"
    );
    println!();
    println!("| resolution | head    | render ms (med/p90) | estimate ms (med/p90) | both ms (med/p90) | both CPU ms | pos err mean/max mm | rot err mean/max ° | valid |");
    println!("|------------|---------|---------------------|-----------------------|-------------------|-------------|---------------------|--------------------|-------|");
    for (w, h) in [(320u32, 240u32), (640, 480)] {
        let camera = Camera::with_hfov(w, h, 60.0);
        let config = EstimatorConfig::new(camera, scene.target.clone());
        for (name, head) in &trajectories {
            let cams: Vec<Isometry3<f64>> = (0..FRAMES)
                .map(|f| mount.camera_in_world(&head(f as f64 / RATE_HZ)))
                .collect();
            let mut renderer = Renderer::new(camera);
            let images: Vec<Image> = cams
                .iter()
                .enumerate()
                .map(|(f, cam)| {
                    let mut img = Image::new(w, h);
                    renderer.render(
                        &scene,
                        cam,
                        Some(Noise {
                            sigma: 3.0,
                            seed: f as u64,
                        }),
                        &mut img,
                    );
                    img
                })
                .collect();

            // Accuracy.
            let fresh = Estimator::new(config.clone(), 1);
            let mut est = fresh.clone();
            let (mut pe, mut re, mut valid) = (Vec::new(), Vec::new(), 0);
            for (f, (img, cam)) in images.iter().zip(&cams).enumerate() {
                let e = est.estimate(img);
                valid += usize::from(e.is_valid());
                if f >= WARMUP {
                    let truth = cam.inverse() * scene.target_in_world;
                    pe.push(position_error(&e.pose, &truth) * 1e3);
                    re.push(rotation_error(&e.pose.rotation, &truth.rotation).to_degrees());
                }
            }
            let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
            let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);

            // Timing: render alone, estimate alone (on the pre-rendered frames), both.
            let mut img = Image::new(w, h);
            let (mut t_render, mut t_est, mut t_both) = (Vec::new(), Vec::new(), Vec::new());
            let mut cpu_both = 0u64;
            for _ in 0..repeats {
                for (f, cam) in cams.iter().enumerate() {
                    let t0 = Instant::now();
                    renderer.render(
                        &scene,
                        cam,
                        Some(Noise {
                            sigma: 3.0,
                            seed: f as u64,
                        }),
                        &mut img,
                    );
                    t_render.push(t0.elapsed().as_secs_f64() * 1e3);
                    black_box(&img);
                }
                let mut est = fresh.clone();
                for img in &images {
                    let t0 = Instant::now();
                    black_box(est.estimate(black_box(img)));
                    t_est.push(t0.elapsed().as_secs_f64() * 1e3);
                }
                let mut est = fresh.clone();
                let cpu0 = thread_cpu_ns();
                for (f, cam) in cams.iter().enumerate() {
                    let t0 = Instant::now();
                    renderer.render(
                        &scene,
                        cam,
                        Some(Noise {
                            sigma: 3.0,
                            seed: f as u64,
                        }),
                        &mut img,
                    );
                    black_box(est.estimate(&img));
                    t_both.push(t0.elapsed().as_secs_f64() * 1e3);
                }
                if let (Some(a), Some(b)) = (cpu0, thread_cpu_ns()) {
                    cpu_both += b - a;
                }
            }
            let (r, e, b) = (stats(t_render), stats(t_est), stats(t_both));
            let cpu = cpu_both as f64 * 1e-6 / (repeats * FRAMES) as f64;
            println!(
                "| {w}x{h:<6} | {name:<7} | {:>8.3} / {:<8.3} | {:>9.3} / {:<9.3} | {:>7.3} / {:<7.3} | {cpu:>8.3} | {:>8.2} / {:<8.2} | {:>7.3} / {:<8.3} | {valid:>3}/{FRAMES} |",
                r.median,
                r.p90,
                e.median,
                e.p90,
                b.median,
                b.p90,
                mean(&pe),
                max(&pe),
                mean(&re),
                max(&re),
            );
        }
    }
}
