//! The in-process runner: standing, determinism, bad input, and what a failed run leaves.

use std::process::Command;

use biped::experiments::stand::stand_config;
use biped::{RunConfig, Runner};
use common::N_JOINTS;
use laws::{ControlLaw, Observation};

use biped_tests::{bin, plant_log, plant_log_bytes, test_dir as tmp};

#[test]
fn head_lifting_alone_stands_for_30_seconds() {
    let base = RunConfig::load("paper").expect("preset");
    let cfg = stand_config(&base, 10000.0, 30.0);
    let out = Runner::new(&cfg)
        .expect("runner")
        .run(None, |_, _| {})
        .expect("run");
    let sag = out.head_start - out.head_min;
    println!(
        "Kp = 10000 N/m: {:.1} s, head sag {:.1} mm",
        out.sim_time,
        sag * 1e3
    );
    assert!(
        out.fall.is_none() && out.error.is_none(),
        "fell: {:?} {:?}",
        out.fall,
        out.error
    );
    assert!(out.sim_time >= 30.0 - 1e-9);
    assert!(sag > 0.0 && sag < 0.15, "head sagged {sag} m");
    // Too weak a gain does not hold the robot up: the test can fail.
    let weak = stand_config(&base, 500.0, 30.0);
    let out = Runner::new(&weak)
        .expect("runner")
        .run(None, |_, _| {})
        .expect("run");
    assert!(out.fall.is_some(), "Kp = 500 N/m should not stand");
}

#[test]
fn the_same_config_gives_a_byte_identical_log() {
    let dir = tmp("determinism");
    let mut cfg = RunConfig::load("paper").expect("preset");
    cfg.run.max_time = 3.0;
    let run = |cfg: &RunConfig, name: &str| {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).expect("dir");
        Runner::new(cfg)
            .expect("runner")
            .run(Some(&d), |_, _| {})
            .expect("run");
        let terms = logbook::Recording::read(&d.join("controller.mcap")).expect("controller log");
        (
            plant_log_bytes(&d),
            terms
                .topic(controller::log::TERMS)
                .flat_map(|(_, b)| b.to_vec())
                .collect::<Vec<u8>>(),
        )
    };
    let (a, ca) = run(&cfg, "a");
    let (b, cb) = run(&cfg, "b");
    assert!(a.len() > 100_000, "log too short: {} bytes", a.len());
    assert!(
        ca.len() > 100_000,
        "controller log too short: {} bytes",
        ca.len()
    );
    assert!(
        a == b,
        "two runs of the same config wrote different plant logs"
    );
    assert!(
        ca == cb,
        "two runs of the same config wrote different controller logs"
    );
    // A different config gives a different log (the comparison can fail).
    cfg.controller.vla.d = 50.0;
    assert!(run(&cfg, "d50").0 != a);
}

/// `biped walk --d 25` on a config file: its output, the scratch directory and the output
/// directory (`out` in it).
fn walk(
    config_text: &str,
    name: &str,
) -> (
    std::process::Output,
    biped_tests::TestDir,
    std::path::PathBuf,
) {
    let dir = tmp(name);
    let cfg = dir.join("run.toml");
    std::fs::write(&cfg, config_text).expect("config");
    let out_dir = dir.join("out");
    let out = Command::new(bin("biped"))
        .args([
            "walk",
            "--d",
            "25",
            "--config",
            cfg.to_str().expect("utf8"),
            "--out",
            out_dir.to_str().expect("utf8"),
        ])
        .output()
        .expect("run biped");
    (out, dir, out_dir)
}

#[test]
fn bad_configs_are_refused_before_anything_runs() {
    let cases = [
        ("[plant]\nfrcition = 0.8\n", "unknown field `frcition`"),
        ("[plant]\nfriction = 0.0\n", "plant.friction"),
        ("[plant]\nfriction = -0.3\n", "plant.friction"),
        (
            "[controller.vla]\nkp = [inf, 1000.0, 1000.0]\n",
            "controller.vla.kp[0]",
        ),
        (
            "[controller.vla]\nkp = [nan, 1000.0, 1000.0]\n",
            "controller.vla.kp[0]",
        ),
        ("[run]\nmax_time = 0\n", "run.max_time"),
        ("[sceen]\n", "unknown field `sceen`"),
        // The former `[vision]` section is gone: its keys are `[camera]`, `[course]` and
        // `[estimator]`'s.
        ("[vision]\nsource = \"vision\"\n", "unknown field `vision`"),
        ("[estimator.ga]\npopulaton = 8\n", "unknown field `populaton`"),
        ("[estimator]\nkind = \"sift\"\n", "unknown variant `sift`"),
        ("[camera]\nhfov_deg = 200.0\n", "camera.hfov_deg"),
        (
            "[controller.vla.desired_head]\nspeed = 0.5\n[camera]\nsource = \"vision\"\nrate_hz = 200\n[course]\ncount = 32\n",
            "set `course.count` to at least",
        ),
    ];
    for (k, (text, needle)) in cases.iter().enumerate() {
        let (out, _dir, out_dir) = walk(text, &format!("bad{k}"));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{text}: {err}");
        assert!(
            err.contains(needle),
            "{text}: stderr should name {needle:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            !out_dir.exists(),
            "{text}: output written although the config is bad"
        );
    }
}

