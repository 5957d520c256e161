//! The balance law's contract: it reads no ψ, it refuses bad gains by name, it answers a
//! broken sensor with no torque, and τ1 = 0.

use common::{ContactPhase, Scene, N_JOINTS};
use laws::{Balance, BalanceConfig, ControlLaw, Observation, Psi};
use model::Humanoid;
use sim::{Plant, PlantConfig};

fn observation(plant: &Plant, free_foot: ContactPhase) -> Observation {
    let mut qd = plant.state.joint_rates();
    qd[2] = 0.3; // the support knee moving
    Observation {
        t: 1.0,
        t_switch: 0.4,
        support: plant.state.support,
        switches: 2,
        q: plant.state.joints(),
        qd,
        free_foot,
        support_foot: ContactPhase::Flat,
        psi: None,
        psi_captured: f64::NAN,
    }
}

#[test]
fn the_torque_does_not_depend_on_psi() {
    let humanoid = Humanoid::default_model().expect("model");
    let plant = Plant::new(humanoid.clone(), PlantConfig::default()).expect("plant");
    let (p, r) = plant.head_pose();
    for phase in [ContactPhase::Flat, ContactPhase::Swing, ContactPhase::Toe] {
        let blind = observation(&plant, phase);
        let seeing = Observation {
            psi: Some(Psi::from_head_pose(&p, &r, &Scene::default())),
            psi_captured: 1.0,
            ..blind
        };
        let a = Balance::with_defaults(humanoid.clone()).torque(&blind);
        let b = Balance::with_defaults(humanoid.clone()).torque(&seeing);
        assert_eq!(a, b, "{phase:?}");
        assert_eq!(a[0], 0.0, "τ1 = 0");
        assert!(a.iter().all(|t| t.is_finite()));
        assert!(a.iter().any(|t| t.abs() > 1.0), "{a:?}");
    }
}

#[test]
fn a_broken_sensor_gets_no_torque() {
    let humanoid = Humanoid::default_model().expect("model");
    let plant = Plant::new(humanoid.clone(), PlantConfig::default()).expect("plant");
    let mut o = observation(&plant, ContactPhase::Flat);
    o.q[3] = f64::NAN;
    assert_eq!(Balance::with_defaults(humanoid).torque(&o), [0.0; N_JOINTS]);
}

#[test]
fn bad_gains_are_refused_by_name() {
    let humanoid = Humanoid::default_model().expect("model");
    for (cfg, key) in [
        (
            BalanceConfig {
                com_kp: -1.0,
                ..BalanceConfig::default()
            },
            "balance.com_kp",
        ),
        (
            BalanceConfig {
                stand_knee: 3.0,
                ..BalanceConfig::default()
            },
            "balance.stand_knee",
        ),
        (
            BalanceConfig {
                min_share: 0.7,
                ..BalanceConfig::default()
            },
            "balance.min_share",
        ),
        (
            BalanceConfig {
                land_window: 0.0,
                ..BalanceConfig::default()
            },
            "balance.land_window",
        ),
        (
            BalanceConfig {
                slew_rate: f64::NAN,
                ..BalanceConfig::default()
            },
            "balance.slew_rate",
        ),
    ] {
        let e = Balance::new(humanoid.clone(), cfg).expect_err("refused");
        assert_eq!(e.key, key);
    }
    assert!(Balance::new(humanoid, BalanceConfig::default()).is_ok());
}
