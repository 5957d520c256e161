//! The VLA law on its own clock: a law started at t0 with the robot where another started at 0
//! computes the same torques (t, t2 and the switch count read from its own start), and the
//! restart ramp acts only on a law started after t = 0.

use common::{Scene, N_JOINTS};
use laws::{ControlLaw, Observation, Psi, Vla, VlaConfig};
use model::Humanoid;
use sim::{Plant, PlantConfig};

/// A second of observations of the plant driven by a law started at t = 0.
fn observations(cfg: &VlaConfig) -> Vec<Observation> {
    let humanoid = Humanoid::default_model().expect("model");
    let mut plant = Plant::new(humanoid.clone(), PlantConfig::default()).expect("plant");
    let scene = Scene::default();
    let mut law = Vla::new(humanoid, cfg.clone(), &scene).expect("law");
    let mut out = Vec::new();
    for k in 0..1000 {
        let (p, r) = plant.head_pose();
        let s = &plant.state;
        let o = Observation {
            t: k as f64 * 0.001,
            t_switch: s.t_switch,
            support: s.support,
            switches: s.switches,
            q: s.joints(),
            qd: s.joint_rates(),
            free_foot: s.free_contact().phase,
            support_foot: s.support_contact().phase,
            psi: Some(Psi::from_head_pose(&p, &r, &scene)),
            psi_captured: k as f64 * 0.001,
        };
        plant.step(&law.torque(&o)).expect("step");
        out.push(o);
    }
    out
}

fn torques(cfg: &VlaConfig, obs: &[Observation]) -> Vec<[f64; N_JOINTS]> {
    let humanoid = Humanoid::default_model().expect("model");
    let mut law = Vla::new(humanoid, cfg.clone(), &Scene::default()).expect("law");
    obs.iter().map(|o| law.torque(o)).collect()
}

/// The same observations as seen by a law started at `t0` with `s0` switches before it, the
/// last of them at `t0 − 2` s.
fn shifted(obs: &[Observation], t0: f64, s0: u32) -> Vec<Observation> {
    obs.iter()
        .map(|o| Observation {
            t: o.t + t0,
            t_switch: if o.switches == 0 {
                t0 - 2.0
            } else {
                o.t_switch + t0
            },
            switches: o.switches + s0,
            psi_captured: o.psi_captured + t0,
            ..*o
        })
        .collect()
}

#[test]
fn a_law_started_later_walks_as_if_its_walk_started_then() {
    let cfg = VlaConfig {
        desired_head: laws::vla::DesiredHead {
            speed: 0.3,
            start: 0.5,
            ..Default::default()
        },
        ..VlaConfig::default()
    };
    let obs = observations(&cfg);
    let from_zero = torques(&cfg, &obs);
    let later = torques(&cfg, &shifted(&obs, 7.25, 5));
    let mut worst = 0.0f64;
    for (a, b) in from_zero.iter().zip(&later) {
        for (x, y) in a.iter().zip(b) {
            worst = worst.max((x - y).abs());
        }
    }
    // Not bit for bit (t + t0 − t0 rounds), but the same law: within 1e-6 N·m.
    assert!(worst < 1e-6, "largest difference {worst} N·m");
    // The law does read time: one whose first observation is at t = 0 takes the shifted ones
    // 7.25 s into its walk, and its torques differ by far more.
    let mut mixed = shifted(&obs, 7.25, 5);
    mixed[0] = obs[0];
    let absolute = later
        .iter()
        .zip(&torques(&cfg, &mixed))
        .skip(1)
        .map(|(a, b)| {
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    assert!(absolute > 1.0, "{absolute}");
}

#[test]
fn the_restart_ramp_leaves_a_law_started_at_zero_alone_and_fades_tau_w_in_after() {
    let plain = VlaConfig::default();
    let ramped = VlaConfig {
        restart_ramp: 1.0,
        ..VlaConfig::default()
    };
    let obs = observations(&plain);
    assert_eq!(
        torques(&plain, &obs),
        torques(&ramped, &obs),
        "bit for bit from t = 0"
    );
    // Started at t0 = 4 s: at its own t = 0.3 s, τw8 is 0.3 of the unramped law's.
    let later = shifted(&obs, 4.0, 0);
    let humanoid = Humanoid::default_model().expect("model");
    let waist = |cfg: &VlaConfig| {
        let mut law = Vla::new(humanoid.clone(), cfg.clone(), &Scene::default()).expect("law");
        let mut w = 0.0;
        for o in &later[..=300] {
            law.torque(o);
            w = law.telemetry().terms.expect("terms").waist[7];
        }
        w
    };
    let (a, b) = (waist(&plain), waist(&ramped));
    assert!(a.abs() > 1.0, "{a}");
    assert!((b / a - 0.3).abs() < 1e-9, "{b} / {a}");
}
