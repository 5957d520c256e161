//! The smallest Rust controller, `examples/rust-controller/` (a crate of its own on the
//! controller host), against a real plant in lockstep: it keeps the robot standing 20 s,
//! every state answered by it (no fallback period: the host filled the contract), and it
//! leaves at the end of the run with nothing left in shared memory.

use std::time::Duration;

use biped_tests::peer;
use biped_tests::{
    assert_no_leftovers, bin, config_with, domain, read_json, test_dir, u64_of, Proc,
};

#[test]
fn the_example_rust_controller_keeps_the_robot_standing_20_s_in_lockstep() {
    let source = std::fs::read_to_string(
        biped_tests::workspace_root().join("examples/rust-controller/src/main.rs"),
    )
    .expect("the example's source");
    let lines = source.lines().count();
    assert!(
        lines <= 40,
        "the example has {lines} lines of Rust, more than 40"
    );

    let dir = test_dir("rust-controller");
    let cfg = config_with(&dir, 20.0, |c| c.run.steps = 1_000_000);
    let dom = domain("rust-controller");
    let out = dir.to_string_lossy().into_owned();
    let mut plant = peer("plant", &cfg, &dom, &dir, &["--mode", "lockstep"]);
    let mut law = Proc::start(
        "rust-controller",
        &bin("rust-controller"),
        &["--config", &cfg, "--domain", &dom, "--once", "--out", &out],
        &dir,
    );
    let st = plant
        .wait_timeout(Duration::from_secs(240))
        .expect("the plant should end its 20 s run");
    assert!(st.success(), "plant: {}", plant.stderr());
    let st = law
        .wait_timeout(Duration::from_secs(10))
        .expect("the example should leave at the end of the run (--once)");
    assert!(st.success(), "rust-controller: {}", law.stderr());
    let s = read_json(&dir.join("summary.json"));
    assert!(s["fall"].is_null(), "the robot fell: {s}");
    assert!(
        s["sim_time_s"].as_f64().unwrap_or(0.0) >= 20.0 - 1e-6,
        "{s}"
    );
    assert_eq!(u64_of(&s, "fallback_periods"), 0, "{s}");
    let c = read_json(&dir.join("summary_controller.json"));
    assert!(u64_of(&c, "answered") >= 20_000, "{c}");
    assert_eq!(u64_of(&c, "bad_states"), 0, "{c}");
    assert_no_leftovers(&dom);
}
