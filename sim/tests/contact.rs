//! Physical checks of the contact model on a passive robot (no torques).

use common::{ContactPhase, Side, N_JOINTS};
use model::Humanoid;
use sim::{Plant, PlantConfig};

fn plant(cfg: PlantConfig) -> Plant {
    Plant::new(Humanoid::default_model().expect("model"), cfg).expect("plant")
}

/// Runs a passive robot for `seconds`, checking the contact invariants at every step and
/// returning the energies.
fn passive_run(mut p: Plant, seconds: f64) -> Vec<f64> {
    let mu = p.config().friction;
    let mut energies = vec![p.energy().expect("energy")];
    let steps = (seconds / p.config().dt) as usize;
    for _ in 0..steps {
        p.step(&[0.0; N_JOINTS]).expect("step");
        for (foot, c) in p.state.contact.iter().enumerate() {
            for k in 0..2 {
                assert!(
                    c.normal[k] >= 0.0,
                    "foot {foot}: the floor pulls ({} N)",
                    c.normal[k]
                );
                assert!(
                    c.friction[k].abs() <= mu * c.normal[k] * (1.0 + 1e-9) + 1e-9,
                    "foot {foot}: friction {} outside the cone of {}",
                    c.friction[k],
                    c.normal[k]
                );
            }
            assert!(
                c.lowest > -0.005,
                "foot {foot}: sole {:.4} m into the floor",
                -c.lowest
            );
        }
        energies.push(p.energy().expect("energy"));
        if p.state.fall.is_some() {
            break;
        }
    }
    energies
}

fn assert_never_gains(energies: &[f64], what: &str) {
    let mut worst: f64 = 0.0;
    for w in energies.windows(2) {
        worst = worst.max(w[1] - w[0]);
    }
    let total = energies[energies.len() - 1] - energies[0];
    println!(
        "{what}: {} steps, energy {:.3} J -> {:.3} J, largest one-step gain {worst:.2e} J",
        energies.len() - 1,
        energies[0],
        energies[energies.len() - 1]
    );
    assert!(total <= 0.0, "{what}: gained {total} J");
    // The penetration correction may push a sole out by a fraction of a millimetre: ≤ 1 mJ a step.
    assert!(worst < 1e-3, "{what}: gained {worst} J in one step");
}

#[test]
fn a_dropped_passive_robot_lands_without_pulling_penetrating_or_gaining_energy() {
    let mut p = plant(PlantConfig::default());
    p.state.q[1] += 0.05; // dropped from 5 cm
    let e = passive_run(p, 2.0);
    assert_never_gains(&e, "drop");
}

#[test]
fn a_pushed_passive_robot_never_gains_energy() {
    for speed in [0.5, -0.8] {
        let cfg = PlantConfig {
            initial_speed: speed,
            ..PlantConfig::default()
        };
        let e = passive_run(plant(cfg), 2.0);
        assert_never_gains(&e, &format!("push {speed} m/s"));
    }
}

#[test]
fn the_supporting_foot_slips_on_low_friction_and_holds_on_high() {
    let slide = |mu: f64| {
        // A steady 45 N forward push at the waist: more than 0.05 m g, far less than 1.0 m g, and
        // too low to tip the robot over its toes.
        let push = sim::Push {
            link: "waist".into(),
            start: 0.0,
            duration: 10.0,
            force: [45.0, 0.0, 0.0],
        };
        let cfg = PlantConfig {
            friction: mu,
            pushes: vec![push],
            ..PlantConfig::default()
        };
        let mut p = plant(cfg);
        let x0 = p.state.q[0];
        let q0 = p.state.joints();
        let mut slipping = 0;
        for _ in 0..500 {
            // Hold the posture stiffly, so the body slides as one piece instead of folding.
            let (q, qd) = (p.state.joints(), p.state.joint_rates());
            let mut tau = [0.0; N_JOINTS];
            for k in 1..N_JOINTS {
                // Light arm links get gentle gains: explicit damping must stay below 2 I / dt.
                let (kp, kd) = if (10..16).contains(&k) {
                    (30.0, 0.5)
                } else {
                    (3000.0, 60.0)
                };
                tau[k] = kp * (q0[k] - q[k]) - kd * qd[k];
            }
            p.step(&tau).expect("step");
            if p.state.support_contact().phase == ContactPhase::Slipping {
                slipping += 1;
            }
        }
        (p.state.q[0] - x0, slipping)
    };
    let (low, low_slip) = slide(0.05);
    let (high, high_slip) = slide(1.0);
    println!("mu 0.05: support pivot moved {low:.4} m, {low_slip} slipping steps; mu 1.0: {high:.5} m, {high_slip}");
    // A rigid body pushed by F against kinetic friction slides ½ (F/m − μ g) t² in t.
    let expected = 0.5 * (45.0 / 64.2 - 0.05 * 9.81) * 0.5f64.powi(2);
    assert!(
        low_slip > 300,
        "low friction should slide: {low_slip} slipping steps of 500"
    );
    assert!(
        (low - expected).abs() < 0.35 * expected,
        "slid {low} m, a rigid block would slide {expected} m"
    );
    assert!(
        high.abs() < 1e-4 && high_slip == 0,
        "high friction should hold: {high} m, {high_slip} steps"
    );
}

