//! The plant's hop timings in real time count every answered period: a real-time plant and
//! the node runtime's example controller (`ipc/examples/controller_loop.rs`, the program the
//! `ipc::node` documentation shows) run a short walk-config run, and `timing_plant.json`'s
//! `round_trip` and `torque_to_plant` hold one sample per period the controller's answer
//! reached the plant by its deadline (before, real time recorded them only for the run's
//! first answer: one sample in a 30 s run). The example also proves it fills the contract:
//! the plant accepts all its commands (none rejected, none of another run) and it leaves at
//! the run's end, saying goodbye. Stopped by PID, own domain, nothing left in shared memory.

use std::time::Duration;

use biped_tests::peer;
use biped_tests::{
    assert_no_leftovers, config_with, domain, example, read_json, test_dir, u64_of, Proc,
};

/// Simulated (= wall) seconds of the run.
const RUN_S: f64 = 2.0;

#[test]
fn round_trip_and_torque_to_plant_count_every_answered_real_time_period() {
    let dir = test_dir("realtime-hops");
    let cfg = config_with(&dir, RUN_S, |c| {
        c.run.steps = 1_000_000;
        c.plant.initial_speed = 0.0; // standing: the example holds the first posture
    });
    let dom = domain("rt-hops");
    let out = dir.to_string_lossy().into_owned();
    let mut ctl = Proc::start(
        "controller_loop",
        &example("controller_loop"),
        &[&dom],
        &dir,
    );
    let mut plant = peer(
        "plant",
        &cfg,
        &dom,
        &dir,
        &["--mode", "realtime", "--out", &out, "--no-log"],
    );
    let st = plant
        .wait_timeout(Duration::from_secs(60))
        .expect("the plant should end its run");
    assert!(st.success(), "plant: {}", plant.stderr());
    let st = ctl
        .wait_timeout(Duration::from_secs(10))
        .expect("the example should leave at the run's last state");
    assert!(st.success(), "controller_loop: {}", ctl.stderr());

    let answered: u64 = ctl
        .stderr()
        .lines()
        .find_map(|l| {
            l.strip_prefix("controller_loop: answered ")?
                .strip_suffix(" states")?
                .parse()
                .ok()
        })
        .unwrap_or_else(|| panic!("no count in the example's stderr:\n{}", ctl.stderr()));
    let s = read_json(&dir.join("summary.json"));
    let periods = u64_of(&s, "periods");
    let fallback = u64_of(&s, "fallback_periods");
    assert_eq!(u64_of(&s, "rejected_torques"), 0, "{s}");
    assert_eq!(u64_of(&s, "foreign_torques"), 0, "{s}");
    assert!(
        periods as f64 >= 0.9 * RUN_S / 1e-3,
        "a {RUN_S} s run of 1 ms periods had {periods}: {s}"
    );
    // The plant drives a period itself only when no answer came for that long.
    assert!(
        fallback * 20 <= periods,
        "{fallback} of {periods} periods in fallback"
    );

    let t = read_json(&dir.join("timing_plant.json"));
    let count = |name: &str| {
        t[name]["count"]
            .as_u64()
            .unwrap_or_else(|| panic!("no {name} in timing_plant.json: {t}"))
    };
    let round_trip = count("round_trip");
    // Every answered period counts once, and no more than were answered or run.
    assert!(
        round_trip <= answered.min(periods),
        "round_trip counts {round_trip}, the example answered {answered} of {periods} periods"
    );
    let driven = periods - fallback;
    assert!(
        round_trip as f64 >= 0.9 * driven as f64,
        "round_trip counts {round_trip} of {driven} periods driven by the controller \
         ({answered} answers sent)"
    );
    assert_eq!(count("torque_to_plant"), round_trip);
    assert_eq!(count("state_to_controller"), round_trip);
    assert_no_leftovers(&dom);
}
