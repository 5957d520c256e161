//! The ψ fallback: the last valid ψ is held up to `psi_max_age`, then τh = 0; every fallback
//! period is counted.

use common::{ContactPhase, Scene, Side};
use controller::{ControlLaw, Observation, Psi, Vla, VlaConfig};
use plant::{Humanoid, Plant, PlantConfig};

fn obs(plant: &Plant, scene: &Scene, t: f64, psi: bool, dz: f64) -> Observation {
    let (p, r) = plant.head_pose();
    let mut p = p;
    p.z += dz; // the head moved from where ψd's origin was fixed
    Observation {
        t,
        t_switch: 0.0,
        support: Side::Right,
        switches: 0,
        q: plant.state.joints(),
        qd: [0.0; 17],
        free_foot: ContactPhase::Swing,
        psi: psi.then(|| Psi::from_head_pose(&p, &r, scene)),
        psi_captured: t,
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
    assert_eq!(law.terms().expect("terms").head, [0.0; 17]);
    // The first valid ψ fixes ψd's origin; at t = 0.01 the head is 2 cm lower, then no ψ.
    law.torque(&obs(&plant, &scene, 0.009, true, 0.0));
    let fresh = law.torque(&obs(&plant, &scene, 0.01, true, -0.02));
    assert!(fresh.iter().any(|t| t.abs() > 1.0), "{fresh:?}");
    let mut t = 0.011;
    while t < 0.1 {
        let mut o = obs(&plant, &scene, t, false, 0.0);
        o.psi_captured = f64::NAN; // never read when psi is None
        let tau = law.torque(&o);
        let head = law.terms().expect("terms").head;
        if t - 0.01 <= 0.05 {
            assert_eq!(tau, fresh, "held at t = {t}");
        } else {
            assert_eq!(head, [0.0; 17], "dropped at t = {t}");
        }
        t += 0.001;
    }
    let s = law.psi_stats().expect("stats");
    assert_eq!(s.fresh, 2);
    assert_eq!(s.held + s.dropped, s.fallback());
    assert!((49..=51).contains(&s.held), "{s:?}");
    assert!((38..=40).contains(&s.dropped), "{s:?}");
    assert!(s.max_age_s <= 0.05 + 1e-9);
}
