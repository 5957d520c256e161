//! A full disk loses nothing already written: plant and controller in lockstep for 20 s of
//! simulated time with `--out` on a 5 MB tmpfs. The plant's log fills the disk part way; both
//! processes run to the end and exit 0, the plant says once that its log stopped, its
//! `summary.json` counts every period, and `run.mcap` reads back with its states up to near
//! the stop. Needs root (it mounts the tmpfs): without it the test fails, saying so.

use std::path::{Path, PathBuf};
use std::time::Duration;

use biped_tests::peer;
use biped_tests::{assert_no_leftovers, config_with, domain, read_json, test_dir, u64_of};
use common::msg::PlantState;

/// A tmpfs of `size` mounted at a directory, unmounted when dropped (a failing test too).
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(dir: &Path, size: &str) -> Self {
        // SAFETY: geteuid has no arguments and cannot fail.
        let euid = unsafe { libc::geteuid() };
        assert_eq!(
            euid, 0,
            "this test mounts a {size} tmpfs and needs root (run as root, as CI does): \
             it cannot check a full disk otherwise"
        );
        std::fs::create_dir_all(dir).expect("mount point");
        let st = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir)
            .status()
            .expect("cannot run mount");
        assert!(
            st.success(),
            "mount -t tmpfs at {} failed: {st}",
            dir.display()
        );
        Tmpfs(dir.to_path_buf())
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let st = std::process::Command::new("umount").arg(&self.0).status();
        if !matches!(st, Ok(s) if s.success()) {
            eprintln!("cannot unmount {}: {st:?}", self.0.display());
        }
    }
}

/// The simulated time (s) of `… log <file> stopped at t = X s` in `stderr`.
fn stop_time(stderr: &str) -> f64 {
    let line = stderr
        .lines()
        .find(|l| l.contains("stopped at t = "))
        .unwrap_or_else(|| panic!("no line says the log stopped; stderr:\n{stderr}"));
    let rest = &line[line.find("stopped at t = ").expect("found") + 15..];
    rest.split(' ')
        .next()
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no time in {line:?}"))
}

#[test]
fn a_full_disk_stops_the_log_not_the_run_and_keeps_what_was_written() {
    let dir = test_dir("full-disk");
    let disk = Tmpfs::mount(&dir.join("disk"), "5m");
    let cfg = config_with(&dir, 20.0, |_| {});
    let dom = domain("full-disk");
    let out = disk.0.to_string_lossy().into_owned();
    let mut plant = peer(
        "plant",
        &cfg,
        &dom,
        &dir,
        &["--out", &out, "--mode", "lockstep"],
    );
    let mut ctl = peer("controller", &cfg, &dom, &dir, &["--out", &out, "--once"]);
    let st = plant
        .wait_timeout(Duration::from_secs(300))
        .expect("the plant should end");
    let err = plant.stderr();
    assert!(st.success(), "plant exited with {st}; stderr:\n{err}");
    let st = ctl
        .wait_timeout(Duration::from_secs(30))
        .expect("the controller should end with the plant's run");
    assert!(
        st.success(),
        "controller exited with {st}:\n{}",
        ctl.stderr()
    );

    // The disk filled: the plant says so once, with the reason.
    let said: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("plant: log ") && l.contains("stopped at t = "))
        .collect();
    assert_eq!(said.len(), 1, "the stop said {} times:\n{err}", said.len());
    assert!(said[0].contains("No space left on device"), "{}", said[0]);
    let t_stop = stop_time(said[0]);
    assert!(
        t_stop > 1.0 && t_stop < 19.0,
        "the log stopped at t = {t_stop} s: the disk should fill part way through the run"
    );

    let summary = read_json(&disk.0.join("summary.json"));
    assert_eq!(u64_of(&summary, "periods"), 20_000, "{summary}");
    read_json(&disk.0.join("timing_plant.json"));
    let at = summary["log_stopped_at_s"]
        .as_f64()
        .expect("log_stopped_at_s");
    assert!((at - t_stop).abs() < 1e-3, "{summary}");

    let rec = logbook::Recording::read(&disk.0.join("run.mcap")).expect("run.mcap reads back");
    assert!(!rec.truncated, "run.mcap is not finished");
    assert!(
        rec.metadata.contains_key(plant::record::CONFIG_KEY),
        "the run's config is not in run.mcap's metadata: {:?}",
        rec.metadata.keys()
    );
    let states: Vec<PlantState> = rec.messages::<PlantState>("/plant/state").collect();
    assert!(!states.is_empty(), "no state in run.mcap");
    for (i, s) in states.iter().enumerate() {
        assert_eq!(
            s.seq, i as u64,
            "the states are not every period from the first"
        );
    }
    let t_last = states.last().map_or(0.0, |s| s.t_sim);
    // Committed at least every 2 s of simulated time (logbook's COMMIT_SIM_NS), with a margin.
    assert!(
        t_last <= t_stop && t_last >= t_stop - 3.0,
        "states up to t = {t_last} s, the log stopped at t = {t_stop} s"
    );
    // The file ends between two messages, maybe between a state and its period's record.
    let records = plant::record::log_records(&rec).len();
    assert!(
        records <= states.len() && states.len() - records <= 1,
        "{records} per-period records for {} states: one for every state but at most the last",
        states.len()
    );
    drop((plant, ctl));
    assert_no_leftovers(&dom);
}
