//! The estimator on rendered images: known poses, a walking head, the target leaving the
//! view and coming back, occlusion, and determinism.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use vision::estimate::{position_error, rotation_error};
use vision::trajectory::{still_head, Walk};
use vision::{
    Camera, Estimate, Estimator, EstimatorConfig, Image, InvalidReason, Mount, Noise, Renderer,
    Sphere, Stage,
};

const RATE_HZ: f64 = 100.0;

struct Rig {
    scene: Stage,
    mount: Mount,
    renderer: Renderer,
    image: Image,
    estimator: Estimator,
}

impl Rig {
    fn new(scene: Stage, width: u32, height: u32, seed: u64) -> Self {
        let camera = Camera::with_hfov(width, height, 60.0);
        let estimator = Estimator::new(EstimatorConfig::new(camera, scene.target.clone()), seed);
        Self {
            scene,
            mount: Mount::default(),
            renderer: Renderer::new(camera),
            image: Image::new(width, height),
            estimator,
        }
    }

    /// Render from `head` with frame-seeded noise, estimate; return the estimate and the truth
    /// (target in the camera frame).
    fn frame(&mut self, head: &Isometry3<f64>, frame: u64) -> (Estimate, Isometry3<f64>) {
        let cam = self.mount.camera_in_world(head);
        self.renderer
            .render(
                &self.scene,
                &cam,
                Some(Noise {
                    sigma: 3.0,
                    seed: frame,
                }),
                &mut self.image.view_mut(),
            )
            .expect("image of the camera's size");
        (
            self.estimator.estimate(&self.image.view()),
            cam.inverse() * self.scene.target_in_world,
        )
    }
}

fn errors(e: &Estimate, truth: &Isometry3<f64>) -> (f64, f64) {
    (
        position_error(&e.pose, truth) * 1e3,
        rotation_error(&e.pose.rotation, &truth.rotation).to_degrees(),
    )
}

#[test]
fn known_poses_are_recovered_from_a_cold_start() {
    // Target poses in the world, seen from a still head at the origin (1.55 m high).
    let poses = [
        (1.0, 0.0, 0.0, 0.0, 0.0),
        (1.2, 0.10, -0.05, 15.0, 0.0),
        (0.8, -0.08, 0.04, -10.0, 8.0),
        (1.3, 0.15, 0.10, 5.0, -12.0),
    ];
    for (k, &(x, y, z, yaw, pitch)) in poses.iter().enumerate() {
        let target = Isometry3::from_parts(
            Translation3::new(x, y, 1.55 + z),
            UnitQuaternion::from_euler_angles(0.0, f64::to_radians(pitch), f64::to_radians(yaw)),
        );
        let mut rig = Rig::new(Stage::standard(target), 320, 240, 11 + k as u64);
        // A few frames of the same still view: acquisition, then convergence.
        let mut last = None;
        for f in 0..8 {
            last = Some(rig.frame(&still_head(0.0), f));
        }
        let (e, truth) = last.expect("frames ran");
        let (pe, re) = errors(&e, &truth);
        assert!(e.is_valid(), "pose {k}: {:?}", e.valid);
        assert!(
            pe < 8.0 && re < 1.0,
            "pose {k}: position error {pe:.2} mm, rotation error {re:.3} deg"
        );
        assert!(e.quality > 0.6, "pose {k}: quality {}", e.quality);
    }
}

#[test]
fn walking_head_is_tracked() {
    for (w, h) in [(320, 240), (640, 480)] {
        let mut rig = Rig::new(Stage::ahead(1.0, 1.55), w, h, 3);
        let walk = Walk::default();
        let (mut sum_p, mut sum_r, mut max_p, mut n) = (0.0, 0.0, 0.0f64, 0);
        for f in 0..120 {
            let (e, truth) = rig.frame(&walk.head(f as f64 / RATE_HZ), f);
            assert!(e.is_valid(), "{w}x{h} frame {f}: {:?}", e.valid);
            if f >= 5 {
                let (pe, re) = errors(&e, &truth);
                (sum_p, sum_r, max_p, n) = (sum_p + pe, sum_r + re, max_p.max(pe), n + 1);
            }
        }
        let (mp, mr) = (sum_p / n as f64, sum_r / n as f64);
        assert!(
            mp < 6.0 && mr < 0.5 && max_p < 20.0,
            "{w}x{h}: mean {mp:.2} mm, {mr:.3} deg, max {max_p:.2} mm"
        );
    }
}

