//! Where the renderer's time goes: ms per frame (median over three passes of the recorded
//! walk, `benches/data/head_walk_d25.csv`, 1000 frames) of the course of
//! `CourseConfig::default()` at 320×240 rendered whole, without its posts, without its
//! markers (the background alone), and the posts alone, each with and without the sensor
//! noise (σ = 3); with an FNV hash of every frame of the first pass, so that a change to the
//! renderer that should leave the images as they were can be checked.
//!
//! `cargo run --release -p vision --example render_parts`

use std::time::Instant;

use camera::{Noise, Renderer, Stage};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

fn main() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/benches/data/head_walk_d25.csv"
    );
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let walk: Vec<Isometry3<f64>> = text
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|x| x.parse().unwrap_or_else(|e| panic!("{path}: {l}: {e}")))
                .collect();
            assert_eq!(v.len(), 8, "{path}: {l}");
            let q = UnitQuaternion::from_quaternion(Quaternion::new(v[4], v[5], v[6], v[7]));
            Isometry3::from_parts(Translation3::new(v[1], v[2], v[3]), q)
        })
        .collect();
    let cfg = camera::CameraConfig {
        width: 320,
        height: 240,
        ..Default::default()
    };
    let head = camera::HeadCamera::new(
        &cfg,
        &camera::CourseConfig::default(),
        &common::Scene::default().target_pose(),
    );
    let full = head.scene().clone();
    let no_posts = Stage {
        post: None,
        ..full.clone()
    };
    let mut background = no_posts.clone();
    background.target.spheres.clear();
    background.more_targets.clear();
    background.occluders.clear();
    let mut posts = full.clone();
    posts.target.spheres.clear();
    for (_, t) in &mut posts.more_targets {
        t.spheres.clear();
    }
    let mount = cfg.nominal_mount();
    let mut renderer = Renderer::new(cfg.model());
    let mut img = camera::Image::new(cfg.width, cfg.height);
    println!("| scene | noise | render ms (median) | frames' hash |");
    println!("|-------|-------|--------------------|--------------|");
    for (name, stage) in [
        ("whole course", &full),
        ("no posts", &no_posts),
        ("posts alone", &posts),
        ("background alone", &background),
    ] {
        for noise in [true, false] {
            let (mut ms, mut hash) = (Vec::new(), 0xcbf2_9ce4_8422_2325u64);
            for pass in 0..3 {
                for (k, h) in walk.iter().enumerate() {
                    let cam = mount.camera_in_world(h);
                    let n = noise.then_some(Noise {
                        sigma: 3.0,
                        seed: k as u64,
                    });
                    let t0 = Instant::now();
                    renderer
                        .render(stage, &cam, n, &mut img.view_mut())
                        .expect("image of the camera's size");
                    ms.push(t0.elapsed().as_secs_f64() * 1e3);
                    if pass == 0 {
                        for &b in &img.data {
                            hash = (hash ^ u64::from(b)).wrapping_mul(0x100_0000_01b3);
                        }
                    }
                }
            }
            ms.sort_by(f64::total_cmp);
            let yes = if noise { "σ = 3" } else { "none" };
            println!("| {name} | {yes} | {:.3} | {hash:016x} |", ms[ms.len() / 2]);
        }
    }
}
