//! Vision benchmark: ms per frame (render, estimate, both) and pose error against the
//! truth, at 320×240 and 640×480, on a head trajectory recorded from a real walk
//! (`benches/data/head_walk_d25.csv`: 10 s of the `walk` preset at D = 25 with true ψ,
//! 100 Hz; remake it with `cargo run --release -p biped --example record_head`).
//!
//! `cargo bench -p vision` (add `-- --quick` for fewer repeats, `-- --threads N` for the
//! course rows' `estimator.threads`, 1 by default: one core). Single-threaded; pin it to
//! one core with `taskset -c 0` for steadier numbers.
//!
//! Two settings:
//! - **one marker about 1 m away** (the accuracy targets: ≤ 5 mm / 0.5° still, ≤ 10 mm walking): the standard marker 1 m
//!   ahead of the walking head. The recorded head's mean forward progression (a straight-line
//!   fit of x over time) is taken out, so the target stays about 1 m away; the bob, sway,
//!   pitch, roll and the ±30–40° yaw of the trunk's twist are the walk's own. "still" holds
//!   the recorded pose at t = 0. The first 400 frames (4 s, about nine steps).
//! - **the course** (what runs in the loop): the raw recorded head walking past the marker
//!   course of `CourseConfig::default()`, through [`vision::InProcessCamera`] (render, estimate
//!   and relocalisation after a loss), all 1000 frames. Errors are of ψ (head in Σ_R). One row
//!   per estimator behind the tracker, on the same frames: the GA (`estimator.kind = "ga"`,
//!   its default settings, and with `--baseline` its full effort) and the blob + PnP
//!   estimator (`estimator.kind = "pnp"`); "track ms" is the tracker's time per frame
//!   (estimate, relocalisation, re-seeds), the render not included; "fitness evals / frame"
//!   counts the GA's evaluations of a pose's fitness (each over the frame's active spheres),
//!   tracking, relocalisation and re-seeds together (for PnP, its Gauss–Newton pose fits).
//!
//! Frames have σ = 3 grey-level noise. Errors are over the valid estimates after the first
//! three frames ("valid" counts them; in the one-marker walking rows the head's ±40° yaw
//! takes the 30 cm marker out of the 60° view for part of every step).
//! Timings per frame: median and 90th percentile over all repeats (one-marker rows; the
//! estimator restarts from the same state each repeat) or over the one pass (course rows).
//! "both CPU ms" is the thread's CPU time per render + estimate frame (mean), which other
//! load on the machine does not inflate. The render time is the baseline measured in the
//! same run: "est / render" is the ratio of the estimate's median to it.

use std::hint::black_box;
use std::time::Instant;

use measure::bench::thread_cpu_s;
use nalgebra::{Isometry3, Translation3};
use vision::estimate::{position_error, rotation_error};
use vision::pipeline::psi_error;
use vision::{
    Camera, CameraConfig, Estimator, EstimatorConfig, EstimatorKind, EstimatorSection, GaSettings,
    Image, InProcessCamera, Mount, Noise, Renderer, Source, Stage,
};

const FRAMES: usize = 400;
const WARMUP: usize = 3;

/// The recorded walk: (t s, head pose in the world).
fn recorded_walk() -> Vec<(f64, Isometry3<f64>)> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/benches/data/head_walk_d25.csv"
    );
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    text.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|x| x.parse().unwrap_or_else(|e| panic!("{path}: {l}: {e}")))
                .collect();
            assert_eq!(v.len(), 8, "{path}: {l}");
            let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                v[4], v[5], v[6], v[7],
            ));
            (
                v[0],
                Isometry3::from_parts(Translation3::new(v[1], v[2], v[3]), q),
            )
        })
        .collect()
}

/// The recorded head with its mean forward progression taken out (least-squares line of x
/// over t), so that it walks on the spot.
fn on_the_spot(walk: &[(f64, Isometry3<f64>)]) -> Vec<Isometry3<f64>> {
    let n = walk.len() as f64;
    let (st, sx) = walk
        .iter()
        .fold((0.0, 0.0), |a, (t, h)| (a.0 + t, a.1 + h.translation.x));
    let (mt, mx) = (st / n, sx / n);
    let (mut num, mut den) = (0.0, 0.0);
    for (t, h) in walk {
        num += (t - mt) * (h.translation.x - mx);
        den += (t - mt) * (t - mt);
    }
    let speed = num / den.max(1e-12);
    walk.iter()
        .map(|(t, h)| Translation3::new(-(mx + speed * (t - mt)), 0.0, 0.0) * h)
        .collect()
}

