//! Quick accuracy/timing probe: `probe [width height frames walk(0/1) noise]`.
use std::time::Instant;
use vision::estimate::{position_error, rotation_error};
use vision::trajectory::{still_head, Walk};
use vision::*;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let g = |i: usize, d: f64| a.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (w, h, frames, walk, sigma) = (
        g(1, 320.0) as u32,
        g(2, 240.0) as u32,
        g(3, 100.0) as usize,
        g(4, 0.0) > 0.5,
        g(5, 3.0),
    );
    let cam = Camera::with_hfov(w, h, 60.0);
    let scene = Scene::ahead(1.0, trajectory::HEAD_HEIGHT);
    let mount = Mount::default();
    let mut r = Renderer::new(cam);
    let mut img = Image::new(w, h);
    let mut est = Estimator::new(EstimatorConfig::new(cam, scene.target.clone()), 1);
    let rate = 100.0;
    let (mut ep, mut er, mut n, mut tr, mut te, mut inval) = (0.0, 0.0, 0, 0.0, 0.0, 0);
    for f in 0..frames {
        let t = f as f64 / rate;
        let head = if walk {
            Walk::default().head(t)
        } else {
            still_head(0.0)
        };
        let cw = mount.camera_in_world(&head);
        let t0 = Instant::now();
        r.render(
            &scene,
            &cw,
            Some(Noise {
                sigma,
                seed: f as u64,
            }),
            &mut img,
        );
        let t1 = Instant::now();
        let e = est.estimate(&img);
        let t2 = Instant::now();
        let truth = cw.inverse() * scene.target_in_world;
        let (pe, re) = (
            position_error(&e.pose, &truth),
            rotation_error(&e.pose.rotation, &truth.rotation).to_degrees(),
        );
        if f < 5 || f % 20 == 0 {
            println!(
                "f{f} q={:.3} {:?} pe={:.1}mm re={:.2}deg  est={:?} truth={:?}",
                e.quality,
                e.valid,
                pe * 1e3,
                re,
                e.position(),
                truth.translation.vector.as_slice()
            );
        }
        if f >= 5 {
            ep += pe;
            er += re;
            n += 1;
            tr += (t1 - t0).as_secs_f64();
            te += (t2 - t1).as_secs_f64();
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
