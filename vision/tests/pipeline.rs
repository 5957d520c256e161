//! The camera (the world's renderer and the tracker in one process): a valid ψ near the truth
//! for a still head at the start, and a target out of view (head turned away) or hidden (an
//! occluder) marked invalid with a reason, no panic.

use common::msg::{HeadPose, PsiInvalid};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use vision::pipeline::psi_error;
use vision::{CameraConfig, EstimatorSection, InProcessCamera, Source, Sphere};

/// A head at `x` m along the path, 1.57 m high, turned by `yaw_deg` (world, W_T_H).
fn head_at(x: f64, yaw_deg: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, 0.0, 1.57),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians()),
    )
}

/// Frame `seq` (a state every 1 ms) of a head at `x` turned by `yaw_deg`, and its truth in Σ_R.
fn capture(s: &mut InProcessCamera, seq: u64, x: f64, yaw_deg: f64) -> (HeadPose, Isometry3<f64>) {
    let head = head_at(x, yaw_deg);
    let truth = common::Scene::default().target_pose().inverse() * head;
    (s.capture(&head, seq, seq as f64 * 1e-3), truth)
}

/// The camera source at 100 Hz.
fn camera_100hz() -> CameraConfig {
    CameraConfig {
        source: Source::Vision,
        rate_hz: 100.0,
        ..CameraConfig::default()
    }
}

/// A course of `count` markers.
fn course(count: usize) -> camera::CourseConfig {
    camera::CourseConfig {
        count,
        ..camera::CourseConfig::default()
    }
}

fn source(count: usize) -> InProcessCamera {
    InProcessCamera::new(
        &EstimatorSection::default(),
        &camera_100hz(),
        &course(count),
        &common::Scene::default(),
    )
    .expect("source")
}

#[test]
fn still_head_gives_a_valid_psi_near_the_truth() {
    let mut s = source(16);
    let mut last = None;
    for k in 0..20 {
        last = Some(capture(&mut s, 10 * k, 0.0, 0.0));
    }
    let (m, truth) = last.expect("captured");
    assert_eq!(m.valid, 1, "reason {}", m.invalid_reason);
    let (p, r) = psi_error(&m, &truth);
    // Within 2× of the estimator's accuracy on the course (`cargo bench -p vision`: about
    // 2.3 mm and 0.17° mean on a recorded walk).
    assert!(
        p < 0.005 && r.to_degrees() < 0.35,
        "{p} m {} deg",
        r.to_degrees()
    );
}

#[test]
fn target_out_of_view_is_invalid_with_a_reason() {
    let mut s = source(1);
    for k in 0..5 {
        capture(&mut s, 10 * k, 0.0, 0.0);
    }
    for k in 5..15 {
        let (m, _) = capture(&mut s, 10 * k, 0.0, 150.0);
        assert_eq!(m.valid, 0);
        let why = PsiInvalid::try_from(m.invalid_reason).expect("code");
        assert!(
            matches!(why, PsiInvalid::TargetNotVisible | PsiInvalid::Occluded),
            "{why:?}"
        );
    }
}

#[test]
fn occluded_target_is_invalid_with_a_reason() {
    let mut s = source(1);
    for k in 0..5 {
        capture(&mut s, 10 * k, 0.0, 0.0);
    }
    // A grey ball in front of the marker, 0.5 m from the head.
    let wall = Sphere {
        centre: nalgebra::Point3::new(0.5, 0.13, 1.57),
        radius: 0.25,
        colour: [0.5, 0.5, 0.5],
    };
    s.head.scene_mut().occluders.push(wall);
    for k in 5..15 {
        let (m, _) = capture(&mut s, 10 * k, 0.0, 0.0);
        assert_eq!(m.valid, 0, "frame {k}");
        assert_ne!(m.invalid_reason, 0);
    }
}

#[test]
fn a_course_lost_by_a_jump_is_reacquired_from_the_colours() {
    let mut s = source(32);
    for k in 0..5 {
        assert_eq!(capture(&mut s, 10 * k, 0.0, 0.0).0.valid, 1, "frame {k}");
    }
    // The head jumps 1.2 m ahead and turns 20° between two frames: far beyond the tracker's
    // search around its prediction. Markers found by colour bring it back.
    let mut first_valid = None;
    for k in 5..15 {
        let (m, truth) = capture(&mut s, 10 * k, 1.2, 20.0);
        if m.valid == 1 {
            first_valid.get_or_insert(k);
            let (p, r) = psi_error(&m, &truth);
            assert!(p < 0.02 && r.to_degrees() < 1.0, "frame {k}: {p} m {r} rad");
        }
    }
    // The first re-found ψ is 1.2 m from the last one: implausible until the next frame
    // confirms it.
    assert!(first_valid.is_some_and(|k| k <= 8), "{first_valid:?}");
}

