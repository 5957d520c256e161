//! Debug: cold start on a still pose. `cold x y z yaw pitch [frames]`
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use vision::estimate::{position_error, rotation_error};
use vision::*;
fn main() {
    let a: Vec<f64> = std::env::args()
        .skip(1)
        .map(|s| s.parse().unwrap_or(0.0))
        .collect();
    let target = Isometry3::from_parts(
        Translation3::new(a[0], a[1], 1.55 + a[2]),
        UnitQuaternion::from_euler_angles(0.0, a[4].to_radians(), a[3].to_radians()),
    );
    let scene = Scene::standard(target);
    let cam = Camera::with_hfov(320, 240, 60.0);
    let mut img = Image::new(320, 240);
    let cw = Mount::default().camera_in_world(&trajectory::still_head(0.0));
    let mut est = Estimator::new(EstimatorConfig::new(cam, scene.target.clone()), 13);
    let truth = cw.inverse() * target;
    for f in 0..a.get(5).copied().unwrap_or(8.0) as u64 {
        render(
            &scene,
            &cam,
            &cw,
            Some(Noise {
                sigma: 3.0,
                seed: f,
            }),
            &mut img,
        );
        let e = est.estimate(&img);
        println!(
            "f{f} q={:.3} {:?} pe={:.1}mm re={:.2}deg",
            e.quality,
            e.valid,
            position_error(&e.pose, &truth) * 1e3,
            rotation_error(&e.pose.rotation, &truth.rotation).to_degrees()
        );
    }
    img.save_png("/tmp/cold.png").ok();
}
