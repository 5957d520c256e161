//! The plant's fallback for a silent controller (laws::Balance), in-process: the walk goes
//! silent at instants across the gait, the fallback holds the robot for 10 s and 60 s of
//! simulated time without a fall (the equivalent of a real-time controller gap, and of one in
//! lockstep), a fresh walk then takes over from standing and walks on, and the torque steps at
//! both handovers stay small. The balance law also stands from t = 0 (the `stand` law); the
//! posture hold it replaces falls.

use biped::fallback::{gait_instants, max_of, run_gap, run_psi_loss, Gap, Instant, Part, PsiLoss};
use biped::RunConfig;
use laws::ControlLaw;

/// Largest torque step per period (N·m, any joint) over the first 5 ms after the fallback took
/// over, and after the new walk did, measured over the named instants of two steps at D = 25
/// and 50 (`-- --nocapture` prints them; 42–54 N·m into the new walk without its ramp); the
/// test allows twice these.
const STEP_IN: f64 = 22.0;
const STEP_OUT: f64 = 0.55;

fn walk() -> RunConfig {
    RunConfig::load("walk").expect("walk preset")
}

/// Instants every 0.05 s over two steps from the 16th switch, and the named ones of those
/// steps (double support just after the switch, toe-off, lift-off, mid-step, 5 ms before
/// touchdown): the instants of `biped fallback-table`.
fn instants(d: f64) -> (Vec<Instant>, Vec<Instant>) {
    gait_instants(&walk(), d, 16, 2, 0.05).expect("instants")
}

/// The fallback alone for `length` s from each instant (no walk after it).
fn hold(d: f64, instants: &[Instant], length: f64) {
    let mut fell = Vec::new();
    for i in instants {
        let gap = Gap {
            steps_after: 0,
            max_after: 0.0,
            ..Gap::new(i.t, length)
        };
        let o = run_gap(&walk(), d, &gap).expect("run");
        assert!(o.error.is_none(), "{:?}", o.error);
        assert!(
            !matches!(o.fall, Some((_, Part::Before, _))),
            "the walk fell before the gap at {}: {:?}",
            i.t,
            o.fall
        );
        if let Some((t, _, why)) = &o.fall {
            fell.push(format!(
                "gap at {:.3} s ({}): fell at {t:.2} s, {why}",
                i.t, i.label
            ));
        }
        assert!(o.end >= i.t + length - 1e-6, "{:?}", o);
    }
    assert!(fell.is_empty(), "D = {d}:\n{}", fell.join("\n"));
}

fn holds_10_s_from_every_instant(d: f64) {
    let (every, named) = instants(d);
    assert!(every.len() >= 14, "{} instants", every.len());
    assert!(named.len() >= 8, "{named:?}");
    for kind in ["toe", "swing", "slipping"] {
        assert!(
            named.iter().any(|i| i.label.contains(kind)),
            "no named instant with the free foot {kind}: {named:?}"
        );
    }
    hold(d, &every, 10.0);
    hold(d, &named, 10.0);
}

#[test]
fn the_fallback_holds_10_s_from_every_instant_of_two_steps_d25() {
    holds_10_s_from_every_instant(25.0);
}

#[test]
fn the_fallback_holds_10_s_from_every_instant_of_two_steps_d50() {
    holds_10_s_from_every_instant(50.0);
}

/// Double support, mid-step and just before touchdown of the first step.
fn three(named: &[Instant]) -> Vec<Instant> {
    let mid = named.iter().find(|i| (0.4..0.6).contains(&i.fraction));
    let late = named.iter().find(|i| i.fraction > 0.9);
    [named.first(), mid, late]
        .into_iter()
        .flatten()
        .cloned()
        .collect()
}

#[test]
fn the_fallback_holds_60_s() {
    for d in [25.0, 50.0] {
        let picked = three(&instants(d).1);
        assert_eq!(picked.len(), 3, "{picked:?}");
        hold(d, &picked, 60.0);
    }
}

#[test]
fn after_a_10_s_gap_a_new_walk_takes_20_steps_and_the_handovers_have_no_torque_jump() {
    // The handovers themselves, over their first 5 ms (later steps are the laws' own contact
    // events, docs/fallback.md), against twice the largest steps measured there.
    const FIRST: f64 = 0.005;
    for d in [25.0, 50.0] {
        for i in instants(d).1 {
            let gap = Gap {
                window: Some(FIRST),
                ..Gap::new(i.t, 10.0)
            };
            let o = run_gap(&walk(), d, &gap).expect("run");
            let at = format!("D = {d}, gap at {:.3} s ({})", i.t, i.label);
            assert!(o.fall.is_none() && o.error.is_none(), "{at}: {o:?}");
            assert!(o.steps_after >= 20, "{at}: {} steps", o.steps_after);
            let (step_in, step_out) = (max_of(&o.step_in), max_of(&o.step_out));
            assert!(
                step_in <= 2.0 * STEP_IN,
                "{at}: {step_in} N·m at the fallback's start"
            );
            assert!(
                step_out <= 2.0 * STEP_OUT,
                "{at}: {step_out} N·m at the new walk's start"
            );
            // Without the ramp the new walk's first torque is a jump (the check can fail).
            let cold = Gap {
                ramp_out: 0.0,
                steps_after: 1,
                max_after: 0.2,
                ..gap
            };
            let o = run_gap(&walk(), d, &cold).expect("run");
            let cold_out = max_of(&o.step_out);
            eprintln!("{at}: first 5 ms in {step_in:.2}, out {step_out:.2}, out without ramp {cold_out:.2} N·m");
            assert!(
                cold_out > 2.0 * step_out,
                "{at}: the ramp should at least halve the new walk's first step: {step_out} N·m with it, {cold_out} without"
            );
        }
    }
}