#[test]
fn markers_knocked_over_still_give_a_valid_psi_near_the_truth() {
    // The two markers of the nearest station ahead absent from the world, still in the map.
    let map = course(16);
    let cam = CameraConfig {
        missing_markers: vec![2, 3],
        ..camera_100hz()
    };
    let mut s = InProcessCamera::new(
        &EstimatorSection::default(),
        &cam,
        &map,
        &common::Scene::default(),
    )
    .expect("source");
    assert_eq!(s.head.scene().placements().count(), 14, "rendered markers");
    let mut valid = 0;
    let mut last = None;
    for k in 0..20 {
        let c = capture(&mut s, 10 * k, 0.0, 0.0);
        valid += usize::from(c.0.valid == 1);
        last = Some(c);
    }
    let (m, truth) = last.expect("captured");
    assert!(valid >= 15, "{valid} of 20 valid");
    let (pe, re) = psi_error(&m, &truth);
    assert!(
        m.valid == 1 && pe < 0.01 && re.to_degrees() < 0.5,
        "valid {} reason {}: {:.1} mm, {:.2}°",
        m.valid,
        m.invalid_reason,
        pe * 1e3,
        re.to_degrees()
    );
}

#[test]
fn a_mount_error_moves_the_rendered_camera_only() {
    let cfg = CameraConfig {
        mount_error_offset: [0.0, 0.005, 0.0],
        mount_error_deg: [0.0, 0.5, 0.0],
        ..CameraConfig::default()
    };
    let (truth, nominal) = (cfg.true_mount(), cfg.nominal_mount());
    let d = truth.camera_in_head.translation.vector - nominal.camera_in_head.translation.vector;
    assert!((d - Vector3::new(0.0, 0.005, 0.0)).norm() < 1e-12);
    let angle = truth
        .camera_in_head
        .rotation
        .angle_to(&nominal.camera_in_head.rotation);
    assert!((angle.to_degrees() - 0.5).abs() < 1e-9, "{angle}");
    assert_eq!(
        CameraConfig::default().true_mount(),
        CameraConfig::default().nominal_mount()
    );
    // The frames' headers carry the nominal mount (the robot's calibration), not the true one.
    let head = camera::HeadCamera::new(&cfg, &course(32), &Isometry3::identity());
    let h = head.header();
    let n = nominal.camera_in_head.translation.vector;
    assert_eq!(h.mount_position, [n.x, n.y, n.z]);
}

#[test]
fn a_jump_is_implausible_until_the_next_frame_confirms_it() {
    let mut s = source(16);
    for k in 0..20 {
        let (m, _) = capture(&mut s, 10 * k, 0.0, 0.0);
        assert!(
            k < 5 || m.valid == 1,
            "frame {k}: reason {}",
            m.invalid_reason
        );
    }
    // 8 cm in 10 ms: beyond 2 cm + 2 m/s · 10 ms.
    let (jump, truth) = capture(&mut s, 200, 0.08, 0.0);
    let (p, _) = psi_error(&jump, &truth);
    assert_eq!(
        jump.invalid_reason,
        PsiInvalid::Implausible as u8,
        "the jump should be implausible (found {p} m from the truth)"
    );
    assert_eq!(jump.valid, 0);
    // The next frame in the same place confirms it.
    let (next, truth) = capture(&mut s, 210, 0.08, 0.0);
    assert_eq!(next.valid, 1, "reason {}", next.invalid_reason);
    let (p, _) = psi_error(&next, &truth);
    assert!(p < 0.01, "the confirmed ψ is {p} m off");
}

