//! ψ carried forward by the joint angles (`controller.vla.psi_predict`): with true ψ at 20 Hz
//! (up to 50 ms old, the head moving ~0.25 m/s), the ψ the controller uses stays near the true
//! one within each support phase; across a switch it is used as captured (not bridged, by
//! design: see `controller/src/psi_gate.rs`). Used as captured throughout it lags by
//! centimetres.

use biped::{RunConfig, Runner};

fn used_error(predict: bool) -> (biped::Outcome, vision::PsiErrorStats) {
    let mut cfg = RunConfig::load("walk").expect("walk preset");
    cfg.controller.vla.d = 25.0;
    cfg.controller.vla.psi_predict = predict;
    cfg.run.max_time = 8.0;
    cfg.camera.rate_hz = 20.0;
    let o = Runner::new(&cfg)
        .expect("runner")
        .run(None, |_, _| {})
        .expect("run");
    let e = o
        .psi_used_errors
        .clone()
        .expect("used-ψ errors at a frame rate");
    (o, e)
}

#[test]
fn true_psi_at_20_hz_carried_forward_lags_a_tenth_of_psi_used_as_captured() {
    let (o, e) = used_error(true);
    let u = o.psi_use.expect("ψ statistics");
    println!(
        "carried forward: {} switches, {} periods predicted, {} not; {}",
        o.switches,
        u.predicted,
        u.unpredicted,
        e.error_line()
    );
    let (lagging, l) = used_error(false);
    println!(
        "as captured: {} switches; {}",
        lagging.switches,
        l.error_line()
    );
    assert!(o.switches >= 8, "only {} switches: no test", o.switches);
    // The periods not bridged: after a switch, until the next frame.
    assert!(u.unpredicted > 0 && u.unpredicted < u.periods / 10, "{u:?}");
    assert!(u.predicted > u.periods * 8 / 10, "{u:?}");
    assert!(
        e.position_mean_mm < 0.1 * l.position_mean_mm
            && e.position_p95_mm < 0.1 * l.position_p95_mm,
        "carried forward {} vs as captured {}",
        e.error_line(),
        l.error_line()
    );
    assert_eq!(lagging.psi_use.expect("stats").predicted, 0);
}
