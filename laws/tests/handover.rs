//! The bumpless handover: continuous at the switch, the incoming law's changes pass at once,
//! its offset fades linearly over the ramp, and it follows a support switch during the ramp.

use common::{Side, N_JOINTS};
use laws::Handover;

fn tau(v: f64) -> [f64; N_JOINTS] {
    let mut t = [0.0; N_JOINTS];
    for (k, x) in t.iter_mut().enumerate().skip(1) {
        *x = v * k as f64;
    }
    t
}

#[test]
fn a_handover_starts_from_the_last_torque_and_fades_the_offset_linearly() {
    let mut h = Handover::new(0.1).expect("ramp");
    let out = tau(10.0);
    assert_eq!(
        h.torque(0.999, Side::Right, &out),
        out,
        "no ramp: the law's torque"
    );
    h.begin(1.0);
    assert!(h.active(1.0));
    let incoming = tau(-5.0);
    // At the switch: exactly the torque applied last.
    let first = h.torque(1.0, Side::Right, &incoming);
    for (a, b) in first.iter().zip(&out) {
        assert!((a - b).abs() < 1e-12, "{first:?}");
    }
    // Half way: the offset halved, the incoming law's own change (+1 N·m) passed at once.
    let moved = tau(-5.0).map(|x| x + 1.0);
    let half = h.torque(1.05, Side::Right, &moved);
    for k in 1..N_JOINTS {
        let want = moved[k] + 0.5 * (out[k] - incoming[k]);
        assert!(
            (half[k] - want).abs() < 1e-9,
            "joint {k}: {} vs {want}",
            half[k]
        );
    }
    // After the ramp: the incoming law alone.
    assert_eq!(h.torque(1.1, Side::Right, &moved), moved);
    assert!(!h.active(1.1));
}

#[test]
fn the_offset_follows_a_support_switch_during_the_ramp() {
    let mut h = Handover::new(0.2).expect("ramp");
    let mut out = [0.0; N_JOINTS];
    out[1] = 40.0; // support ankle
    out[6] = -30.0; // free ankle
    h.torque(0.0, Side::Right, &out);
    h.begin(0.001);
    let zero = [0.0; N_JOINTS];
    h.torque(0.001, Side::Right, &zero);
    // The legs swap roles: the old support ankle (40) is now the free ankle, sign flipped.
    let t = h.torque(0.101, Side::Left, &zero);
    assert!((t[6] - (-20.0)).abs() < 1e-9, "{t:?}");
    assert!((t[1] - 15.0).abs() < 1e-9, "{t:?}");
}

#[test]
fn a_zero_ramp_switches_at_once_and_a_bad_ramp_is_refused() {
    let mut h = Handover::new(0.0).expect("ramp");
    h.torque(0.0, Side::Right, &tau(3.0));
    h.begin(0.001);
    assert_eq!(h.torque(0.001, Side::Right, &tau(1.0)), tau(1.0));
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let e = Handover::new(bad).expect_err("refused");
        assert_eq!(e.key, "handover.ramp");
    }
}
