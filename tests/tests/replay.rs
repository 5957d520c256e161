//! `biped replay`: a recorded lockstep run played back in place of the plant. The `walk`
//! controller fed the recording answers with the recorded torques bit for bit — with ψ from
//! the motion capture, and with ψ from a vision process estimating frames rendered again from
//! the recorded truth — and a controller with another D does not.

use std::path::Path;
use std::time::Duration;

use biped_tests::{bin, camera, config_with, domain, leftovers, read_json, test_dir, u64_of, Proc};

/// Records a lockstep run of `cfg` on `dom` into `dir/rec` with the processes `peers`.
fn record(cfg: &str, dom: &str, dir: &Path, vision: bool) {
    let rec = dir.join("rec");
    std::fs::create_dir_all(&rec).expect("dir");
    let out = rec.to_string_lossy().into_owned();
    let mut plant = Proc::start(
        "plant",
        &bin("plant"),
        &[
            "run", "--config", cfg, "--domain", dom, "--mode", "lockstep", "--out", &out,
        ],
        &rec,
    );
    let _vision = vision.then(|| peer("vision", cfg, dom, &rec, &[]));
    let mut ctl = peer("controller", cfg, dom, &rec, &[]);
    let st = plant
        .wait_timeout(Duration::from_secs(120))
        .expect("the recorded run should end");
    assert!(st.success(), "plant: {}", plant.stderr());
    ctl.stop();
}

/// A peer (`vision` or `controller`) on `dom`, run until stopped.
fn peer(which: &str, cfg: &str, dom: &str, dir: &Path, extra: &[&str]) -> Proc {
    let mut args = vec!["run", "--config", cfg, "--domain", dom];
    if which == "controller" {
        args.extend(["--psi-wait-ms", "200"]);
    }
    args.extend_from_slice(extra);
    Proc::start(which, &bin(which), &args, dir)
}

/// Replays `dir/rec/run.mcap` on `dom` to a controller (`ctl_args`) and, with `vision`, a
/// vision process; returns replay.json.
fn replay(
    cfg: &str,
    dom: &str,
    dir: &Path,
    tag: &str,
    vision: bool,
    ctl_args: &[&str],
) -> serde_json::Value {
    let d = dir.join(tag);
    std::fs::create_dir_all(&d).expect("dir");
    let out = d.to_string_lossy().into_owned();
    let file = dir.join("rec/run.mcap").to_string_lossy().into_owned();
    let _vision = vision.then(|| peer("vision", cfg, dom, &d, &[]));
    let _ctl = peer("controller", cfg, dom, &d, ctl_args);
    let mut r = Proc::start(
        "replay",
        &bin("biped"),
        &["replay", &file, "--domain", dom, "--out", &out],
        &d,
    );
    let st = r
        .wait_timeout(Duration::from_secs(120))
        .expect("the replay should end");
    assert!(st.success(), "replay: {}", r.stderr());
    read_json(&d.join("replay.json"))
}

#[test]
fn the_walk_controller_fed_a_recorded_run_answers_with_the_recorded_torques_bit_for_bit() {
    let dir = test_dir("replay-mocap");
    let cfg = config_with(&dir, 3.0, |_| {});
    let dom = domain("replay");
    record(&cfg, &dom, &dir, false);
    let s = replay(&cfg, &dom, &dir, "same", false, &[]);
    let states = u64_of(&s, "states");
    assert_eq!(states, 3000, "{s}");
    assert_eq!(u64_of(&s, "answered"), states, "{s}");
    assert_eq!(u64_of(&s, "identical"), states, "{s}");
    assert_eq!(u64_of(&s, "differing"), 0, "{s}");
    assert_eq!(u64_of(&s, "unanswered"), 0, "{s}");
    // The motion capture's ψ, made again from the recorded truth, is the recorded one.
    assert_eq!(u64_of(&s, "psi_received"), u64_of(&s, "captures"), "{s}");
    assert_eq!(u64_of(&s, "psi_identical"), u64_of(&s, "captures"), "{s}");
    // The comparison can fail: a controller with another D answers differently.
    let other = replay(&cfg, &dom, &dir, "other", false, &["--d", "40"]);
    assert_eq!(u64_of(&other, "answered"), states, "{other}");
    assert!(u64_of(&other, "differing") > states / 2, "{other}");
    assert!(
        other["max_abs_difference"].as_f64().unwrap_or(0.0) > 1e-6,
        "{other}"
    );
    assert!(leftovers(&dom).is_empty(), "{:?}", leftovers(&dom));
}

#[test]
fn with_the_camera_the_frames_made_again_give_the_recorded_psi_and_torques() {
    let dir = test_dir("replay-camera");
    let cfg = config_with(&dir, 2.0, camera);
    let dom = domain("replay-cam");
    record(&cfg, &dom, &dir, true);
    let s = replay(&cfg, &dom, &dir, "same", true, &[]);
    let states = u64_of(&s, "states");
    assert_eq!(states, 2000, "{s}");
    assert_eq!(u64_of(&s, "captures"), 400, "{s}");
    assert_eq!(u64_of(&s, "psi_received"), 400, "{s}");
    assert_eq!(u64_of(&s, "psi_identical"), 400, "{s}");
    assert_eq!(u64_of(&s, "identical"), states, "{s}");
    assert!(leftovers(&dom).is_empty(), "{:?}", leftovers(&dom));
}
