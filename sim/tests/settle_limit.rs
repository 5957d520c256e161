//! `plant.settle_limit`: a balance law that never comes to rest hands the robot back to a
//! controller that answers once it has held it for the limit, and without the limit it never
//! would.

use common::N_JOINTS;
use model::Humanoid;
use sim::{Answer, Change, Plant, PlantConfig, Supervisor};

/// What a run of `seconds` under the supervisor did: the changes with their times (s), and
/// whether the balance law was still settling at each hand-back.
struct Seen {
    changes: Vec<(f64, Change)>,
    settling_at_handback: Vec<bool>,
    handbacks_at_limit: u64,
    fallback_at_end: bool,
}

/// Silent for the first 0.1 s (the fallback takes over at once), then a controller answers
/// every period (with zero torque: only the supervisor's decision is looked at, and the run
/// stops at the hand-back).
fn run(settle_speed: f64, settle_limit: f64, seconds: f64) -> Seen {
    let cfg = PlantConfig::default();
    let mut gains = cfg.fallback.clone();
    gains.settle_speed = settle_speed;
    let humanoid = Humanoid::default_model().expect("model");
    let mut plant = Plant::new(humanoid.clone(), cfg.clone()).expect("plant");
    let mut sup =
        Supervisor::new(humanoid, gains, cfg.fallback_ramp, settle_limit).expect("supervisor");
    let mut seen = Seen {
        changes: vec![],
        settling_at_handback: vec![],
        handbacks_at_limit: 0,
        fallback_at_end: false,
    };
    let periods = (seconds / cfg.dt).round() as u64;
    for k in 0..periods {
        let state = plant.state_message(1, k);
        let answer = if state.t_sim < 0.1 {
            Answer::Silent
        } else {
            Answer::Torque([0.0; N_JOINTS])
        };
        let settling = sup.law().is_some_and(|l| l.settling());
        let d = sup.decide(answer, &state);
        seen.fallback_at_end = d.fallback;
        if let Some(c) = d.change {
            seen.changes.push((state.t_sim, c));
            if matches!(c, Change::Left | Change::LeftAtSettleLimit) {
                seen.settling_at_handback.push(settling);
                break;
            }
        }
        plant.step(&d.tau).expect("step");
        assert!(
            plant.state.fall.is_none(),
            "the robot fell at t = {:.3} s under the balance law",
            plant.state.t
        );
    }
    seen.handbacks_at_limit = sup.settle_limit_handbacks;
    seen
}

#[test]
fn a_law_that_never_settles_hands_back_at_the_limit() {
    // settle_speed = 0: the centre of mass is never slower than 0 m/s, the law never at rest.
    let s = run(0.0, 1.0, 3.0);
    let kinds: Vec<Change> = s.changes.iter().map(|c| c.1).collect();
    assert!(
        matches!(
            kinds.as_slice(),
            [
                Change::Entered(_),
                Change::HeldBack,
                Change::LeftAtSettleLimit
            ]
        ),
        "changes {:?}",
        s.changes
    );
    let (t_left, _) = s.changes[2];
    // Entered at t = 0; handed back at the first period 1 s later.
    assert!(
        (t_left - 1.0).abs() < 1.5e-3,
        "handed back at t = {t_left} s, expected 1 s after the takeover at 0 s"
    );
    assert_eq!(s.settling_at_handback, vec![true]);
    assert_eq!(s.handbacks_at_limit, 1);
}

#[test]
fn without_the_limit_a_law_that_never_settles_keeps_the_robot() {
    let s = run(0.0, f64::INFINITY, 3.0);
    let kinds: Vec<Change> = s.changes.iter().map(|c| c.1).collect();
    assert!(
        matches!(kinds.as_slice(), [Change::Entered(_), Change::HeldBack]),
        "changes {:?}",
        s.changes
    );
    assert!(
        s.fallback_at_end,
        "the fallback no longer held the robot at 3 s"
    );
    assert_eq!(s.handbacks_at_limit, 0);
}

#[test]
fn a_law_that_settles_hands_back_before_the_limit() {
    let s = run(PlantConfig::default().fallback.settle_speed, 5.0, 5.0);
    let last = s.changes.last().copied();
    assert!(
        matches!(last, Some((t, Change::Left)) if t < 5.0),
        "changes {:?}",
        s.changes
    );
    assert_eq!(s.settling_at_handback, vec![false]);
    assert_eq!(s.handbacks_at_limit, 0);
}

#[test]
fn a_settle_limit_must_be_positive() {
    for bad in [0.0, -1.0, f64::NAN] {
        let cfg = PlantConfig {
            settle_limit: bad,
            ..PlantConfig::default()
        };
        let e = cfg.validate().expect_err("accepted");
        assert_eq!(e.key, "plant.settle_limit", "{bad}");
    }
    let cfg = PlantConfig {
        settle_limit: f64::INFINITY,
        ..PlantConfig::default()
    };
    cfg.validate().expect("inf is no limit");
}
