//! The Section 5 readings: the per-cycle median and the step period of report.json, the body
//! edits of `biped identify` (Table 1's masses and lengths kept), `--set`.

use biped::body::{Body, Param, PARAMS};
use biped::report::{cycles, mean_period, range};
use biped::runner::Series;
use biped::RunConfig;
use common::Side;
use measure::bench::median;

/// A sinusoid of amplitude `a` and period `p` whose mean jumps by `jump` at t = 5 s.
fn series(a: f64, p: f64, jump: f64) -> Series {
    let mut s = Series::default();
    let w = 2.0 * std::f64::consts::PI / p;
    for k in 0..10_000 {
        let t = k as f64 * 1e-3;
        let off = if t >= 5.0 { jump } else { 0.0 };
        s.t.push(t);
        s.q.push(a * (w * t).sin() + off);
        s.qd.push(a * w * (w * t).cos());
    }
    s
}

#[test]
fn per_cycle_ranges_ignore_a_drift_of_the_mean_that_peak_to_peak_sees() {
    // Two-step cycles of 1 s (switches every 0.5 s) from t = 1 s.
    let switches: Vec<f64> = (0..20).map(|k| 0.5 * k as f64).collect();
    let s = series(0.25, 1.0, 0.4);
    let r = range(&s, 1.0, &switches).expect("range");
    assert!((r.dq - (0.5 + 0.4)).abs() < 1e-3, "peak-to-peak {}", r.dq);
    let c = r.dq_cycle.expect("cycles");
    assert!((c - 0.5).abs() < 1e-3, "per cycle {c}");
    let w = 2.0 * std::f64::consts::PI;
    assert!((r.dqd_cycle.expect("rate") - 0.5 * w).abs() < 1e-2);
    // Switches at 1.0, 1.5, ..., 9.5: 18 of them, 8 whole two-step cycles.
    assert_eq!(r.cycles, 8);
    assert_eq!(cycles(&switches, 1.0)[0], (1.0, 2.0));
    assert!((mean_period(&switches, 1.0).expect("period") - 0.5).abs() < 1e-12);
    assert_eq!(median([3.0, 1.0, 2.0]), 2.0);
    assert_eq!(median([4.0, 1.0, 2.0, 3.0]), 2.5);
    assert!(median([]).is_nan());
}

fn totals(h: &model::Humanoid) -> (f64, Vec<f64>) {
    let m = h.fixed(Side::Right);
    let mass = m.links.iter().map(|l| l.mass).sum();
    let lengths = m
        .joints
        .iter()
        .map(|j| j.placement_pos.norm())
        .collect::<Vec<_>>();
    (mass, lengths)
}

#[test]
fn body_edits_keep_table_1_masses_and_lengths_and_change_what_they_name() {
    let shipped = model::Humanoid::default_model().expect("model");
    let (m0, l0) = totals(&shipped);
    assert!((m0 - 64.2).abs() < 1e-9);
    for p in PARAMS {
        let (lo, hi, _) = p.range();
        assert!(lo < hi, "{}", p.name());
        for v in [lo, hi] {
            let b = Body { set: vec![(p, v)] };
            let h = b.humanoid().expect("edited model parses");
            let (m, l) = totals(&h);
            assert!((m - m0).abs() < 1e-9, "{} = {v}: mass {m}", p.name());
            assert_eq!(l, l0, "{} = {v}: a joint placement moved", p.name());
        }
    }
    let ub = |h: &model::Humanoid| {
        let m = h.fixed(Side::Right);
        m.links[m.link_index("upper_body").expect("link")].inertia
    };
    let b = Body {
        set: vec![(Param::TrunkYaw, 0.2)],
    };
    let h = b.humanoid().expect("model");
    assert!((ub(&h)[(2, 2)] - 0.2).abs() < 1e-9);
    assert_eq!(ub(&h)[(0, 0)], ub(&shipped)[(0, 0)]);
    // The arms' centres of mass nearer the shoulder: each arm segment's, by the same factor.
    let b = Body {
        set: vec![(Param::ArmCom, 0.9)],
    };
    let h = b.humanoid().expect("model");
    let (m, m0) = (h.fixed(Side::Right), shipped.fixed(Side::Right));
    for name in ["r_upper_arm", "l_lower_arm", "r_hand"] {
        let (i, i0) = (
            m.link_index(name).expect("link"),
            m0.link_index(name).expect("link"),
        );
        assert!(
            (m.links[i].com.z - 0.9 * m0.links[i0].com.z).abs() < 1e-9,
            "{name}"
        );
        assert_eq!(m.links[i].inertia, m0.links[i0].inertia, "{name}");
    }
    // A longer foot: the sole box and the foot's inertia follow, on both feet and rootings.
    let b = Body {
        set: vec![(Param::FootLength, 0.26), (Param::Heel, 0.06)],
    };
    let h = b.humanoid().expect("model");
    for side in [Side::Right, Side::Left] {
        let m = h.fixed(side);
        let foot = &m.links[0];
        let c = &foot.collision[0];
        assert!((c.size.x - 0.26).abs() < 1e-9);
        assert!((c.pos.x - (0.13 - 0.06)).abs() < 1e-9);
        assert!(
            (foot.inertia[(1, 1)] - 1.3 * (0.26f64.powi(2) + 0.07f64.powi(2)) / 12.0).abs() < 1e-9
        );
    }
    assert!(Body {
        set: vec![(Param::Heel, 0.3)]
    }
    .humanoid()
    .is_err());
    assert!(Param::from_name("nose").is_err());
}