#[test]
fn a_fall_stops_with_a_message_and_keeps_the_log_and_pictures() {
    // The paper's law as printed falls within a few seconds on our body (see README).
    let paper =
        include_str!("../../configs/paper.toml").replace("max_time = 120.0", "max_time = 20.0");
    assert!(paper.contains("max_time = 20.0"));
    let (out, _scratch, dir) = walk(&paper, "fall");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).expect("report"))
            .expect("json");
    assert_eq!(
        report["fell"].as_bool(),
        Some(true),
        "the printed law was expected to fall within 20 s: {stdout}"
    );
    assert!(stdout.contains("stopped:"), "{stdout}");
    assert!(report["fall_reason"]
        .as_str()
        .is_some_and(|r| !r.is_empty()));
    for key in [
        "d",
        "steps",
        "fell",
        "fall_reason",
        "sim_time_s",
        "wall_time_s",
        "waist",
        "shoulder_right",
        "shoulder_left",
        "step_lengths",
    ] {
        assert!(report.get(key).is_some(), "report.json lacks {key}");
    }
    let rows = plant_log(&dir).len();
    let t = report["sim_time_s"].as_f64().expect("time");
    assert!(
        (rows as f64 - t / 0.001).abs() < 2.0,
        "{rows} rows for {t} s"
    );
    // The CSV export: one row per record under a header, the controller's terms beside.
    let csv = dir.join("csv");
    let exported = Command::new(bin("biped"))
        .arg("export")
        .arg(dir.join("run.mcap"))
        .arg(dir.join("controller.mcap"))
        .args(["--csv", "--out"])
        .arg(&csv)
        .output()
        .expect("biped export");
    assert!(
        exported.status.success(),
        "{}",
        String::from_utf8_lossy(&exported.stderr)
    );
    let log = std::fs::read_to_string(csv.join("log.csv")).expect("log.csv");
    assert_eq!(
        log.lines().count(),
        rows + 1,
        "log.csv: a header and a row per record"
    );
    assert!(log.lines().next().is_some_and(|h| h.contains("head_x")));
    let terms = std::fs::read_to_string(csv.join("controller.csv")).expect("controller.csv");
    assert!(terms.lines().count() > rows / 2, "controller.csv rows");
    for f in [
        "phase_waist.svg",
        "phase_shoulder_right.svg",
        "phase_shoulder_left.svg",
        "step_lengths.svg",
        "gait.svg",
        "gait.html",
    ] {
        let meta = std::fs::metadata(dir.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert!(meta.len() > 500, "{f} is nearly empty");
    }
}

struct NanAfter(u32);
impl ControlLaw for NanAfter {
    fn torque(&mut self, _obs: &Observation) -> [f64; N_JOINTS] {
        self.0 = self.0.saturating_sub(1);
        let mut tau = [0.0; N_JOINTS];
        if self.0 == 0 {
            tau[7] = f64::NAN;
        }
        tau
    }
}

#[test]
fn a_nan_torque_stops_the_run_with_a_clear_message_and_keeps_the_log() {
    let dir = tmp("nan");
    let cfg = RunConfig::load("paper").expect("preset");
    let mut r = Runner::with_law(&cfg, Box::new(|| Ok(Box::new(NanAfter(200))))).expect("runner");
    let out = r
        .run(Some(&dir), |_, _| {})
        .expect("run returns the outcome");
    let err = out.error.expect("the run should stop on the NaN");
    assert!(
        err.contains("joint 8") && err.contains("not finite"),
        "{err}"
    );
    let rows = plant_log(&dir).len();
    assert_eq!(rows, 200, "the log should hold every period before the NaN");
}

#[test]
fn the_in_process_budget_measures_every_part_of_the_loop_and_adds_up_to_its_wall_time() {
    let mut cfg = RunConfig::load("walk").expect("preset");
    cfg.camera.source = vision::Source::Vision;
    cfg.camera.rate_hz = vision::config::CAMERA_RATE_HZ;
    cfg.run.max_time = 1.0;
    let dir = tmp("budget");
    let o = Runner::new(&cfg)
        .expect("runner")
        .run(Some(&dir), |_, _| {})
        .expect("run");
    let b = &o.budget;
    let names: Vec<&str> = b.parts.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "physics",
            "controller",
            "render",
            "estimate",
            "logging",
            "other probes",
            "other"
        ]
    );
    for part in ["physics", "controller", "render", "estimate", "logging"] {
        assert!(b.seconds(part) > 0.0, "{part}: {b:?}");
    }
    let sum: f64 = b.parts.iter().map(|p| p.seconds).sum();
    assert!((sum - b.wall_s).abs() < 1e-9, "{b:?}");
    assert!(
        b.wall_s > 0.0 && b.wall_s <= o.wall_time,
        "{b:?} against {}",
        o.wall_time
    );
}
