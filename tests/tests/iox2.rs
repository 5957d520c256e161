//! iceoryx2's own CLI on a live run, with no setup: `iox2 service list` shows the run's
//! services, `iox2 node list` its processes, `iox2 service hz` measures the state stream at
//! the control rate, `iox2 service subscribe` receives a state of the contract's size; the run
//! meanwhile keeps its real-time schedule and leaves nothing behind.
//!
//! The CLI (crate `iceoryx2-cli`, the iceoryx2 version of the workspace) is installed into
//! `target/tools` by `scripts/test.sh`.

use std::process::Command;
use std::time::Duration;

use biped_tests::{
    bin, config_with, domain, leftovers, read_json, test_dir, u64_of, workspace_root, Proc,
};

/// `iox2` with its sub-command binaries on PATH.
fn iox2(args: &[&str]) -> String {
    let tools = workspace_root().join("target/tools/bin");
    let exe = tools.join("iox2");
    assert!(
        exe.exists(),
        "{} is missing: `bash scripts/test.sh` installs iceoryx2-cli into target/tools",
        exe.display()
    );
    let path = format!(
        "{}:{}",
        tools.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let out = Command::new(&exe)
        .args(args)
        .env("PATH", path)
        .output()
        .expect("iox2 runs");
    assert!(
        out.status.success(),
        "iox2 {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn the_iox2_cli_lists_measures_and_reads_a_live_real_time_run() {
    let dir = test_dir("iox2");
    let cfg = config_with(&dir, 12.0, |_| {});
    let dom = domain("iox2");
    let out = dir.to_string_lossy().into_owned();
    let _ctl = Proc::start(
        "controller",
        &bin("controller"),
        &["run", "--config", &cfg, "--domain", &dom],
        &dir,
    );
    let mut plant = Proc::start(
        "plant",
        &bin("plant"),
        &[
            "run", "--config", &cfg, "--domain", &dom, "--mode", "realtime", "--out", &out,
        ],
        &dir,
    );
    std::thread::sleep(Duration::from_secs(2));

    let list: serde_json::Value =
        serde_json::from_str(&iox2(&["service", "-f", "JSON", "list"])).expect("list JSON");
    let names: Vec<String> = list
        .as_array()
        .expect("a list")
        .iter()
        .filter_map(|s| s.as_object()?.values().next()?.as_str().map(str::to_owned))
        .collect();
    for service in ["plant/state", "controller/torque", "plant/state/notify"] {
        let want = format!("{dom}/{service}");
        assert!(names.contains(&want), "{want} not in {names:?}");
    }

    let nodes = iox2(&["node", "list"]);
    for role in ["plant", "controller"] {
        let want = format!("{dom}.{role}-");
        assert!(nodes.contains(&want), "no {want}* node in:\n{nodes}");
    }

    // hz prints a JSON object per second; the last one covers the whole window.
    let hz = iox2(&[
        "service",
        "-f",
        "JSON",
        "hz",
        "-t",
        "4",
        &format!("{dom}/plant/state"),
    ]);
    let last = hz
        .rsplit_once("\n{")
        .map(|(_, tail)| format!("{{{tail}"))
        .unwrap_or(hz.clone());
    let stats: serde_json::Value = serde_json::from_str(&last).expect("hz JSON");
    let rate = stats["rate_hz"].as_f64().expect("rate_hz");
    assert!(
        (800.0..=1200.0).contains(&rate),
        "the state stream should run at the control rate, 1 kHz: {rate} Hz"
    );

    let sub = iox2(&[
        "service",
        "subscribe",
        "-m",
        "1",
        "-t",
        "3000",
        &format!("{dom}/plant/state"),
    ]);
    let size = std::mem::size_of::<common::msg::PlantState>();
    assert!(
        sub.contains(&format!("payload_len: {size}")),
        "one state of {size} bytes expected:\n{sub}"
    );

    let st = plant
        .wait_timeout(Duration::from_secs(30))
        .expect("the run ends");
    assert!(st.success(), "{}", plant.stderr());
    let s = read_json(&dir.join("summary.json"));
    assert!(s["fall"].is_null(), "{s}");
    let periods = u64_of(&s, "periods");
    assert_eq!(periods, 12_000, "{s}");
    // The observers never held the plant back: its drift stays within a few periods.
    let drift = s["drift_s"].as_f64().expect("drift");
    assert!(
        drift.abs() < 0.005,
        "drift {drift} s with iox2 attached: {s}"
    );
    drop(_ctl);
    assert!(leftovers(&dom).is_empty(), "{:?}", leftovers(&dom));
}