#[test]
fn the_same_frames_give_the_same_psi_on_one_two_or_three_threads() {
    // A head walking along the course with a sway, a lost frame (a jump) and a recovery: the
    // tracking, relocalisation and re-seed paths all run their fitness evaluations split.
    let run = |threads: usize| -> Vec<(u32, [u64; 7], u8)> {
        let cfg = EstimatorSection {
            threads,
            ..EstimatorSection::default()
        };
        let mut s = InProcessCamera::new(
            &cfg,
            &camera_100hz(),
            &course(16),
            &common::Scene::default(),
        )
        .expect("source");
        (0..120u64)
            .map(|k| {
                let jump = if (60..64).contains(&k) { 0.3 } else { 0.0 };
                let x = 0.004 * k as f64 + jump;
                let yaw = 8.0 * (0.2 * k as f64).sin();
                let (m, _) = capture(&mut s, 10 * k, x, yaw);
                let bits = [
                    m.position[0],
                    m.position[1],
                    m.position[2],
                    m.orientation[0],
                    m.orientation[1],
                    m.orientation[2],
                    m.orientation[3],
                ]
                .map(f64::to_bits);
                (m.quality.to_bits(), bits, m.valid)
            })
            .collect()
    };
    let one = run(1);
    assert!(
        one.iter().filter(|m| m.2 == 1).count() > 100,
        "the walk should be tracked"
    );
    assert_eq!(one, run(2), "2 threads");
    assert_eq!(one, run(3), "3 threads");
}

#[test]
fn psi_stays_a_unit_quaternion_over_thousands_of_frames() {
    // A head walking on and twisting, 15 s at 200 Hz: each frame's hypotheses are turned in
    // f32 from the last frame's, and ψ must still be a unit quaternion to f64 precision.
    let mut s = source(16);
    let mut worst: f64 = 0.0;
    let mut valid = 0;
    for k in 0..3000u64 {
        let t = k as f64 * 0.005;
        let (m, _) = capture(&mut s, 5 * k, 0.2 * t, 25.0 * (1.5 * t).sin());
        if m.valid == 1 {
            valid += 1;
            let n = m.orientation.iter().map(|v| v * v).sum::<f64>().sqrt();
            worst = worst.max((n - 1.0).abs());
        }
    }
    assert!(valid > 2500, "{valid} valid ψ of 3000");
    assert!(worst < 1e-12, "|q| off 1 by {worst}");
}

#[test]
fn a_tracker_started_far_along_the_course_needs_the_saved_psi() {
    // The head 6 m along the course, more than half the period of its repeating marker codes
    // (4.5 m) from the run's starting place.
    let x = 6.0;
    let head = head_at(x, 10.0);
    let truth = common::Scene::default().target_pose().inverse() * head;
    let run = |prior: Option<Isometry3<f64>>| {
        let mut s = source(16);
        if let Some(p) = prior {
            s.tracker.start_from(p);
        }
        let mut last = None;
        for k in 0..10u64 {
            last = Some(s.capture(&head, 5 * k, 5e-3 * k as f64));
        }
        last.expect("captured")
    };
    // From a saved ψ 0.2 m behind and turned by 10°: the head where it is.
    let saved = Translation3::new(-0.2, 0.0, 0.0)
        * truth
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), (-10f64).to_radians());
    let m = run(Some(saved));
    assert_eq!(m.valid, 1, "reason {}", m.invalid_reason);
    let (p, _) = psi_error(&m, &truth);
    assert!(p < 0.005, "{p} m from the truth");
    // From the starting place: no valid ψ near the truth (nothing found, or a pose a period
    // away).
    let m = run(None);
    let (p, _) = psi_error(&m, &truth);
    assert!(m.valid == 0 || p > 1.0, "valid {} and {p} m off", m.valid);
}

#[test]
fn a_frame_of_other_intrinsics_or_mount_is_refused_naming_both() {
    let s = source(16);
    let good = s.head.header();
    let len = s.head.frame_bytes();
    s.tracker
        .check_frame(&good, len)
        .expect("the camera's own frames");
    let mut h = good;
    h.intrinsics[0] *= 1.01;
    let err = s
        .tracker
        .check_frame(&h, len)
        .expect_err("another focal length");
    assert!(
        err.contains("intrinsics") && err.contains("camera.hfov_deg"),
        "{err}"
    );
    let mut h = good;
    h.mount_position[2] += 0.01;
    let err = s.tracker.check_frame(&h, len).expect_err("another mount");
    assert!(
        err.contains("nominal mount") && err.contains("camera.offset"),
        "{err}"
    );
}
