//! An estimator in another language: the Python example `examples/python/estimator.py` swaps
//! in for the vision process. The real plant renders the camera frames, the Python process
//! reads them from shared memory as numpy views (no copy: each array's data pointer is the
//! sample's), estimates ψ by colour blobs and OpenCV's solvePnP, and the Rust controller walks
//! on its ψ in lockstep.
//!
//! Needs `BIPED_PYTHON` (the venv of `scripts/pyenv.sh`, with `iceoryx2`, `numpy` and
//! `opencv-python-headless`): the test fails, never skips, without it.

use std::time::Duration;

use biped_tests::peer;
use biped_tests::{
    assert_no_leftovers, bin, camera, config_with, domain, expect_clean_exit, plant_log, python,
    read_json, test_dir, u64_of, workspace_root, Proc,
};

#[test]
fn a_python_estimator_reads_frames_zero_copy_and_the_robot_walks_on_its_psi() {
    let dir = test_dir("python-estimator");
    let cfg = config_with(&dir, 1.5, camera);
    let dom = domain("pyest");
    let map = dir.join("map.json");
    let out = std::process::Command::new(bin("biped"))
        .args(["course-map", "--config", &cfg])
        .output()
        .expect("biped course-map");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::write(&map, out.stdout).expect("map");
    let d = dir.to_string_lossy().into_owned();
    let mut plant = peer("plant", &cfg, &dom, &dir, &[]);
    let script = workspace_root().join("examples/python/estimator.py");
    let map_s = map.to_string_lossy().into_owned();
    let mut est = Proc::start(
        "py-estimator",
        &python(),
        &[
            &script.to_string_lossy(),
            "--domain",
            &dom,
            "--map",
            &map_s,
            "--once",
            "--out",
            &d,
        ],
        &dir,
    );
    let mut ctl = Proc::start(
        "controller",
        &bin("controller"),
        &[
            "run",
            "--config",
            &cfg,
            "--domain",
            &dom,
            "--psi-wait-ms",
            "200",
            "--once",
        ],
        &dir,
    );
    let status = plant
        .wait_timeout(Duration::from_secs(120))
        .unwrap_or_else(|| panic!("the plant did not finish:\n{}", plant.stderr()));
    assert!(status.success(), "plant: {status}\n{}", plant.stderr());
    expect_clean_exit(&mut est, Duration::from_secs(10));
    expect_clean_exit(&mut ctl, Duration::from_secs(10));

    let summary = read_json(&dir.join("summary.json"));
    assert!(summary["fall"].is_null(), "{summary}");
    assert_eq!(u64_of(&summary, "fallback_periods"), 0, "{summary}");
    let frames = u64_of(&summary, "camera_frames");
    assert_eq!(frames, 300, "1.5 s at 200 Hz");
    let t = read_json(&dir.join("timing_estimator.json"));
    let counts = &t["counts"];
    assert_eq!(
        u64_of(counts, "frames"),
        frames,
        "every frame reached Python: {t}"
    );
    assert_eq!(
        u64_of(counts, "zero_copy"),
        frames,
        "every frame was a view of the shared memory: {t}"
    );
    assert!(u64_of(counts, "valid") * 10 >= frames * 9, "{t}");
    for hop in [
        "frame_published_to_estimator",
        "estimate",
        "capture_to_psi_published",
    ] {
        assert_eq!(u64_of(&t["timings"][hop], "count"), frames, "{hop}: {t}");
    }
    // ψ against the head the plant logged at the captured state (Σ_R sits at
    // scene.target_position, axes parallel to the world's).
    let heads: Vec<[f64; 3]> = plant_log(&dir).iter().map(|r| r.head).collect();
    let psi = std::fs::read_to_string(dir.join("psi_estimator.csv")).expect("psi");
    let mut errors = vec![];
    for row in psi.lines().skip(1) {
        let f: Vec<f64> = row
            .split(',')
            .map(|v| v.parse().unwrap_or(f64::NAN))
            .collect();
        if f[3] != 1.0 {
            continue;
        }
        let h = heads[f[1] as usize];
        let e = ((f[5] + 1.5 - h[0]).powi(2) + (f[6] - h[1]).powi(2) + (f[7] + 1.5 - h[2]).powi(2))
            .sqrt();
        errors.push(e);
    }
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!(mean < 0.02, "mean position error {:.1} mm", mean * 1e3);
    assert_no_leftovers(&dom);
}
