//! The ψ gate: the last valid ψ is held up to `psi_max_age`, then τh = 0 (every fallback
//! period counted); a ψ is carried forward from its capture by the joint angles; blending
//! averages the camera's noise without lagging the motion.

use common::{ContactPhase, Scene};
use laws::{ControlLaw, Observation, Psi, Vla, VlaConfig};
use model::Humanoid;
use sim::{Plant, PlantConfig};

fn obs(plant: &Plant, scene: &Scene, t: f64, psi: bool, dz: f64) -> Observation {
    let (mut p, r) = plant.head_pose();
    p.z += dz; // the head moved from where ψd's origin was fixed
    Observation {
        psi: psi.then(|| Psi::from_head_pose(&p, &r, scene)),
        ..observe(plant, scene, t, false)
    }
}

#[test]
fn last_valid_psi_is_held_within_the_age_limit_then_tau_h_is_zero_and_both_are_counted() {
    let humanoid = Humanoid::default_model().expect("model");
    let plant = Plant::new(humanoid.clone(), PlantConfig::default()).expect("plant");
    let scene = Scene::default();
    let cfg = VlaConfig {
        psi_max_age: 0.05,
        feedforward: false,
        waist: false,
        ..VlaConfig::default()
    };
    let mut law = Vla::new(humanoid, cfg, &scene).expect("law");
    // Before any valid ψ: no head torque, not a fallback.
    law.torque(&obs(&plant, &scene, 0.0, false, 0.0));
    assert_eq!(law.telemetry().terms.expect("terms").head, [0.0; 17]);
    // The first valid ψ fixes ψd's origin; at t = 0.01 the head is 2 cm lower, then no ψ.
    law.torque(&obs(&plant, &scene, 0.009, true, 0.0));
    let fresh = law.torque(&obs(&plant, &scene, 0.01, true, -0.02));
    assert!(fresh.iter().any(|t| t.abs() > 1.0), "{fresh:?}");
    let mut t = 0.011;
    while t < 0.1 {
        let mut o = obs(&plant, &scene, t, false, 0.0);
        o.psi_captured = f64::NAN; // never read when psi is None
        let tau = law.torque(&o);
        let head = law.telemetry().terms.expect("terms").head;
        if t - 0.01 <= 0.05 {
            assert_eq!(tau, fresh, "held at t = {t}");
        } else {
            assert_eq!(head, [0.0; 17], "dropped at t = {t}");
        }
        t += 0.001;
    }
    let s = law.telemetry().psi_stats.expect("stats");
    assert_eq!(s.fresh, 2);
    assert_eq!(s.held + s.dropped, s.fallback());
    assert!((49..=51).contains(&s.held), "{s:?}");
    assert!((38..=40).contains(&s.dropped), "{s:?}");
    assert!(s.max_age_s <= 0.05 + 1e-9);
}

/// Observation of the plant's current state with its true ψ (or none).
fn observe(plant: &Plant, scene: &Scene, t: f64, psi: bool) -> Observation {
    let (p, r) = plant.head_pose();
    Observation {
        t,
        t_switch: 0.0,
        support: plant.state.support,
        switches: 0,
        q: plant.state.joints(),
        qd: plant.state.joint_rates(),
        free_foot: ContactPhase::Swing,
        support_foot: ContactPhase::Flat,
        psi: psi.then(|| Psi::from_head_pose(&p, &r, scene)),
        psi_captured: t,
    }
}