#[test]
fn a_gap_of_60_s_then_a_new_walk() {
    for d in [25.0, 50.0] {
        let i = &instants(d).1[2];
        let o = run_gap(&walk(), d, &Gap::new(i.t, 60.0)).expect("run");
        assert!(o.fall.is_none(), "D = {d}: {o:?}");
        assert!(o.steps_after >= 20, "D = {d}: {} steps", o.steps_after);
    }
}

#[test]
fn a_fresh_walk_takes_over_from_the_walk_at_every_instant_of_a_step() {
    // A 0 s gap: the new walk finds the robot walking (its restart ramp starts ψd at the
    // head's speed; from rest, ψd braked the head and the walk fell after 4–14 steps).
    let mut fell = Vec::new();
    for d in [25.0, 50.0] {
        for i in instants(d).1 {
            let o = run_gap(&walk(), d, &Gap::new(i.t, 0.0)).expect("run");
            assert!(o.error.is_none(), "{:?}", o.error);
            if o.fall.is_some() || o.steps_after < 20 {
                fell.push(format!(
                    "D = {d}, {:.3} s ({}): {} steps, {:?}",
                    i.t, i.label, o.steps_after, o.fall
                ));
            }
        }
    }
    assert!(fell.is_empty(), "{}", fell.join("\n"));
}

#[test]
fn in_real_time_a_new_walk_takes_over_once_the_fallback_has_caught_the_robot() {
    // The silent walk's last torque held 50 ms (real time), gaps of 0.3 and 1 s from each named
    // instant at D = 25: 1 ms after a toe-first landing that torque throws the robot back and
    // the fallback is still stepping after 1 s; a walk that took over then fell within 9 steps.
    // The new walk now waits until the fallback is not settling (laws::Balance::settling).
    let mut fell = Vec::new();
    for i in instants(25.0).1 {
        for length in [0.3, 1.0] {
            let gap = Gap {
                hold: 0.05,
                ..Gap::new(i.t, length)
            };
            let o = run_gap(&walk(), 25.0, &gap).expect("run");
            assert!(o.error.is_none(), "{:?}", o.error);
            if o.fall.is_some() || o.steps_after < 20 {
                fell.push(format!(
                    "{length} s gap at {:.3} s ({}): {} steps, {:?}",
                    i.t, i.label, o.steps_after, o.fall
                ));
            }
        }
    }
    assert!(fell.is_empty(), "{}", fell.join("\n"));
}

/// ψ lost for `length` s from each named instant of two steps at D = 25 and 50, through the
/// controller's standby with `--stand-after` `stand_after` (its default if `None`): the losses
/// after which the robot fell or did not walk 20 steps (and prints how many of how many).
fn psi_losses(length: f64, stand_after: Option<f64>) -> Vec<String> {
    let (mut bad, mut runs) = (Vec::new(), 0);
    for d in [25.0, 50.0] {
        for i in instants(d).1 {
            let mut loss = PsiLoss::new(&walk(), i.t, length);
            if let Some(s) = stand_after {
                loss.stand_after = s;
            }
            let o = run_psi_loss(&walk(), d, &loss).expect("run");
            runs += 1;
            assert!(o.stood >= 1, "D = {d}, {:.3} s: never stood: {o:?}", i.t);
            if o.fall.is_some() || o.steps_after < 20 {
                bad.push(format!(
                    "D = {d}, ψ lost at {:.3} s ({}): {o:?}",
                    i.t, i.label
                ));
            }
        }
    }
    eprintln!(
        "ψ lost for {length} s, --stand-after {}: {} of {runs} losses fell or walked fewer than \
         20 steps after",
        stand_after.map_or("default".into(), |s| format!("{s} s")),
        bad.len()
    );
    bad
}

#[test]
fn with_psi_lost_the_balance_law_stands_the_robot_and_a_fresh_walk_walks_on() {
    // The default: the balance law as soon as the walk's ψ gate stops bridging.
    for length in [0.3, 2.0] {
        let bad = psi_losses(length, None);
        assert!(bad.is_empty(), "{length} s:\n{}", bad.join("\n"));
    }
    // The walk without τh falls within a second: standing only after 1 s drops the robot.
    let late = psi_losses(2.0, Some(1.0));
    assert!(late.len() >= 4, "{late:?}");
}

/// Stand from t = 0 with `law` for `seconds`; the time of the fall, if any.
fn stand(cfg: &RunConfig, law: &mut dyn ControlLaw, seconds: f64) -> Option<f64> {
    let humanoid = model::Humanoid::default_model().expect("model");
    let mut plant = sim::Plant::new(humanoid, cfg.plant.clone()).expect("plant");
    for k in 0..(seconds / cfg.plant.dt).round() as u64 {
        let obs = biped::fallback::blind(&biped::observe(&plant, &cfg.scene, k));
        plant.step(&law.torque(&obs)).expect("step");
        if plant.state.fall.is_some() {
            return Some(plant.state.t);
        }
    }
    None
}

#[test]
fn the_stand_law_stands_60_s_from_the_start_where_the_posture_hold_falls() {
    for preset in ["walk", "paper"] {
        let cfg = RunConfig::load(preset).expect("preset");
        let humanoid = model::Humanoid::default_model().expect("model");
        let mut balance = laws::Balance::with_defaults(humanoid);
        assert_eq!(
            stand(&cfg, &mut balance, 60.0),
            None,
            "{preset}: the stand law fell"
        );
        let mut posture = laws::posture::PostureHold::new();
        let fell = stand(&cfg, &mut posture, 10.0);
        assert!(
            fell.is_some_and(|t| t < 5.0),
            "{preset}: posture hold {fell:?}"
        );
    }
}
