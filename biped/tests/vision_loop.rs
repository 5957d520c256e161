//! Vision in the loop (issue 6): the walk with ψ estimated from the head camera's images,
//! in-process, with the default estimator seed. Asserted as it is today: the tracking quality
//! and the first 20 s of walking at D = 25 and 50. 100 steps are reached with some seeds and
//! not others (the README's table gives every seed tried), so they are not asserted here.

use biped::{RunConfig, Runner};

fn walk_with_vision(d: f64, max_time: f64) -> biped::Outcome {
    let mut cfg = RunConfig::load("walk").expect("walk preset");
    cfg.controller.d = d;
    cfg.run.max_time = max_time;
    cfg.run.steps = 100;
    cfg.vision.source = vision::Source::Vision;
    cfg.vision.rate_hz = vision::config::CAMERA_RATE_HZ;
    Runner::new(&cfg)
        .expect("runner")
        .run(None, |_, _| {})
        .expect("run")
}

fn check_tracking(d: f64, o: &biped::Outcome) {
    let e = o.psi_errors.as_ref().expect("camera errors");
    println!(
        "D = {d}: {} steps in {:.1} s; ψ: {}",
        o.steps,
        o.sim_time,
        e.line()
    );
    let frames = (o.sim_time * vision::config::CAMERA_RATE_HZ).round() as u64;
    assert!(e.frames + 1 >= frames, "D = {d}: {} frames", e.frames);
    let share = e.valid as f64 / e.frames as f64;
    assert!(share >= 0.9, "D = {d}: only {:.1} % valid", 100.0 * share);
    assert!(
        e.position_mean_mm <= 6.0 && e.position_p95_mm <= 15.0 && e.rotation_mean_deg <= 0.3,
        "D = {d}: {}",
        e.line()
    );
    let u = o.psi_use.expect("ψ statistics");
    assert_eq!(u.periods, u.fresh + u.held + u.dropped, "{u:?}");
}

/// Walk 20 s with vision in the loop and with true ψ at the same rate: no fall, at least 80 %
/// of the true-ψ walk's steps, and ψ within bounds.
fn check_20_s(d: f64) {
    let o = walk_with_vision(d, 20.0);
    check_tracking(d, &o);
    assert!(
        o.fall.is_none() && o.error.is_none(),
        "{} steps: {:?} {:?}",
        o.steps,
        o.fall,
        o.error
    );
    let mut cfg = RunConfig::load("walk").expect("walk preset");
    cfg.controller.d = d;
    cfg.run.max_time = 20.0;
    cfg.vision.rate_hz = vision::config::CAMERA_RATE_HZ;
    let truth = Runner::new(&cfg)
        .expect("runner")
        .run(None, |_, _| {})
        .expect("run");
    println!(
        "D = {d}: true ψ at the camera rate: {} steps in 20 s",
        truth.steps
    );
    assert!(
        f64::from(o.steps) >= 0.8 * f64::from(truth.steps),
        "D = {d}: {} steps with vision, {} with true ψ",
        o.steps,
        truth.steps
    );
}

#[test]
fn with_vision_in_the_loop_at_d25_the_robot_walks_20_s_and_psi_stays_within_6_mm() {
    check_20_s(25.0);
}

#[test]
fn with_vision_in_the_loop_at_d50_the_robot_walks_20_s_and_psi_stays_within_6_mm() {
    check_20_s(50.0);
}