#[test]
fn a_held_psi_is_carried_forward_by_the_joint_angles() {
    let humanoid = Humanoid::default_model().expect("model");
    let mut plant = Plant::new(humanoid.clone(), PlantConfig::default()).expect("plant");
    let scene = Scene::default();
    let law = |predict: bool| {
        let cfg = VlaConfig {
            psi_max_age: 0.2,
            psi_predict: predict,
            feedforward: false,
            waist: false,
            ..VlaConfig::default()
        };
        Vla::new(humanoid.clone(), cfg, &scene).expect("law")
    };
    // Three laws see the same states: one a fresh true ψ every period, two only the first ψ
    // (then none), one carrying it forward and one holding it as captured.
    let (mut fresh, mut predicted, mut held) = (law(true), law(true), law(false));
    let start = plant.head_pose().0;
    let zero = [0.0; 17];
    let mut t = 0.0;
    for k in 0..150 {
        let first = k == 0;
        fresh.torque(&observe(&plant, &scene, t, true));
        let mut o = observe(&plant, &scene, t, first);
        o.psi_captured = 0.0;
        predicted.torque(&o);
        held.torque(&o);
        plant.step(&zero).expect("step"); // no torque: the body sags, the head moves
        t += 0.001;
    }
    let o = observe(&plant, &scene, t, true);
    let truth = fresh.torque(&o);
    let mut stale = o;
    stale.psi = None;
    let by_q = predicted.torque(&stale);
    let as_captured = held.torque(&stale);
    let moved = (plant.head_pose().0 - start).norm();
    assert!(moved > 0.005, "the head moved only {moved} m: no test");
    let err = |tau: &[f64; 17]| {
        tau.iter()
            .zip(&truth)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let size = truth.iter().map(|x| x * x).sum::<f64>().sqrt();
    println!(
        "head moved {:.1} mm in 150 ms; |τh| {size:.1} N·m, error carried forward {:.3}, held {:.1}",
        moved * 1e3,
        err(&by_q),
        err(&as_captured)
    );
    assert!(
        err(&by_q) < 0.01 * size.max(1.0),
        "carried forward: {by_q:?} vs fresh {truth:?}"
    );
    assert!(
        err(&as_captured) > 20.0 * err(&by_q).max(1e-3),
        "holding as captured should be far off"
    );
    let s = predicted.telemetry().psi_stats.expect("stats");
    assert_eq!(
        (s.fresh, s.held, s.predicted, s.unpredicted),
        (1, 150, 150, 0)
    );
    assert!((s.max_predicted_m - moved).abs() < 0.002, "{s:?}");
    assert_eq!(held.telemetry().psi_stats.expect("stats").predicted, 0);
}

/// δψ (m, head frame) of `law` after `periods` control periods of a plant sagging under zero
/// torque, ψ arriving every 5th period (the 200 Hz camera) with white noise of σ = `noise` m
/// per axis, against the true δψ; returns the RMS error of δψ over the last half.
fn delta_psi_error(blend: f64, noise: f64, periods: usize) -> f64 {
    let humanoid = Humanoid::default_model().expect("model");
    let mut plant = Plant::new(humanoid.clone(), PlantConfig::default()).expect("plant");
    let scene = Scene::default();
    let law = |blend: f64| {
        let cfg = VlaConfig {
            psi_blend: blend,
            feedforward: false,
            waist: false,
            ..VlaConfig::default()
        };
        Vla::new(humanoid.clone(), cfg, &scene).expect("law")
    };
    let (mut truth, mut camera) = (law(1.0), law(blend));
    let mut rng = common::rng::SplitMix64::new(7);
    let (mut t, mut sum, mut n) = (0.0, 0.0, 0);
    let (mut captured, mut psi) = (0.0, None);
    for k in 0..periods {
        let o = observe(&plant, &scene, t, true);
        truth.torque(&o);
        if k % 5 == 0 {
            let (mut p, r) = plant.head_pose();
            if k > 0 {
                p += nalgebra::Vector3::new(rng.normal(), rng.normal(), rng.normal()) * noise;
            }
            captured = t;
            psi = Some(Psi::from_head_pose(&p, &r, &scene));
        }
        let mut c = o;
        c.psi = psi;
        c.psi_captured = captured;
        camera.torque(&c);
        if k >= periods / 2 {
            let (a, b) = (
                truth.telemetry().terms.expect("terms"),
                camera.telemetry().terms.expect("terms"),
            );
            sum += (0..3)
                .map(|i| (a.delta_psi[i] - b.delta_psi[i]).powi(2))
                .sum::<f64>();
            n += 1;
        }
        plant.step(&[0.0; 17]).expect("step");
        t += 0.001;
    }
    (sum / n as f64).sqrt()
}

#[test]
fn blending_averages_the_camera_noise_without_lagging_the_motion() {
    // Exact ψ, 5 ms apart, the head sagging: carried forward and blended, no lag.
    let exact = delta_psi_error(0.3, 0.0, 150);
    // Noisy ψ: blended at 0.3 against the newest frame alone.
    let alone = delta_psi_error(1.0, 0.003, 150);
    let blended = delta_psi_error(0.3, 0.003, 150);
    println!(
        "δψ RMS error: exact ψ blended {:.3} mm; σ = 3 mm: newest alone {:.2} mm, blended {:.2} mm",
        exact * 1e3,
        alone * 1e3,
        blended * 1e3
    );
    assert!(
        exact < 1e-4,
        "exact ψ must be followed without lag: {exact} m"
    );
    assert!(alone > 0.003, "the noise must show: {alone} m");
    assert!(
        blended < 0.6 * alone,
        "blending should average the noise: {blended} vs {alone} m"
    );
}
