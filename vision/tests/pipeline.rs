//! The camera source: a valid ψ near the truth for a still head at the start, and a target
//! out of view (head turned away) or hidden (an occluder) marked invalid with a reason, no
//! panic.

use common::msg::{InvalidReason, PlantState};
use nalgebra::{UnitQuaternion, Vector3};
use vision::pipeline::psi_error;
use vision::{CameraSource, Source, Sphere, VisionConfig};

fn state(seq: u64, yaw_deg: f64) -> PlantState {
    let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians());
    let q = q.quaternion();
    PlantState {
        seq,
        t_sim: seq as f64 * 1e-3,
        head_position: [0.0, 0.0, 1.57],
        head_orientation: [q.w, q.i, q.j, q.k],
        ..PlantState::default()
    }
}

fn source(count: usize) -> CameraSource {
    let mut cfg = VisionConfig {
        source: Source::Vision,
        rate_hz: 100.0,
        ..VisionConfig::default()
    };
    cfg.course.count = count;
    CameraSource::new(&cfg, &common::Scene::default()).expect("source")
}

#[test]
fn still_head_gives_a_valid_psi_near_the_truth() {
    let mut s = source(16);
    let mut last = None;
    for k in 0..20 {
        last = Some(s.capture(&state(10 * k, 0.0)));
    }
    let m = last.expect("captured");
    assert_eq!(m.valid, 1, "reason {}", m.invalid_reason);
    let (p, r) = psi_error(&m);
    assert!(p < 0.03 && r.to_degrees() < 1.0, "{p} m {r} rad");
}

#[test]
fn target_out_of_view_is_invalid_with_a_reason() {
    let mut s = source(1);
    for k in 0..5 {
        s.capture(&state(10 * k, 0.0));
    }
    for k in 5..15 {
        let m = s.capture(&state(10 * k, 150.0));
        assert_eq!(m.valid, 0);
        let why = InvalidReason::try_from(m.invalid_reason).expect("code");
        assert!(
            matches!(
                why,
                InvalidReason::TargetNotVisible | InvalidReason::Occluded
            ),
            "{why:?}"
        );
    }
}

#[test]
fn occluded_target_is_invalid_with_a_reason() {
    let mut s = source(1);
    for k in 0..5 {
        s.capture(&state(10 * k, 0.0));
    }
    // A grey ball in front of the marker, 0.5 m from the head.
    let wall = Sphere {
        centre: nalgebra::Point3::new(0.5, 0.13, 1.57),
        radius: 0.25,
        colour: [0.5, 0.5, 0.5],
    };
    s.scene_mut().occluders.push(wall);
    for k in 5..15 {
        let m = s.capture(&state(10 * k, 0.0));
        assert_eq!(m.valid, 0, "frame {k}");
        assert_ne!(m.invalid_reason, 0);
    }
}

fn state_at(seq: u64, x: f64, yaw_deg: f64) -> PlantState {
    PlantState {
        head_position: [x, 0.0, 1.57],
        ..state(seq, yaw_deg)
    }
}

#[test]
fn a_course_lost_by_a_jump_is_reacquired_from_the_colours() {
    let mut s = source(32);
    for k in 0..5 {
        assert_eq!(s.capture(&state_at(10 * k, 0.0, 0.0)).valid, 1, "frame {k}");
    }
    // The head jumps 1.2 m ahead and turns 20° between two frames: far beyond the tracker's
    // search around its prediction. Markers found by colour bring it back.
    let mut first_valid = None;
    for k in 5..15 {
        let m = s.capture(&state_at(10 * k, 1.2, 20.0));
        if m.valid == 1 {
            first_valid.get_or_insert(k);
            let (p, r) = psi_error(&m);
            assert!(p < 0.02 && r.to_degrees() < 1.0, "frame {k}: {p} m {r} rad");
        }
    }
    // The first re-found ψ is 1.2 m from the last one: implausible until the next frame
    // confirms it.
    assert!(first_valid.is_some_and(|k| k <= 8), "{first_valid:?}");
}
