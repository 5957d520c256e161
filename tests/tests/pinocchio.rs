//! Agreement with Pinocchio, the independent reference.
//!
//! The real `plant dynamics` binary and `scripts/pin_reference.py` (Pinocchio loading the URDF
//! that `plant model --urdf` prints) evaluate the same random states; tau (with the viscous
//! friction D q̇), M, g, the head position and the head Jacobian must agree to 2e-12 (absolute),
//! for the tree rooted at either foot. A third test feeds Pinocchio the shipped model file
//! itself, so an error in our URDF writer cannot hide a matching error in our loader.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use biped_tests::{bin, python, workspace_root};
use common::SplitMix64;
use serde_json::{json, Value};

/// Random states per support foot (at least 100).
const STATES: usize = 128;
/// Largest absolute error allowed for every quantity.
/// Within 2× of the agreement claimed in the README (about 1e-12; measured up to 6.8e-13).
const TOLERANCE: f64 = 2e-12;
const N: usize = 17;

/// The compared quantities and their shapes: (key, rows, columns); vectors have one row.
const QUANTITIES: [(&str, usize, usize); 5] = [
    ("tau", 1, N),
    ("M", N, N),
    ("g", 1, N),
    ("head_position", 1, 3),
    ("head_jacobian", 3, N),
];

/// `{"states":[...]}` with q uniform in [-1, 1] rad (inside every joint's range), q̇ in
/// [-3, 3] rad/s and q̈ in [-10, 10] rad/s².
fn random_states(seed: u64) -> Value {
    let mut rng = SplitMix64::new(seed);
    let mut vec = |lo: f64, hi: f64| (0..N).map(|_| rng.range(lo, hi)).collect::<Vec<_>>();
    let states: Vec<Value> = (0..STATES)
        .map(|_| json!({ "q": vec(-1.0, 1.0), "qd": vec(-3.0, 3.0), "qdd": vec(-10.0, 10.0) }))
        .collect();
    json!({ "states": states })
}

