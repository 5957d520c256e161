//! The gait terms: off by default (the printed law), each switchable on its own, acting only
//! on its own joints, and the τh cap limiting the head force.

use common::{ContactPhase, Scene, Side, N_JOINTS};
use laws::gait::GaitConfig;
use laws::{ControlLaw, Observation, Psi, Vla, VlaConfig};
use model::Humanoid;
use sim::{Plant, PlantConfig};

/// An observation of a standing robot leaning a little, with the free foot in the air and
/// the head displaced from where ψd wants it (t > 1.5 s, so the feed-forward branch runs).
fn obs(humanoid: &Humanoid, scene: &Scene) -> Observation {
    let mut cfg = PlantConfig::default();
    cfg.initial_q[0] = 0.05; // support foot on its heel a little (q1 > 0)
    cfg.initial_q[4] = 0.3; // free hip forward
    cfg.initial_q[7] = 0.2; // trunk twisted
    cfg.initial_q[8] = 0.05; // trunk bent sideways
    cfg.initial_q[9] = -0.1; // trunk bent forward
    let plant = Plant::new(humanoid.clone(), cfg).expect("plant");
    let (p, r) = plant.head_pose();
    let mut qd = [0.0; N_JOINTS];
    qd[3] = 0.4;
    qd[10] = 1.5; // right shoulder swinging forward
    qd[13] = -1.0; // left shoulder backward
    Observation {
        t: 2.0,
        t_switch: 1.8,
        support: Side::Right,
        switches: 3,
        q: plant.state.joints(),
        qd,
        free_foot: ContactPhase::Swing,
        support_foot: ContactPhase::Flat,
        psi: Some(Psi::from_head_pose(&p, &r, scene)),
        psi_captured: 2.0,
    }
}

fn gait_torque(cfg: VlaConfig) -> ([f64; N_JOINTS], [f64; N_JOINTS], laws::Terms) {
    let humanoid = Humanoid::default_model().expect("model");
    let scene = Scene::default();
    let o = obs(&humanoid, &scene);
    let mut law = Vla::new(humanoid.clone(), cfg, &scene).expect("law");
    // A first call (the law's start: its t = 0) fixes ψd's origin; move the head target by
    // making time pass.
    let _ = law.torque(&Observation {
        t: 0.0,
        t_switch: 0.0,
        psi_captured: 0.0,
        ..o
    });
    let mut o2 = o;
    o2.t = 3.0;
    let tau = law.torque(&o2);
    let t = law.telemetry().terms.expect("terms");
    (tau, t.gait, t)
}

fn nonzero(v: &[f64; N_JOINTS]) -> Vec<usize> {
    (0..N_JOINTS)
        .filter(|&k| v[k].abs() > 1e-9)
        .map(|k| k + 1)
        .collect()
}

fn printed() -> VlaConfig {
    VlaConfig {
        desired_head: laws::vla::DesiredHead {
            speed: 0.3,
            ..Default::default()
        },
        ..Default::default()
    }
}

#[test]
fn gait_terms_are_off_by_default_and_the_sum_is_the_printed_law() {
    assert!(!GaitConfig::default().any());
    let (tau, g, t) = gait_torque(printed());
    assert!(g.iter().all(|x| *x == 0.0), "τg = {g:?}");
    for (k, tk) in tau.iter().enumerate().skip(1) {
        let sum = t.head[k] + t.feedforward[k] + t.waist[k];
        assert_eq!(*tk, sum, "joint {}", k + 1);
    }
    assert!(t.head.iter().any(|x| x.abs() > 1.0), "τh should act here");
}

#[test]
fn each_term_acts_on_its_own_joints_only() {
    let mut c = printed();
    c.gait.posture.on = true;
    c.gait.posture.twist_center_kp = 30.0;
    let (_, g, _) = gait_torque(c);
    assert_eq!(nonzero(&g), vec![4, 8, 9, 10, 17], "posture: {g:?}");

    let mut c = printed();
    c.gait.swing.on = true;
    let (_, g, _) = gait_torque(c);
    assert_eq!(nonzero(&g), vec![5, 6, 7], "swing: {g:?}");

    let mut c = printed();
    c.gait.stance.on = true;
    c.gait.stance.foot_kp = 300.0;
    let (_, g, _) = gait_torque(c);
    assert_eq!(nonzero(&g), vec![2, 3], "stance: {g:?}");
    let mut c = printed();
    c.gait.stance.on = true;
    let (_, g, _) = gait_torque(c);
    assert_eq!(nonzero(&g), vec![3], "stance without the foot term: {g:?}");

    let mut c = printed();
    c.gait.arms.on = true;
    let (_, g, _) = gait_torque(c.clone());
    assert_eq!(
        nonzero(&g),
        Vec::<usize>::new(),
        "arms without damping: {g:?}"
    );
    c.gait.arms.shoulder_kd = 0.3;
    let (_, g, _) = gait_torque(c);
    assert_eq!(nonzero(&g), vec![11, 14], "arms: {g:?}");
}

