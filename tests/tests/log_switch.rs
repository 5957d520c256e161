//! The log switch: with `run.log = false` no process of `biped run` writes an MCAP log and the
//! run still reports its counts; `--no-log` turns off one process's log alone.

use std::path::Path;
use std::time::Duration;

use biped_tests::peer;
use biped_tests::{
    assert_no_leftovers, bin, config_with, domain, plant_log, read_json, test_dir, u64_of, Proc,
};

const LOGS: [&str; 3] = ["run.mcap", "controller.mcap", "vision.mcap"];

fn biped_run(dir: &Path, dom: &str, extra: &[&str]) -> Proc {
    let out = dir.to_string_lossy().into_owned();
    let mut args = vec![
        "run",
        "--source",
        "truth",
        "--max-time",
        "1",
        "--domain",
        dom,
        "--out",
        &out,
    ];
    args.extend_from_slice(extra);
    let mut p = Proc::start("biped", &bin("biped"), &args, dir);
    let st = p
        .wait_timeout(Duration::from_secs(120))
        .expect("biped run should end");
    assert!(st.success(), "biped run: {}", p.stderr());
    p
}

#[test]
fn run_log_false_writes_no_log_and_still_reports_the_counts() {
    let dir = test_dir("log-switch");
    let (on, off) = (dir.join("on"), dir.join("off"));
    for d in [&on, &off] {
        std::fs::create_dir_all(d).expect("dir");
    }
    let dom = domain("log-switch");
    biped_run(&on, &dom, &[]);
    biped_run(&off, &dom, &["--set", "run.log=false"]);
    // With the default, the logs are there and hold every period.
    assert!(on.join("run.mcap").is_file() && on.join("controller.mcap").is_file());
    assert_eq!(plant_log(&on).len(), 1000);
    for f in LOGS {
        assert!(!off.join(f).exists(), "{f} written with run.log = false");
    }
    let (s_on, s_off) = (
        read_json(&on.join("summary.json")),
        read_json(&off.join("summary.json")),
    );
    assert_eq!(u64_of(&s_off, "periods"), 1000, "{s_off}");
    let report = read_json(&off.join("report.json"));
    assert_eq!(
        u64_of(&report, "steps"),
        u64_of(&s_on, "steps"),
        "a lockstep run walks the same with or without its log: {report}"
    );
    assert_no_leftovers(&dom);
}

#[test]
fn no_log_turns_off_the_plants_log_alone() {
    let dir = test_dir("no-log");
    let cfg = config_with(&dir, 0.5, |_| {});
    let dom = domain("no-log");
    let out = dir.to_string_lossy().into_owned();
    let mut plant = peer("plant", &cfg, &dom, &dir, &["--out", &out, "--no-log"]);
    let mut ctl = peer("controller", &cfg, &dom, &dir, &["--out", &out, "--once"]);
    let st = plant
        .wait_timeout(Duration::from_secs(60))
        .expect("the plant should end");
    assert!(st.success(), "plant: {}", plant.stderr());
    ctl.wait_timeout(Duration::from_secs(10))
        .expect("the controller should end with the plant's run");
    assert!(!dir.join("run.mcap").exists());
    assert!(dir.join("summary.json").is_file());
    let terms = logbook::Recording::read(&dir.join("controller.mcap")).expect("controller log");
    // Every state answered (the first one may be answered twice: the plant re-publishes it
    // until a controller answers).
    assert!(terms.topic(controller::log::TERMS).count() >= 500);
    assert_no_leftovers(&dom);
}
