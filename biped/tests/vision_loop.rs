//! Vision in the loop: the walk with ψ estimated from the head camera's images,
//! in-process, with the default estimator seed: 100 steps at D = 25 and 50 and the tracking
//! quality. One seed is one deterministic run of a chaotic walk; the README's table gives the
//! six seeds tried (11 of 12 runs walk 100 steps).

use biped::{RunConfig, Runner};

/// The `walk` preset for 100 steps (at most 120 s) at D = `d`, ψ from `source` at the
/// camera rate.
fn walk(d: f64, source: vision::Source) -> biped::Outcome {
    let mut cfg = RunConfig::load("walk").expect("walk preset");
    cfg.controller.vla.d = d;
    cfg.run.max_time = 120.0;
    cfg.run.steps = 100;
    cfg.camera.source = source;
    cfg.camera.rate_hz = vision::config::CAMERA_RATE_HZ;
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

/// Walk 100 steps with vision in the loop (the default seed), and with true ψ at the same
/// rate for the side-by-side line: no fall, 100 steps, and ψ within bounds.
fn check_100_steps(d: f64) {
    let o = walk(d, vision::Source::Vision);
    check_tracking(d, &o);
    let truth = walk(d, vision::Source::Truth);
    println!(
        "D = {d}: true ψ at the camera rate: {} steps in {:.1} s; vision: {} steps in {:.1} s",
        truth.steps, truth.sim_time, o.steps, o.sim_time
    );
    assert!(
        o.fall.is_none() && o.error.is_none() && o.steps >= 100,
        "D = {d}: {} steps with vision: {:?} {:?}",
        o.steps,
        o.fall,
        o.error
    );
    let u = o.psi_use.expect("ψ statistics");
    assert!(u.predicted > u.periods / 2, "ψ not carried forward: {u:?}");
    // Carried forward over at most psi_max_age = 0.1 s at walking speed: centimetres.
    assert!(u.max_predicted_m < 0.1, "implausible prediction: {u:?}");
    let used = o.psi_used_errors.as_ref().expect("used-ψ errors");
    println!("D = {d}: ψ the controller used: {}", used.error_line());
    assert!(
        used.position_mean_mm <= 6.0 && used.position_p95_mm <= 15.0,
        "D = {d}: ψ used: {}",
        used.error_line()
    );
}

#[test]
fn with_vision_in_the_loop_at_d25_the_robot_walks_100_steps_and_psi_stays_within_6_mm() {
    check_100_steps(25.0);
}

#[test]
fn with_vision_in_the_loop_at_d50_the_robot_walks_100_steps_and_psi_stays_within_6_mm() {
    check_100_steps(50.0);
}

/// The second estimator behind the seam in a walk: a few seconds of the `walk` preset at
/// D = 25 with `estimator.kind = "pnp"`. It runs behind the tracker in the loop (ψ from the
/// camera, most frames valid) and its errors are measured against the truth; how far it
/// walks is in docs/results/estimators.md.
#[test]
fn the_pnp_estimator_runs_behind_the_seam_in_a_walk() {
    let mut cfg = RunConfig::load("walk").expect("walk preset");
    cfg.controller.vla.d = 25.0;
    cfg.run.max_time = 4.0;
    cfg.camera.source = vision::Source::Vision;
    cfg.camera.rate_hz = vision::config::CAMERA_RATE_HZ;
    cfg.set("estimator.kind=\"pnp\"")
        .expect("the pnp estimator");
    let o = Runner::new(&cfg)
        .expect("runner")
        .run(None, |_, _| {})
        .expect("run");
    let e = o.psi_errors.as_ref().expect("camera errors");
    println!(
        "pnp, D = 25: {} steps in {:.1} s; ψ: {}",
        o.steps,
        o.sim_time,
        e.line()
    );
    assert!(e.frames > 0 && e.valid > 0, "{}", e.line());
    let share = e.valid as f64 / e.frames as f64;
    assert!(
        share >= 0.5,
        "only {:.1} % valid: {}",
        100.0 * share,
        e.line()
    );
    assert!(
        e.position_mean_mm.is_finite() && e.position_mean_mm < 20.0,
        "{}",
        e.line()
    );
}
