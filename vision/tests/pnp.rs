//! The blob + PnP estimator behind the seam (`estimator.kind = "pnp"`): the tracker runs it
//! like the GA, ψ near the truth for a still and a walking head, invalid with a reason when
//! the course is out of view, and an image of the wrong size is an invalid estimate.

use common::msg::{HeadPose, PsiInvalid};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use vision::pipeline::psi_error;
use vision::pnp::{PnpEstimator, PnpSettings};
use vision::{
    CameraConfig, EstimatorKind, EstimatorSection, Image, InProcessCamera, InvalidReason,
    PoseEstimator, Source,
};

fn pnp_camera(count: usize) -> InProcessCamera {
    let est = EstimatorSection {
        kind: EstimatorKind::Pnp,
        ..EstimatorSection::default()
    };
    let cam = CameraConfig {
        source: Source::Vision,
        rate_hz: 100.0,
        ..CameraConfig::default()
    };
    let course = camera::CourseConfig {
        count,
        ..camera::CourseConfig::default()
    };
    InProcessCamera::new(&est, &cam, &course, &common::Scene::default()).expect("camera")
}

/// Frame `k` (a state every 10 ms) of a head at `x` turned by `yaw_deg`, and its truth in Σ_R.
fn capture(s: &mut InProcessCamera, k: u64, x: f64, yaw_deg: f64) -> (HeadPose, Isometry3<f64>) {
    let head = Isometry3::from_parts(
        Translation3::new(x, 0.0, 1.57),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians()),
    );
    let truth = common::Scene::default().target_pose().inverse() * head;
    (s.capture(&head, 10 * k, k as f64 * 0.01), truth)
}

#[test]
fn the_tracker_runs_the_pnp_estimator_it_was_configured_with() {
    let s = pnp_camera(16);
    assert_eq!(s.tracker.estimator_kind(), EstimatorKind::Pnp);
    assert_eq!(
        pnp_camera_ga().tracker.estimator_kind(),
        EstimatorKind::Ga,
        "the default"
    );
}

fn pnp_camera_ga() -> InProcessCamera {
    let cam = CameraConfig {
        source: Source::Vision,
        rate_hz: 100.0,
        ..CameraConfig::default()
    };
    InProcessCamera::new(
        &EstimatorSection::default(),
        &cam,
        &camera::CourseConfig::default(),
        &common::Scene::default(),
    )
    .expect("camera")
}

#[test]
fn a_still_head_gives_a_valid_psi_near_the_truth() {
    let mut s = pnp_camera(16);
    let mut errors = Vec::new();
    for k in 0..20 {
        let (m, truth) = capture(&mut s, k, 0.0, 0.0);
        if k >= 3 {
            assert_eq!(m.valid, 1, "frame {k}: reason {}", m.invalid_reason);
            errors.push(psi_error(&m, &truth));
        }
    }
    let worst = errors
        .iter()
        .fold((0.0f64, 0.0f64), |a, e| (a.0.max(e.0), a.1.max(e.1)));
    assert!(
        worst.0 < 0.01 && worst.1.to_degrees() < 0.5,
        "worst {} mm, {}°",
        worst.0 * 1e3,
        worst.1.to_degrees()
    );
}

#[test]
fn a_walking_swaying_head_is_tracked() {
    // 0.4 m/s along the path with a ±8° yaw.
    let mut s = pnp_camera(16);
    let (mut valid, mut sum) = (0, 0.0);
    for k in 0..150u64 {
        let x = 0.004 * k as f64;
        let yaw = 8.0 * (0.2 * k as f64).sin();
        let (m, truth) = capture(&mut s, k, x, yaw);
        if m.valid == 1 {
            valid += 1;
            sum += psi_error(&m, &truth).0;
        }
    }
    let mean_mm = sum / f64::from(valid.max(1)) * 1e3;
    assert!(valid >= 140, "{valid} of 150 valid");
    assert!(mean_mm < 5.0, "mean position error {mean_mm} mm");
}

#[test]
fn the_course_out_of_view_is_invalid_with_a_reason() {
    let mut s = pnp_camera(1);
    for k in 0..5 {
        capture(&mut s, k, 0.0, 0.0);
    }
    for k in 5..15 {
        let (m, _) = capture(&mut s, k, 0.0, 150.0);
        assert_eq!(m.valid, 0, "frame {k}");
        let why = PsiInvalid::try_from(m.invalid_reason).expect("code");
        assert!(
            matches!(why, PsiInvalid::TargetNotVisible | PsiInvalid::Occluded),
            "{why:?}"
        );
    }
}

#[test]
fn an_image_of_the_wrong_size_is_an_invalid_estimate() {
    let cam = CameraConfig::default().model();
    let map = camera::Course::new(&camera::CourseConfig::default()).model();
    let mut e = PnpEstimator::new(PnpSettings::default(), cam, map);
    let wrong = Image::new(cam.width / 2, cam.height);
    let est = e.estimate(&wrong.view());
    assert!(matches!(est.valid, Err(InvalidReason::Image(_))), "{est:?}");
    assert_eq!(e.work().frames, 0);
}

#[test]
fn bad_settings_name_their_key() {
    let bad = PnpSettings {
        max_rms_px: -1.0,
        ..PnpSettings::default()
    };
    let err = bad.validate().expect_err("negative");
    assert!(err.contains("estimator.pnp.max_rms_px"), "{err}");
}
