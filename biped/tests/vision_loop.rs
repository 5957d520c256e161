//! Vision in the loop (issue 6): the walk with ψ estimated from the head camera's images,
//! in-process. What the loop achieves today is asserted as it is: the tracking quality over
//! the walk, and at D = 25 the walking for the first 8 s (the README and the issue notes say
//! how far it gets beyond, and that 100 steps are not reached reliably).

use biped::{RunConfig, Runner};

fn walk_with_vision(d: f64, max_time: f64) -> biped::Outcome {
    let mut cfg = RunConfig::load("walk").expect("walk preset");
    cfg.controller.d = d;
    cfg.run.max_time = max_time;
    cfg.vision.source = vision::Source::Vision;
    cfg.vision.rate_hz = 100.0;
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
    let frames = (o.sim_time * 100.0).round() as u64;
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

#[test]
fn with_vision_in_the_loop_the_robot_walks_at_d25_and_psi_stays_within_6_mm() {
    let o = walk_with_vision(25.0, 8.0);
    check_tracking(25.0, &o);
    assert!(
        o.fall.is_none() && o.error.is_none(),
        "{:?} {:?}",
        o.fall,
        o.error
    );
    assert!(o.steps >= 14, "{} steps in 8 s", o.steps);
}

#[test]
fn with_vision_in_the_loop_at_d50_psi_stays_within_6_mm() {
    let o = walk_with_vision(50.0, 3.0);
    check_tracking(50.0, &o);
}