#[test]
fn a_support_switch_keeps_every_link_where_it_is_and_as_it_moves() {
    let mut p = plant(PlantConfig {
        initial_speed: 0.3,
        ..PlantConfig::default()
    });
    for _ in 0..50 {
        p.step(&[0.0; N_JOINTS]).expect("step");
    }
    let e0 = p.energy().expect("energy");
    let before = p.link_states();
    let side = p.state.support;
    p.switch_support().expect("switch");
    assert_eq!(p.state.support, side.other());
    let after = p.link_states();
    for (name, c, v) in &before {
        let (_, c2, v2) = after
            .iter()
            .find(|(n, _, _)| n == name)
            .expect("same links");
        assert!(
            (c - c2).norm() < 1e-12,
            "{name} jumped by {:e} m",
            (c - c2).norm()
        );
        assert!(
            (v - v2).norm() < 1e-12,
            "{name} velocity jumped by {:e} m/s",
            (v - v2).norm()
        );
    }
    assert!((p.energy().expect("energy") - e0).abs() < 1e-9);
    // And the simulation goes on from the re-rooted state without a jump either.
    p.step(&[0.0; N_JOINTS]).expect("step");
    for (name, c, _) in &before {
        let (_, c2, _) = p
            .link_states()
            .into_iter()
            .find(|(n, _, _)| n == name)
            .expect("link");
        assert!(
            (c - c2).norm() < 0.01,
            "{name} moved {} m in one step after the switch",
            (c - c2).norm()
        );
    }
    let _ = Side::Right;
}

#[test]
fn knees_do_not_hyperextend_while_the_robot_collapses() {
    let mut p = plant(PlantConfig::default());
    let mut worst: f64 = 0.0;
    for _ in 0..1500 {
        // Push both knees toward hyperextension.
        let mut tau = [0.0; N_JOINTS];
        tau[2] = -60.0;
        tau[5] = 60.0;
        p.step(&tau).expect("step");
        worst = worst.max(-p.state.q[2 + 2]).max(p.state.q[2 + 5]);
        if p.state.fall.is_some() {
            break;
        }
    }
    assert!(worst < 0.01, "a knee went {worst} rad past straight");
}

#[test]
fn bad_torques_and_configs_are_refused() {
    let mut p = plant(PlantConfig::default());
    let mut tau = [0.0; N_JOINTS];
    tau[4] = f64::NAN;
    let q = p.state.q;
    let err = p.step(&tau).expect_err("NaN torque");
    assert!(err.to_string().contains("joint 5"), "{err}");
    assert_eq!(p.state.q, q, "a refused torque must not be integrated");
    for (cfg, key) in [
        (
            PlantConfig {
                friction: 0.0,
                ..PlantConfig::default()
            },
            "plant.friction",
        ),
        (
            PlantConfig {
                friction: -1.0,
                ..PlantConfig::default()
            },
            "plant.friction",
        ),
        (
            PlantConfig {
                dt: f64::INFINITY,
                ..PlantConfig::default()
            },
            "plant.dt",
        ),
    ] {
        let e = Plant::new(Humanoid::default_model().expect("model"), cfg).expect_err("bad config");
        assert!(e.to_string().contains(key), "{e}");
    }
}
