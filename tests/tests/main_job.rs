//! The main job's own outputs, on short runs: `biped run` (three processes, ψ from the camera)
//! writes ψ's error against the truth into report.json, and `biped compare` of a D = 25 and a
//! D = 50 run prints and writes the Section 5 table beside the paper's, with the step-length
//! interval. The full 100-step main job is `bash scripts/run.sh` (docs/results.md, `main_job`).

use std::collections::HashMap;
use std::path::Path;
use std::time::Duration;

use biped_tests::{assert_no_leftovers, bin, domain, read_json, test_dir, u64_of, Proc};

/// `biped run` for `max_time` s at D = `d` into `out`.
fn biped_run(dir: &Path, out: &Path, d: &str, max_time: &str) {
    let dom = domain(&format!("main-job-{d}"));
    let out_s = out.to_string_lossy().into_owned();
    let args = [
        "run",
        "--d",
        d,
        "--max-time",
        max_time,
        "--domain",
        &dom,
        "--out",
        &out_s,
    ];
    let mut p = Proc::start(&format!("biped-{d}"), &bin("biped"), &args, dir);
    let st = p
        .wait_timeout(Duration::from_secs(300))
        .expect("biped run should end");
    assert!(st.success(), "biped run: {}", p.stderr());
    assert_no_leftovers(&dom);
}

/// Rows of a CSV file as maps from the header's names.
fn csv(path: &Path) -> Vec<HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(String::from)
        .collect();
    lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(String::from))
                .collect()
        })
        .collect()
}

fn f(row: &HashMap<String, String>, key: &str) -> f64 {
    row[key]
        .parse()
        .unwrap_or_else(|e| panic!("{key} = {:?}: {e}", row[key]))
}

#[test]
fn the_main_job_reports_psi_errors_and_sets_both_d_beside_the_papers_section_5() {
    let dir = test_dir("main-job");
    let (d25, d50, both) = (dir.join("d25"), dir.join("d50"), dir.join("run"));
    // 24 s: 30-odd switches, two batches of 10 steady steps per D for the interval.
    biped_run(&dir, &d25, "25", "24");
    biped_run(&dir, &d50, "50", "24");

    // ψ's error against the truth, and the same figure computed here from the exported log:
    // every valid ψ the plant logged against the true head at the state it was captured at.
    let report = read_json(&d25.join("report.json"));
    assert_eq!(report["psi_source"], "vision");
    // Where the wall time went: every part of the loop, measured, adding up to the run.
    let b = &report["budget"];
    let parts = b["parts"].as_array().expect("budget parts");
    let names: Vec<&str> = parts.iter().filter_map(|p| p["name"].as_str()).collect();
    assert_eq!(
        names,
        [
            "physics",
            "controller",
            "render",
            "estimate",
            "IPC and waiting",
            "logging",
            "other probes",
            "other"
        ],
        "{b}"
    );
    let secs = |name: &str| {
        parts
            .iter()
            .find(|p| p["name"] == name)
            .and_then(|p| p["seconds"].as_f64())
            .unwrap_or(-1.0)
    };
    for part in ["physics", "controller", "render", "estimate", "logging"] {
        assert!(secs(part) > 0.0, "{part}: {b}");
    }
    let wall = b["wall_s"].as_f64().expect("wall_s");
    // The parts account for the whole run (the peers' own measures may overlap the plant's
    // wait a little, never leave part of it unaccounted).
    let sum: f64 = names.iter().map(|n| secs(n)).sum();
    assert!(wall > 0.0 && sum >= wall * (1.0 - 1e-9), "{b}");
    let e = &report["psi_errors"];
    assert!(e.is_object(), "report.json has no ψ errors: {report}");
    let (frames, valid, lost) = (
        u64_of(e, "frames"),
        u64_of(e, "valid"),
        u64_of(e, "frames_lost"),
    );
    assert_eq!(frames + lost, u64_of(&report, "camera_frames"), "{e}");
    assert!(valid > 0 && valid <= frames, "{e}");
    let num = |k: &str| e[k].as_f64().unwrap_or_else(|| panic!("{k} in {e}"));
    for (mean, p95, max) in [
        ("position_mean_mm", "position_p95_mm", "position_max_mm"),
        ("rotation_mean_deg", "rotation_p95_deg", "rotation_max_deg"),
    ] {
        assert!(
            num(mean) > 0.0 && num(mean) <= num(max) && num(p95) <= num(max),
            "{e}"
        );
    }
    let csv_dir = dir.join("csv");
    let exported = std::process::Command::new(bin("biped"))
        .arg("export")
        .arg(d25.join("run.mcap"))
        .args(["--csv", "--out"])
        .arg(&csv_dir)
        .output()
        .expect("biped export");
    assert!(exported.status.success(), "{exported:?}");
    let cfg = biped::RunConfig::load(&d25.join("config.toml").to_string_lossy()).expect("config");
    let target = cfg.scene.target_position;
    assert_eq!(
        cfg.scene.target_yaw, 0.0,
        "Σ_R turned: the check below assumes it is not"
    );
    let heads: HashMap<String, [f64; 3]> = csv(&csv_dir.join("log.csv"))
        .iter()
        .map(|r| {
            (
                r["t"].clone(),
                [f(r, "head_x"), f(r, "head_y"), f(r, "head_z")],
            )
        })
        .collect();
    let errors: Vec<f64> = csv(&csv_dir.join("psi.csv"))
        .iter()
        .filter(|r| r["valid"] == "1")
        .map(|r| {
            let h = heads[&r["t"]];
            let d: f64 = ["x", "y", "z"]
                .iter()
                .enumerate()
                .map(|(i, k)| (f(r, k) - (h[i] - target[i])).powi(2))
                .sum();
            1e3 * d.sqrt()
        })
        .collect();
    assert_eq!(errors.len() as u64, valid);
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!(
        (mean - num("position_mean_mm")).abs() < 1e-6,
        "from the log {mean} mm, report.json {e}"
    );

    // The comparison with the paper.
    let out = std::process::Command::new(bin("biped"))
        .arg("compare")
        .arg(&d25)
        .arg(&d50)
        .arg("--out")
        .arg(&both)
        .output()
        .expect("biped compare");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(both.join("section5.md")).expect("section5.md");
    assert!(stdout.contains(&md), "the table is printed as written");
    for needle in [
        "| δq waist twist q8 [rad] | 0.48 |",
        "| δq̇ left shoulder q14 [rad/s] | 2.9 |",
        "| target | measured | held |",
        "step period within 15 % of 0.74 s at D = 25",
        "(batches of 10 steps)",
        "95 % interval [",
    ] {
        assert!(md.contains(needle), "section5.md lacks {needle:?}:\n{md}");
    }
    let json = read_json(&both.join("section5.json"));
    let diff = &json["step_lengths"];
    let samples = diff["samples"][0].as_array().expect("samples").len();
    assert!(samples >= 2, "{diff}");
    let ci = diff["ci95"].as_array().expect("ci95");
    let (lo, hi) = (ci[0].as_f64().expect("lo"), ci[1].as_f64().expect("hi"));
    let d = diff["diff"].as_f64().expect("diff");
    assert!(lo <= d && d <= hi, "{diff}");
    for f in [
        "section5/phase_waist.svg",
        "section5/step_lengths.svg",
        "phase_waist.svg",
        "section5.svg",
    ] {
        let meta = std::fs::metadata(both.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert!(meta.len() > 500, "{f} is nearly empty");
    }
}