#[test]
fn set_changes_a_key_and_names_an_unknown_one() {
    let mut cfg = RunConfig::load("walk").expect("walk");
    cfg.set("controller.vla.gait.swing.hip_kp=123")
        .expect("set");
    assert_eq!(cfg.controller.vla.gait.swing.hip_kp, 123.0);
    cfg.set("controller.vla.kp=[1, 2, 3]").expect("set");
    assert_eq!(cfg.controller.vla.kp, [1.0, 2.0, 3.0]);
    let e = cfg
        .set("controller.vla.gait.swing.hip_kpp=1")
        .expect_err("unknown key");
    assert!(format!("{e:#}").contains("hip_kpp"), "{e:#}");
    assert!(cfg.set("controller.vla.d=\"x\"").is_err());
    assert!(cfg.set("no_equals").is_err());
}

#[test]
fn initial_speed_offsets_alternate_about_the_nominal() {
    let o: Vec<f64> = (0..5)
        .map(|i| biped::experiments::section5::speed_offset(i, 0.02))
        .collect();
    assert_eq!(o, vec![0.0, -0.02, 0.02, -0.04, 0.04]);
}

/// A set of one run per step-length list (switches every 0.75 s, steady after the 11th).
fn set_of(d: f64, runs: &[Vec<f64>]) -> biped::experiments::section5::DSet {
    let cfg = RunConfig::load("walk").expect("walk");
    let walks = runs
        .iter()
        .map(|lengths| {
            let mut o = biped::runner::Outcome::empty();
            o.switch_times = (0..lengths.len()).map(|k| 0.75 * (k + 1) as f64).collect();
            o.step_lengths = lengths.clone();
            o.sim_time = 0.75 * (lengths.len() + 1) as f64;
            let r = biped::report::Report::new("walk", d, &o, 11);
            biped::experiments::section5::Walk::new(&cfg, r, &o)
        })
        .collect();
    biped::experiments::section5::DSet::new(d, walks)
}

#[test]
fn the_step_length_difference_has_welchs_95_percent_interval() {
    use biped::experiments::section5::StepLengthDiff;
    // Ten runs per D, each run's steps all the same length: the samples are the runs' means.
    let a: Vec<Vec<f64>> = (0..10).map(|i| vec![0.210 + 1e-4 * i as f64; 40]).collect();
    let b: Vec<Vec<f64>> = (0..10).map(|i| vec![0.209 + 1e-4 * i as f64; 40]).collect();
    let diff = StepLengthDiff::new(&set_of(25.0, &a), &set_of(50.0, &b));
    assert_eq!(diff.samples_are, "runs");
    assert_eq!(diff.samples[0].len(), 10);
    assert!((diff.diff - 1e-3).abs() < 1e-12, "{}", diff.diff);
    // Equal variances and counts: Welch's df is 18, t(0.975, 18) = 2.100922.
    let var: f64 = (0..10)
        .map(|i| (1e-4 * (i as f64 - 4.5)).powi(2))
        .sum::<f64>()
        / 9.0;
    let half = 2.100922 * (2.0 * var / 10.0).sqrt();
    assert!(
        (diff.ci95.0 - (1e-3 - half)).abs() < 1e-8,
        "{:?}",
        diff.ci95
    );
    assert!(
        (diff.ci95.1 - (1e-3 + half)).abs() < 1e-8,
        "{:?}",
        diff.ci95
    );
    assert!(diff.longer_at_25(), "{}", diff.line());
    // The same runs at both D: the interval holds 0, and the line says so.
    let same = StepLengthDiff::new(&set_of(25.0, &a), &set_of(50.0, &a));
    assert!(!same.longer_at_25());
    assert!(same.ci95.0 < 0.0 && same.ci95.1 > 0.0, "{:?}", same.ci95);
    assert!(
        same.line().contains("no difference beyond the noise"),
        "{}",
        same.line()
    );
}

#[test]
fn with_one_run_per_d_the_samples_are_batches_of_its_steady_steps() {
    use biped::experiments::section5::{StepLengthDiff, BATCH_STEPS};
    // 100 switches, the steady phase from the one after the 11th (index 11, at 9 s): 89
    // switches, 8 whole batches of 10 (the last 9 left out), of alternating long and short steps.
    let steps = |base: f64| -> Vec<f64> {
        (0..100)
            .map(|k| base + if k % 2 == 0 { 1e-3 } else { -1e-3 })
            .collect()
    };
    let diff = StepLengthDiff::new(&set_of(25.0, &[steps(0.21)]), &set_of(50.0, &[steps(0.2)]));
    assert_eq!(diff.samples_are, format!("batches of {BATCH_STEPS} steps"));
    assert_eq!(diff.samples[0].len(), 8);
    for s in &diff.samples[0] {
        assert!((s - 0.21).abs() < 1e-12, "{s}");
    }
    assert!((diff.diff - 0.01).abs() < 1e-12);
    // No spread between batches (but rounding): the interval is the difference itself.
    assert!((diff.ci95.0 - 0.01).abs() < 1e-12 && (diff.ci95.1 - 0.01).abs() < 1e-12);
    assert!(diff.longer_at_25());
}
