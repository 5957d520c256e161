//! Quick accuracy/timing probe (exploration aid; the benchmark is `benches/vision.rs`).
//!
//! `probe [width height frames motion noise]` with motion 0 = still head, 1 = walking,
//! any other value = head turning left at that many °/s (up to 30°). `ALL=1` prints every
//! frame; `RATE` sets the camera rate (Hz, default 100); `POP`, `GEN`, `REF` override the population, generations and refinement sweeps.
use vision::estimate::{position_error, rotation_error};
use vision::trajectory::{still_head, Walk};
use vision::*;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let g = |i: usize, d: f64| a.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (w, h, frames, motion, sigma) = (
        g(1, 320.0) as u32,
        g(2, 240.0) as u32,
        g(3, 100.0) as usize,
        g(4, 0.0),
        g(5, 3.0),
    );
    let cam = Camera::with_hfov(w, h, 60.0);
    let scene = Stage::ahead(1.0, trajectory::HEAD_HEIGHT);
    let mount = Mount::default();
    let mut r = Renderer::new(cam);
    let mut img = Image::new(w, h);
    let mut config = EstimatorConfig::new(cam, scene.target.clone());
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse().ok());
    config.ga.population = env("POP").unwrap_or(config.ga.population);
    config.ga.generations = env("GEN").unwrap_or(config.ga.generations);
    config.ga.refine_sweeps = env("REF").unwrap_or(config.ga.refine_sweeps);
    let mut est = Estimator::new(config, 1);
    let rate = std::env::var("RATE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100.0);
    let (mut ep, mut er, mut n, mut tr, mut te, mut inval) = (0.0, 0.0, 0, 0.0, 0.0, 0);
    for f in 0..frames {
        let t = f as f64 / rate;
        let head = match motion {
            0.0 => still_head(0.0),
            1.0 => Walk::default().head(t),
            rate => {
                still_head(0.0)
                    * nalgebra::UnitQuaternion::from_axis_angle(
                        &nalgebra::Vector3::z_axis(),
                        (rate * t).min(30.0).to_radians(),
                    )
            }
        };
        let cw = mount.camera_in_world(&head);
        let t0 = std::time::Instant::now();
        r.render(
            &scene,
            &cw,
            Some(Noise {
                sigma,
                seed: f as u64,
            }),
            &mut img.view_mut(),
        )
        .expect("image of the camera's size");
        let t1 = std::time::Instant::now();
        let e = est.estimate(&img.view());
        let t2 = std::time::Instant::now();
        let truth = cw.inverse() * scene.target_in_world;
        let (pe, re) = (
            position_error(&e.pose, &truth),
            rotation_error(&e.pose.rotation, &truth.rotation).to_degrees(),
        );
        if f < 5 || f % 20 == 0 || std::env::var_os("ALL").is_some() {
            let d = (e.pose.translation.vector - truth.translation.vector) * 1e3;
            println!(
                "f{f} q={:.3} {:?} pe={:.1}mm re={:.2}deg err_mm=[{:.1} {:.1} {:.1}]",
                e.quality,
                e.valid,
                pe * 1e3,
                re,
                d.x,
                d.y,
                d.z
            );
        }
        if f >= 5 {
            (ep, er, n) = (ep + pe, er + re, n + 1);
            (tr, te) = (tr + (t1 - t0).as_secs_f64(), te + (t2 - t1).as_secs_f64());
        }
        if !e.is_valid() {
            inval += 1;
        }
    }
    let nf = n as f64;
    println!(
        "mean pe {:.2} mm re {:.3} deg  render {:.3} ms est {:.3} ms invalid {inval}",
        ep / nf * 1e3,
        er / nf,
        tr / nf * 1e3,
        te / nf * 1e3
    );
    img.save_png("/tmp/probe.png").ok();
}
