//! The gait of the `walk` preset: 100 steps at D = 25 and D = 50 without falling (counted by the plant's
//! support switches, each new support foot landing ahead), each added term can be switched
//! off, and the printed `paper` configuration is the law as printed.

use biped::{RunConfig, Runner};

fn walk(d: f64) -> biped::Outcome {
    let mut cfg = RunConfig::load("walk").expect("walk preset");
    cfg.controller.vla.d = d;
    cfg.run.steps = 100;
    Runner::new(&cfg)
        .expect("runner")
        .run(None, |_, _| {})
        .expect("run")
}

fn check_100_steps(d: f64) {
    let o = walk(d);
    println!(
        "D = {d}: {} steps in {:.1} s ({:.0}x real time), mean step {:.3} m",
        o.steps,
        o.sim_time,
        o.sim_time / o.wall_time,
        o.step_lengths.iter().sum::<f64>() / o.step_lengths.len().max(1) as f64
    );
    assert!(
        o.fall.is_none() && o.error.is_none(),
        "D = {d}: {:?} {:?}",
        o.fall,
        o.error
    );
    assert_eq!(o.steps, 100, "D = {d}: {} steps", o.steps);
    // Consecutive: every support switch landed ahead of the previous support foot.
    assert_eq!(o.switches, 100, "D = {d}: a switch did not land ahead");
    assert!(o.step_lengths.iter().all(|l| *l > 0.0));
    // Two different feet alternate: switch times strictly increase.
    assert!(o.switch_times.windows(2).all(|w| w[1] > w[0]));
}

#[test]
fn walks_100_steps_at_d25() {
    check_100_steps(25.0);
}

#[test]
fn walks_100_steps_at_d50() {
    check_100_steps(50.0);
}

#[test]
fn the_paper_preset_is_the_printed_law() {
    let paper = RunConfig::load("paper").expect("paper preset");
    // Every gait term is off in `paper`: its controller section equals the defaults of the
    // printed law apart from the keys the file sets.
    let g = &paper.controller.vla.gait;
    assert!(!g.any(), "a gait term is on in `paper`: {g:?}");
    assert_eq!(*g, laws::GaitConfig::default());
    assert_eq!(
        paper.controller.vla.desired_head.mode,
        laws::vla::HeadMode::Time
    );
    // ...and it still falls after a few steps, as README reports (the test can fail).
    let o = Runner::new(&paper)
        .expect("runner")
        .run(None, |_, _| {})
        .expect("run");
    assert!(
        o.fall.is_some(),
        "the printed law walked: {} steps",
        o.steps
    );
    assert!(o.steps <= 3, "the printed law took {} steps", o.steps);
}

#[test]
fn each_gait_term_can_be_switched_off_in_the_config() {
    // The walk has every gait section, the arms' included.
    let text = include_str!("../../configs/walk.toml");
    let base = RunConfig::from_toml(text, "walk.toml").expect("config");
    let g = &base.controller.vla.gait;
    assert!(g.posture.on && g.swing.on && g.stance.on && g.arms.on);
    assert!(g.head_force_limit > 0.0 && g.support_ankle_limit > 0.0);
    for section in [
        "[controller.vla.gait.posture]",
        "[controller.vla.gait.swing]",
        "[controller.vla.gait.stance]",
        "[controller.vla.gait.arms]",
    ] {
        let edited = text.replace(
            &format!("{section}\non = true"),
            &format!("{section}\non = false"),
        );
        assert_ne!(edited, text, "{section} not found in walk.toml");
        let cfg = RunConfig::from_toml(&edited, "edited walk.toml").expect("config");
        let mut law = Runner::new(&cfg).expect("runner");
        // 0.5 s with the term off: its joints get no gait torque from it.
        let joints: &[usize] = match section {
            "[controller.vla.gait.swing]" => &[5, 6, 7],
            "[controller.vla.gait.stance]" => &[3],
            "[controller.vla.gait.arms]" => &[11, 14],
            _ => &[9, 10, 17],
        };
        for k in 0..500 {
            let obs = biped::observe(&law.plant, &cfg.scene, k);
            let tau = law.host.torque_for(&obs).expect("torque");
            let t = law.host.law().telemetry().terms.expect("terms");
            for j in joints {
                assert_eq!(t.gait[j - 1], 0.0, "{section} off, joint {j}");
            }
            law.plant.step(&tau).expect("step");
        }
    }
    // The caps: 0 switches them off. A ψ 6 m off forward and 1 m up (blended 30 % by the ψ gate) asks for a head force of thousands of N:
    // capped, τh shrinks and the support ankle stays within its limit; uncapped, neither.
    let edited = text
        .replace("head_force_limit = 1500.0", "head_force_limit = 0.0")
        .replace("support_ankle_limit = 82.96", "support_ankle_limit = 0.0");
    assert_ne!(edited, text, "the caps' lines not found in walk.toml");
    let uncapped = RunConfig::from_toml(&edited, "edited walk.toml").expect("config");
    let answer = |cfg: &RunConfig| {
        let mut r = Runner::new(cfg).expect("runner");
        // The first ψ sets ψd (the initial head position); the next one is displaced.
        let first = biped::observe(&r.plant, &cfg.scene, 0);
        let tau = r.host.torque_for(&first).expect("torque");
        r.plant.step(&tau).expect("step");
        let mut obs = biped::observe(&r.plant, &cfg.scene, 1);
        let psi = obs.psi.as_mut().expect("ψ");
        psi.position[0] += 6.0;
        psi.position[2] += 1.0;
        let tau = r.host.torque_for(&obs).expect("torque");
        let head = r.host.law().telemetry().terms.expect("terms").head;
        (tau, head.iter().map(|v| v * v).sum::<f64>().sqrt())
    };
    let (tau_on, head_on) = answer(&base);
    let (tau_off, head_off) = answer(&uncapped);
    let ankle = base.controller.vla.gait.support_ankle_limit;
    assert!(
        tau_on[1].abs() <= ankle + 1e-9,
        "capped ankle {}",
        tau_on[1]
    );
    assert!(tau_off[1].abs() > ankle, "uncapped ankle {}", tau_off[1]);
    assert!(
        head_off > 1.5 * head_on,
        "uncapped τh {head_off} against capped {head_on}"
    );
}

#[test]
fn without_the_gait_terms_the_walk_config_does_not_walk() {
    // The terms are what makes it walk (the test can fail): all off, it falls early.
    let mut cfg = RunConfig::load("walk").expect("walk preset");
    cfg.controller.vla.gait = laws::GaitConfig::default();
    cfg.run.steps = 100;
    let o = Runner::new(&cfg)
        .expect("runner")
        .run(None, |_, _| {})
        .expect("run");
    assert!(
        o.fall.is_some() && o.steps < 10,
        "{} steps, {:?}",
        o.steps,
        o.fall
    );
}