#[test]
fn the_shoulder_damping_is_minus_kd_times_the_shoulder_rate() {
    let mut c = printed();
    c.gait.arms.on = true;
    c.gait.arms.shoulder_kd = 0.3;
    let (_, g, _) = gait_torque(c.clone());
    assert!((g[10] - (-0.3 * 1.5)).abs() < 1e-12, "τg11 {}", g[10]);
    assert!((g[13] - (-0.3 * -1.0)).abs() < 1e-12, "τg14 {}", g[13]);
    // A negative damping would drive the arms: refused.
    c.gait.arms.shoulder_kd = -0.1;
    let e = c.validate().expect_err("negative damping accepted");
    assert_eq!(e.key, "controller.vla.gait.arms.shoulder_kd");
}

#[test]
fn the_head_force_cap_limits_tau_h() {
    let mut c = printed();
    c.desired_head.speed = 2.0; // the head far behind ψd: a large force
    let (_, _, free) = gait_torque(c.clone());
    c.gait.head_force_limit = 50.0;
    let (_, _, capped) = gait_torque(c);
    let norm = |v: &[f64; N_JOINTS]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!(norm(&free.head) > 0.0);
    assert!(
        norm(&capped.head) < norm(&free.head) * 0.5,
        "{} vs {}",
        norm(&capped.head),
        norm(&free.head)
    );
}

#[test]
fn the_support_ankle_cap_is_booked_to_the_gait_term() {
    let mut c = printed();
    c.desired_head.speed = 2.0;
    c.gait.support_ankle_limit = 5.0;
    let (tau, g, t) = gait_torque(c);
    assert!(tau[1].abs() <= 5.0 + 1e-12, "τ2 = {}", tau[1]);
    let sum = t.head[1] + t.feedforward[1] + t.waist[1] + g[1];
    assert!((tau[1] - sum).abs() < 1e-9);
}

#[test]
fn a_non_finite_gait_gain_is_a_config_error() {
    let mut c = printed();
    c.gait.swing.cd = f64::NAN;
    let e = c.validate().expect_err("NaN accepted");
    assert_eq!(e.key, "controller.vla.gait.swing.cd");
    let mut c = printed();
    c.gait.head_force_limit = -1.0;
    assert!(c.validate().is_err());
}

#[test]
fn the_twist_impedance_is_a_pd_of_q8_and_double_support_holds_the_swing() {
    // Twist impedance alone (twist centring off): τg8 = −kp q8 − kd q̇8 (q8 = 0.2, q̇8 = 0).
    let mut c = printed();
    c.gait.posture.on = true;
    let (_, base, _) = gait_torque(c.clone());
    c.gait.posture.twist_kp = 100.0;
    c.gait.posture.twist_kd = 5.0;
    let (_, g, _) = gait_torque(c);
    assert!(
        (g[7] - base[7] - (-100.0 * 0.2)).abs() < 1e-9,
        "τg8 {}",
        g[7]
    );
    // Double support: 1.2 s after the switch (the observation's t − t2) the free leg still
    // swings with 0.5 s of double support, not with 1.5 s: then no thigh target (joint 5).
    let mut c = printed();
    c.gait.swing.on = true;
    c.gait.swing.double_support = 0.5;
    let (_, g, _) = gait_torque(c.clone());
    assert!(g[4].abs() > 1e-9, "swinging: τg5 {}", g[4]);
    c.gait.swing.double_support = 1.5;
    let (_, g, _) = gait_torque(c);
    assert_eq!(g[4], 0.0, "double support: no thigh target");
    assert!(g[5].abs() > 1e-9, "double support: the knee is held");
}
