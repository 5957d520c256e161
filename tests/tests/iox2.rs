//! iceoryx2's own CLI on a live run, with no setup: `iox2 service list` shows the run's
//! services, `iox2 node list` its processes, `iox2 service hz` measures the state stream at
//! the control rate, `iox2 service subscribe` receives a state of the contract's size; the run
//! meanwhile keeps its real-time schedule and leaves nothing behind.
//!
//! The CLI (crate `iceoryx2-cli`, the iceoryx2 version of the workspace) is installed into
//! `target/tools` by `scripts/test.sh`.

use std::fs::File;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use biped_tests::peer;
use biped_tests::{
    bin, config_with, domain, leftovers, read_json, test_dir, u64_of, workspace_root, Proc,
};

/// The longest any one CLI call may take: `hz -t 4` is the longest by design.
const CLI_DEADLINE: Duration = Duration::from_secs(30);

/// `iox2 ARGS` with its sub-command binaries on PATH, its output into `dir`; its stdout.
/// Killed (by PID) and reported if it runs past [`CLI_DEADLINE`]: a subscriber with no
/// publisher left waits forever, whatever its `--timeout`.
fn iox2(dir: &Path, args: &[&str]) -> String {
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
    let (out_path, err_path) = (dir.join("iox2.out"), dir.join("iox2.err"));
    let mut child = Command::new(&exe)
        .args(args)
        .env("PATH", path)
        .stdin(Stdio::null())
        .stdout(File::create(&out_path).expect("iox2.out"))
        .stderr(File::create(&err_path).expect("iox2.err"))
        .spawn()
        .expect("iox2 starts");
    let t0 = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("iox2 status") {
            break status;
        }
        if t0.elapsed() > CLI_DEADLINE {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "iox2 {args:?} still running after {CLI_DEADLINE:?}, killed: {}",
                std::fs::read_to_string(&err_path).unwrap_or_default()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(
        status.success(),
        "iox2 {args:?}: {}",
        std::fs::read_to_string(&err_path).unwrap_or_default()
    );
    std::fs::read_to_string(&out_path).expect("iox2.out")
}

#[test]
fn the_iox2_cli_lists_measures_and_reads_a_live_real_time_run() {
    let dir = test_dir("iox2");
    // Long enough for every CLI call on a loaded machine; stopped by SIGTERM once they are done.
    let cfg = config_with(&dir, 120.0, |_| {});
    let dom = domain("iox2");
    let out = dir.to_string_lossy().into_owned();
    let _ctl = Proc::start(
        "controller",
        &bin("controller"),
        &["run", "--config", &cfg, "--domain", &dom],
        &dir,
    );
    let mut plant = peer(
        "plant",
        &cfg,
        &dom,
        &dir,
        &["--mode", "realtime", "--out", &out],
    );
    std::thread::sleep(Duration::from_secs(2));

    let list: serde_json::Value =
        serde_json::from_str(&iox2(&dir, &["service", "-f", "JSON", "list"])).expect("list JSON");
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

    let nodes = iox2(&dir, &["node", "list"]);
    for role in ["plant", "controller"] {
        let want = format!("{dom}.{role}-");
        assert!(nodes.contains(&want), "no {want}* node in:\n{nodes}");
    }

    // hz prints a JSON object per second; the last one covers the whole window.
    let hz = iox2(
        &dir,
        &[
            "service",
            "-f",
            "JSON",
            "hz",
            "-t",
            "4",
            &format!("{dom}/plant/state"),
        ],
    );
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

    let sub = iox2(
        &dir,
        &[
            "service",
            "subscribe",
            "-m",
            "1",
            "-t",
            "3000",
            &format!("{dom}/plant/state"),
        ],
    );
    let size = std::mem::size_of::<common::msg::PlantState>();
    assert!(
        sub.contains(&format!("payload_len: {size}")),
        "one state of {size} bytes expected:\n{sub}"
    );

    plant.signal(libc::SIGTERM);
    let st = plant
        .wait_timeout(Duration::from_secs(10))
        .expect("the plant stops on SIGTERM");
    assert!(st.success(), "{}", plant.stderr());
    let s = read_json(&dir.join("summary.json"));
    assert!(s["fall"].is_null(), "{s}");
    // At least the 2 s before the CLI and hz's 4 s window ran.
    let periods = u64_of(&s, "periods");
    assert!(periods >= 6_000, "{periods} periods: {s}");
    // The observers never held the plant back: its drift stays within a few periods.
    let drift = s["drift_s"].as_f64().expect("drift");
    assert!(
        drift.abs() < 0.005,
        "drift {drift} s with iox2 attached: {s}"
    );
    drop(_ctl);
    assert!(leftovers(&dom).is_empty(), "{:?}", leftovers(&dom));
}