#[test]
fn target_leaving_the_view_is_invalid_then_reacquired() {
    let mut rig = Rig::new(Stage::ahead(1.0, 1.55), 320, 240, 5);
    // Turn the head left by up to 55° (the half field of view is 30°), hold, turn back.
    let yaw = |f: u64| -> f64 {
        let f = f as f64;
        let deg = if f < 20.0 {
            0.0
        } else if f < 60.0 {
            55.0 * (f - 20.0) / 40.0
        } else if f < 80.0 {
            55.0
        } else {
            (55.0 * (1.0 - (f - 80.0) / 40.0)).max(0.0)
        };
        deg.to_radians()
    };
    let mut out_of_view = 0;
    let mut valid_after = 0;
    for f in 0..150 {
        let head = still_head(0.0) * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw(f));
        let (e, truth) = rig.frame(&head, f);
        if std::env::var_os("VISION_TRACE").is_some() {
            let (pe, re) = errors(&e, &truth);
            eprintln!(
                "frame {f} yaw {:.1} q {:.3} {:?} {pe:.1} mm {re:.2} deg",
                yaw(f).to_degrees(),
                e.quality,
                e.valid
            );
        }
        match (f, e.valid) {
            (0..20, v) => assert!(v.is_ok(), "frame {f}: {v:?}"),
            (62..80, v) => {
                assert!(
                    matches!(v, Err(InvalidReason::OutOfView { .. })),
                    "frame {f}: {v:?}"
                );
                out_of_view += 1;
            }
            // Back in view (yaw 0 from frame 120): valid and accurate again.
            (125.., v) => {
                assert!(v.is_ok(), "frame {f}: {v:?}");
                let (pe, re) = errors(&e, &truth);
                assert!(pe < 8.0 && re < 1.0, "frame {f}: {pe:.2} mm {re:.3} deg");
                valid_after += 1;
            }
            _ => {}
        }
    }
    assert_eq!((out_of_view, valid_after), (18, 25));
}

#[test]
fn occluded_target_is_invalid() {
    let mut scene = Stage::ahead(1.0, 1.55);
    let mut rig = Rig::new(scene.clone(), 320, 240, 9);
    for f in 0..5 {
        assert!(rig.frame(&still_head(0.0), f).0.is_valid());
    }
    // A grey ball between the camera and the target hides all of it.
    scene.occluders.push(Sphere {
        centre: nalgebra::Point3::new(0.6, 0.0, 1.55),
        radius: 0.15,
        colour: [0.5, 0.5, 0.5],
    });
    rig.scene = scene;
    for f in 5..10 {
        let (e, _) = rig.frame(&still_head(0.0), f);
        assert!(
            matches!(e.valid, Err(InvalidReason::Occluded { .. })),
            "frame {f}: {:?}",
            e.valid
        );
    }
}

#[test]
fn same_seed_same_images_give_bit_identical_estimates() {
    let run = |seed| {
        let mut rig = Rig::new(Stage::ahead(1.0, 1.55), 320, 240, seed);
        let walk = Walk::default();
        (0..40)
            .map(|f| {
                let (e, _) = rig.frame(&walk.head(f as f64 / RATE_HZ), f);
                let mut bits: Vec<u64> = e
                    .position()
                    .iter()
                    .chain(&e.quaternion_wxyz())
                    .map(|x| x.to_bits())
                    .collect();
                bits.push(e.quality.to_bits());
                bits
            })
            .collect::<Vec<_>>()
    };
    let a = run(42);
    assert_eq!(a, run(42));
    assert_ne!(a, run(43));
}