struct Stats {
    median: f64,
    p90: f64,
    p99: f64,
}

fn stats_of(mut ms: Vec<f64>) -> Stats {
    ms.sort_by(f64::total_cmp);
    let at = |q: f64| ms[((ms.len() - 1) as f64 * q).round() as usize];
    Stats {
        median: at(0.5),
        p90: at(0.9),
        p99: at(0.99),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    // `--course`: the course rows only (for profiling the loop's configuration).
    let course_only = args.iter().any(|a| a == "--course");
    // `--baseline`: the course also with the full effort on every frame, for ratios.
    let baseline = args.iter().any(|a| a == "--baseline");
    // `--ga-320`: of the course rows, the GA's at 320×240 only (for profiling).
    let ga_320 = args.iter().any(|a| a == "--ga-320");
    // `--threads N`: the course rows' `estimator.threads` (default 1: one core).
    let threads = args
        .iter()
        .position(|a| a == "--threads")
        .and_then(|k| args.get(k + 1))
        .map_or(1, |n| {
            n.parse().unwrap_or_else(|e| panic!("--threads {n}: {e}"))
        });
    let repeats = if quick { 1 } else { 3 };
    let walk = recorded_walk();
    let spot = on_the_spot(&walk[..FRAMES.min(walk.len())]);
    // The target 1 m ahead of the head's mean place, at its mean height, facing it.
    let n = spot.len() as f64;
    let mean = spot
        .iter()
        .map(|h| h.translation.vector)
        .sum::<nalgebra::Vector3<f64>>()
        / n;
    let scene = Stage::ahead(mean.x + 1.0, mean.z);
    let mount = Mount::default();
    let trajectories: [(&str, Vec<Isometry3<f64>>); 2] = [
        ("still", vec![spot[0]; spot.len()]),
        ("walking", spot.clone()),
    ];

    // Progress on stderr: one step per table row.
    let rows = (if course_only { 0 } else { 4 }) + 2 * (2 + u64::from(baseline));
    let course_only = course_only || ga_320;
    let bar = measure::progress::runs(rows, "vision bench");
    println!(
        "vision benchmark: recorded walk, {} frames at 100 Hz, {repeats} timing repeats, noise σ = 3",
        spot.len()
    );
    println!();
    println!("| resolution | head    | render ms (med/p90) | estimate ms (med/p90) | both ms (med/p90) | both CPU ms | est / render | pos err mean/max mm | rot err mean/max ° | valid |");
    println!("|------------|---------|---------------------|-----------------------|-------------------|-------------|--------------|---------------------|--------------------|-------|");
    for (w, h) in [(320u32, 240u32), (640, 480)]
        .into_iter()
        .filter(|_| !course_only)
    {
        let camera = Camera::with_hfov(w, h, 60.0);
        let config = EstimatorConfig::new(camera, scene.target.clone());
        for (name, head) in &trajectories {
            let cams: Vec<Isometry3<f64>> = head.iter().map(|h| mount.camera_in_world(h)).collect();
            let frames = cams.len();
            let mut renderer = Renderer::new(camera);
            let images: Vec<Image> = cams
                .iter()
                .enumerate()
                .map(|(f, cam)| {
                    let mut img = Image::new(w, h);
                    renderer
                        .render(
                            &scene,
                            cam,
                            Some(Noise {
                                sigma: 3.0,
                                seed: f as u64,
                            }),
                            &mut img.view_mut(),
                        )
                        .expect("image of the camera's size");
                    img
                })
                .collect();

            // Accuracy.
            let fresh = Estimator::new(config.clone(), 1);
            let mut est = fresh.clone();
            let (mut pe, mut re, mut valid) = (Vec::new(), Vec::new(), 0);
            for (f, (img, cam)) in images.iter().zip(&cams).enumerate() {
                let e = est.estimate(&img.view());
                valid += usize::from(e.is_valid());
                // Accuracy of the estimates that are given out as valid.
                if f >= WARMUP && e.is_valid() {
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
            let mut cpu_both = 0.0;
            for _ in 0..repeats {
                for (f, cam) in cams.iter().enumerate() {
                    let t0 = Instant::now();
                    renderer
                        .render(
                            &scene,
                            cam,
                            Some(Noise {
                                sigma: 3.0,
                                seed: f as u64,
                            }),
                            &mut img.view_mut(),
                        )
                        .expect("image of the camera's size");
                    t_render.push(t0.elapsed().as_secs_f64() * 1e3);
                    black_box(&img);
                }
                let mut est = fresh.clone();
                for img in &images {
                    let t0 = Instant::now();
                    black_box(est.estimate(black_box(&img.view())));
                    t_est.push(t0.elapsed().as_secs_f64() * 1e3);
                }
                let mut est = fresh.clone();
                let cpu0 = thread_cpu_s();
                for (f, cam) in cams.iter().enumerate() {
                    let t0 = Instant::now();
                    renderer
                        .render(
                            &scene,
                            cam,
                            Some(Noise {
                                sigma: 3.0,
                                seed: f as u64,
                            }),
                            &mut img.view_mut(),
                        )
                        .expect("image of the camera's size");
                    black_box(est.estimate(&img.view()));
                    t_both.push(t0.elapsed().as_secs_f64() * 1e3);
                }
                cpu_both += thread_cpu_s() - cpu0;
            }
            let (r, e, b) = (stats_of(t_render), stats_of(t_est), stats_of(t_both));
            let cpu = cpu_both * 1e3 / (repeats * frames) as f64;
            println!(
                "| {w}x{h:<6} | {name:<7} | {:>8.3} / {:<8.3} | {:>9.3} / {:<9.3} | {:>7.3} / {:<7.3} | {cpu:>8.3} | {:>9.2} | {:>8.2} / {:<8.2} | {:>7.3} / {:<8.3} | {valid:>3}/{frames} |",
                r.median,
                r.p90,
                e.median,
                e.p90,
                b.median,
                b.p90,
                e.median / r.median,
                mean(&pe),
                max(&pe),
                mean(&re),
                max(&re),
            );
            bar.inc(1);
        }
    }

    println!();
    println!(
        "course (the loop's configuration), the raw recorded walk, {} frames, estimator.threads = {threads}{}:",
        walk.len(),
        if baseline {
            "; baseline = the GA's full effort on every frame (GaSettings::full_effort), measured in this run"
        } else {
            ""
        }
    );
    println!();
    println!("| resolution | estimator | render ms (med/p90/p99) | render CPU ms (med) | both ms (med/p90/p99) | both CPU ms (med/p99) | track ms (med) | fitness evals / frame | × baseline (both med) | pos err mean/p95/max mm | rot err mean/p95/max ° | valid |");
    println!("|------------|-----------|-------------------------|---------------------|-----------------------|-----------------------|----------------|-----------------------|-----------------------|-------------------------|------------------------|-------|");
    for (w, h) in [(320u32, 240u32), (640, 480)]
        .into_iter()
        .filter(|&(w, _)| !ga_320 || w == 320)
    {
        let ga = |settings: GaSettings| EstimatorSection {
            ga: settings,
            threads,
            ..EstimatorSection::default()
        };
        let pnp = EstimatorSection {
            kind: EstimatorKind::Pnp,
            threads,
            ..EstimatorSection::default()
        };
        // The baseline first, so that a machine warming up does not favour it.
        let base = baseline.then(|| course(&walk, w, h, &ga(GaSettings::full_effort())));
        bar.inc(u64::from(baseline));
        let row = course(&walk, w, h, &ga(GaSettings::default()));
        bar.inc(1);
        let row_pnp = (!ga_320).then(|| course(&walk, w, h, &pnp));
        bar.inc(1);
        for (name, r) in base
            .iter()
            .map(|b| ("ga full", b))
            .chain([("ga", &row)])
            .chain(row_pnp.iter().map(|r| ("pnp", r)))
        {
            let ratio = base.as_ref().map_or("".to_string(), |b| {
                format!("{:.2}", r.both.median / b.both.median)
            });
            let st = &r.errors;
            println!(
                "| {w}x{h:<6} | {name:<9} | {:>6.3} / {:.3} / {:<6.3} | {:>8.3} | {:>6.3} / {:.3} / {:<6.3} | {:>6.3} / {:<6.3} | {:>6.3} | {:>8.1} | {ratio:>9} | {:>6.2} / {:>6.2} / {:<6.2} | {:>7.3} / {:.3} / {:<8.3} | {}/{} |",
                r.render.median,
                r.render.p90,
                r.render.p99,
                r.render_cpu.median,
                r.both.median,
                r.both.p90,
                r.both.p99,
                r.cpu.median,
                r.cpu.p99,
                r.track.median,
                r.evaluations,
                st.position_mean_mm,
                st.position_p95_mm,
                st.position_max_mm,
                st.rotation_mean_deg,
                st.rotation_p95_deg,
                st.rotation_max_deg,
                st.valid,
                st.frames
            );
        }
    }
    bar.finish_and_clear();
}

/// One course row: timings per frame and the ψ errors.
struct CourseRow {
    /// Render alone, wall-clock ms.
    render: Stats,
    /// Render alone, this thread's CPU ms.
    render_cpu: Stats,
    /// Render + estimate ([`vision::InProcessCamera::capture`]), wall-clock ms.
    both: Stats,
    /// Render + estimate, this thread's CPU ms.
    cpu: Stats,
    /// The tracker alone ([`vision::Tracker::track`]), wall-clock ms.
    track: Stats,
    /// The estimator's fitness evaluations per frame (tracking, relocalisation and re-seeds;
    /// for PnP, its pose fits).
    evaluations: f64,
    errors: vision::PsiErrorStats,
}

/// The course of `CourseConfig::default()` at `w × h` with the estimator `settings`, seen
/// along the recorded walk: render alone, then render + estimate.
fn course(
    walk: &[(f64, Isometry3<f64>)],
    w: u32,
    h: u32,
    settings: &EstimatorSection,
) -> CourseRow {
    let cam_cfg = CameraConfig {
        source: Source::Vision,
        rate_hz: 100.0,
        width: w,
        height: h,
        ..CameraConfig::default()
    };
    let map = camera::CourseConfig::default();
    let mut settings = settings.clone();
    // The same angular size threshold at either resolution.
    settings.ga.min_radius_px *= f64::from(w) / 320.0;
    settings.pnp.min_radius_px *= f64::from(w) / 320.0;
    let scene = common::Scene::default();
    // Render alone: the world's head camera, as the plant renders with it.
    let mut head_camera = camera::HeadCamera::new(&cam_cfg, &map, &scene.target_pose());
    let (mut t_render, mut c_render) = (Vec::new(), Vec::new());
    for (k, (_, head)) in walk.iter().enumerate() {
        let (t0, c0) = (Instant::now(), (thread_cpu_s() * 1e3));
        black_box(head_camera.render(head, 10 * k as u64));
        c_render.push((thread_cpu_s() * 1e3) - c0);
        t_render.push(t0.elapsed().as_secs_f64() * 1e3);
    }

    // What `InProcessCamera::capture` does, with the tracker's share timed on its own.
    let mut cam = InProcessCamera::new(&settings, &cam_cfg, &map, &scene).expect("camera");
    let target_inv = scene.target_pose().inverse();
    let mut errors = vision::PsiErrorStats::default();
    let (mut t_both, mut t_cpu, mut t_track) = (Vec::new(), Vec::new(), Vec::new());
    for (k, (t, head)) in walk.iter().enumerate() {
        let header = common::msg::FrameHeader {
            seq: k as u64,
            state_seq: 10 * k as u64,
            t_sim: *t,
            ..cam.head.header()
        };
        let (t0, c0) = (Instant::now(), (thread_cpu_s() * 1e3));
        let image = cam.head.render(head, 10 * k as u64);
        let t1 = Instant::now();
        let m = black_box(cam.tracker.track(&image.view(), &header));
        t_track.push(t1.elapsed().as_secs_f64() * 1e3);
        t_cpu.push((thread_cpu_s() * 1e3) - c0);
        t_both.push(t0.elapsed().as_secs_f64() * 1e3);
        let truth = target_inv * head;
        if k >= WARMUP {
            errors.add(&m, &truth);
        }
        black_box(psi_error(&m, &truth));
    }
    errors.finish();
    let work = cam.tracker.work();
    CourseRow {
        evaluations: (work.evaluations + work.extra_evaluations) as f64 / work.frames.max(1) as f64,
        render: stats_of(t_render),
        render_cpu: stats_of(c_render),
        both: stats_of(t_both),
        cpu: stats_of(t_cpu),
        track: stats_of(t_track),
        errors,
    }
}