/// Run `program args` with `stdin` from a file; its stdout, or a panic with its stderr.
fn run(program: &Path, args: &[&str], stdin: Option<&Path>) -> String {
    let input = match stdin {
        Some(path) => Stdio::from(File::open(path).expect("cannot open the states file")),
        None => Stdio::null(),
    };
    let out = Command::new(program)
        .args(args)
        .stdin(input)
        .output()
        .unwrap_or_else(|e| panic!("cannot start {}: {e}", program.display()));
    assert!(
        out.status.success(),
        "{} {} failed ({}):\n{}",
        program.display(),
        args.join(" "),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("output is not UTF-8")
}

/// The `results` array of an output, checked to hold `STATES` entries.
fn results(text: &str, who: &str) -> Vec<Value> {
    let v: Value =
        serde_json::from_str(text).unwrap_or_else(|e| panic!("{who} wrote invalid JSON: {e}"));
    let r = v["results"]
        .as_array()
        .unwrap_or_else(|| panic!("{who}: no `results` array"))
        .clone();
    assert_eq!(r.len(), STATES, "{who}: one result per state");
    r
}

/// `value` as a rows × cols matrix (a vector when rows == 1), row-major.
fn matrix(value: &Value, rows: usize, cols: usize, what: &str) -> Vec<f64> {
    let row_of = |v: &Value| -> Vec<f64> {
        let a = v
            .as_array()
            .unwrap_or_else(|| panic!("{what}: not an array"));
        assert_eq!(a.len(), cols, "{what}: row length");
        a.iter()
            .map(|x| x.as_f64().unwrap_or_else(|| panic!("{what}: not a number")))
            .collect()
    };
    if rows == 1 {
        return row_of(value);
    }
    let a = value
        .as_array()
        .unwrap_or_else(|| panic!("{what}: not an array"));
    assert_eq!(a.len(), rows, "{what}: number of rows");
    a.iter().flat_map(row_of).collect()
}

/// Largest error of one quantity over all states, with where it was found.
#[derive(Debug, Default, Clone, Copy)]
struct Worst {
    error: f64,
    state: usize,
    row: usize,
    col: usize,
}

/// Compare ours against Pinocchio for every quantity; print the maxima; on failure also print,
/// per failing quantity, the max error per column (joint) so the pattern shows.
fn compare(label: &str, ours: &[Value], reference: &[Value]) {
    let mut failed = Vec::new();
    println!("{label}: max |ours - pinocchio| over {STATES} states");
    for (key, rows, cols) in QUANTITIES {
        let mut worst = Worst::default();
        let mut per_col = vec![0.0_f64; cols];
        for (k, (a, b)) in ours.iter().zip(reference).enumerate() {
            let a = matrix(&a[key], rows, cols, &format!("ours {key} state {k}"));
            let b = matrix(&b[key], rows, cols, &format!("pinocchio {key} state {k}"));
            for (i, (x, y)) in a.iter().zip(&b).enumerate() {
                let e = (x - y).abs();
                // NaN counts as the largest possible error.
                let e = if e.is_nan() { f64::INFINITY } else { e };
                per_col[i % cols] = per_col[i % cols].max(e);
                if e > worst.error {
                    worst = Worst {
                        error: e,
                        state: k,
                        row: i / cols,
                        col: i % cols,
                    };
                }
            }
        }
        println!(
            "  {key:<14} {:.3e}  (state {}, row {}, col {})",
            worst.error, worst.state, worst.row, worst.col
        );
        if worst.error > TOLERANCE {
            let cols_bad: Vec<String> = per_col
                .iter()
                .enumerate()
                .filter(|(_, e)| **e > TOLERANCE)
                .map(|(c, e)| format!("q{}: {e:.2e}", c + 1))
                .collect();
            println!("    columns over {TOLERANCE:e}: {}", cols_bad.join(", "));
            failed.push(format!("{key} {:.3e}", worst.error));
        }
    }
    assert!(
        failed.is_empty(),
        "{label}: disagreement with Pinocchio beyond {TOLERANCE:e}: {}",
        failed.join("; ")
    );
}

/// The cross-check for one support foot; `urdf` None means Pinocchio reads what
/// `plant model --urdf --support <support>` prints.
fn check(support: &str, urdf: Option<PathBuf>, seed: u64) {
    let python = python();
    let plant = bin("plant");
    let script = workspace_root().join("scripts/pin_reference.py");
    let tag = if urdf.is_some() {
        format!("{support}-file")
    } else {
        support.to_string()
    };
    let tmp = biped_tests::test_dir(&format!("pinocchio-{tag}"));

    let urdf = urdf.unwrap_or_else(|| {
        let text = run(&plant, &["model", "--urdf", "--support", support], None);
        let path = tmp.join("model.urdf");
        std::fs::write(&path, text).expect("cannot write the URDF");
        path
    });
    let states = tmp.join("states.json");
    std::fs::write(&states, random_states(seed).to_string()).expect("cannot write the states");

    let ours = run(&plant, &["dynamics", "--support", support], Some(&states));
    let urdf_arg = urdf.to_str().expect("temp path is not UTF-8");
    let script_arg = script.to_str().expect("script path is not UTF-8");
    let reference = run(&python, &[script_arg, urdf_arg], Some(&states));
    compare(
        &format!("support {support}, {}", urdf.display()),
        &results(&ours, "plant dynamics"),
        &results(&reference, "pin_reference.py"),
    );
}

#[test]
fn agrees_with_pinocchio_on_right_support() {
    check("right", None, 0x5eed_0001);
}

#[test]
fn agrees_with_pinocchio_on_left_support() {
    check("left", None, 0x5eed_0002);
}

#[test]
fn agrees_with_pinocchio_on_the_shipped_model_file() {
    // The model file is rooted at the right foot.
    check(
        "right",
        Some(workspace_root().join("model/humanoid.urdf")),
        0x5eed_0003,
    );
}
