//! ψ carried forward by the joint angles across support switches and heel/toe pivots: with
//! true ψ at 20 Hz (up to 50 ms old, the head moving ~0.5 m/s), the ψ the controller uses
//! stays within a millimetre of the true one through every switch (95 % of the periods);
//! used as captured it lags by centimetres.

use biped::{RunConfig, Runner};

fn used_error(predict: bool) -> (biped::Outcome, vision::PsiErrorStats) {
    let mut cfg = RunConfig::load("walk").expect("walk preset");
    cfg.controller.d = 25.0;
    cfg.controller.psi_predict = predict;
    cfg.run.max_time = 6.0;
    cfg.vision.rate_hz = 20.0;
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
fn true_psi_at_20_hz_carried_forward_stays_on_the_truth_through_support_switches() {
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
    // Not bridged: the few periods after both feet were off the floor or sliding (the
    // joint angles do not say where the head went), until the next frame.
    assert!(u.unpredicted < u.periods / 20, "{u:?}");
    assert!(u.predicted > u.periods * 9 / 10, "{u:?}");
    assert!(
        e.position_mean_mm < 1.0 && e.position_p95_mm < 1.0,
        "carried forward: {}",
        e.error_line()
    );
    assert!(
        l.position_mean_mm > 20.0 * e.position_mean_mm.max(0.1),
        "as captured should lag: {} vs {}",
        l.error_line(),
        e.error_line()
    );
}
