//! The `plant` binary on good and bad input: clear messages and a non-zero exit, never a panic.

use std::io::Write;
use std::process::{Command, Stdio};

const PLANT: &str = env!("CARGO_BIN_EXE_plant");

struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

fn run(args: &[&str], stdin: &str) -> Run {
    let mut child = Command::new(PLANT)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn plant");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(stdin.as_bytes())
        .expect("write stdin");
    let out = child.wait_with_output().expect("wait");
    Run {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

fn with_model(text: &str, args: &[&str], stdin: &str) -> Run {
    let dir = std::env::temp_dir().join(format!(
        "plant-cli-{}-{}",
        std::process::id(),
        args.join("-")
    ));
    std::fs::create_dir_all(&dir).expect("tmp");
    let path = dir.join(format!("m{}.urdf", text.len()));
    std::fs::write(&path, text).expect("write model");
    let mut all = vec!["--model", path.to_str().expect("utf8")];
    all.extend_from_slice(args);
    let r = run(&all, stdin);
    let _ = std::fs::remove_dir_all(&dir);
    r
}

fn assert_fails_with(r: &Run, needle: &str) {
    assert_eq!(
        r.code,
        Some(1),
        "expected exit 1, got {:?}; stderr: {}",
        r.code,
        r.stderr
    );
    assert!(!r.stderr.contains("panicked"), "panicked: {}", r.stderr);
    assert!(
        r.stderr.contains(needle),
        "stderr should mention {needle:?}: {}",
        r.stderr
    );
}

fn state_json(nq: usize) -> String {
    let v = vec!["0.1"; nq].join(",");
    format!("{{\"states\":[{{\"q\":[{v}],\"qd\":[{v}],\"qdd\":[{v}]}}]}}")
}

#[test]
fn dynamics_of_a_state_has_the_documented_shape() {
    let r = run(&["dynamics"], &state_json(17));
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).expect("json");
    let res = &v["results"][0];
    assert_eq!(res["tau"].as_array().map(Vec::len), Some(17));
    assert_eq!(res["M"].as_array().map(Vec::len), Some(17));
    assert_eq!(res["M"][16].as_array().map(Vec::len), Some(17));
    assert_eq!(res["g"].as_array().map(Vec::len), Some(17));
    assert_eq!(res["head_position"].as_array().map(Vec::len), Some(3));
    assert_eq!(res["head_jacobian"].as_array().map(Vec::len), Some(3));
    assert_eq!(res["head_jacobian"][2].as_array().map(Vec::len), Some(17));
    // At q = 0.1 everywhere the head is still about 1.5 m up.
    let z = res["head_position"][2].as_f64().expect("z");
    assert!(z > 1.2 && z < 1.6, "head height {z}");
}

#[test]
fn model_urdf_round_trips_through_the_loader() {
    let r = run(&["model", "--urdf", "--support", "left"], "");
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(r.stdout.contains("<robot"));
    // The printed left-rooted model loads again (its link 1 is the left foot).
    let again = with_model(&r.stdout, &["dynamics"], &state_json(17));
    assert_eq!(again.code, Some(0), "{}", again.stderr);
}

#[test]
fn bad_dynamics_input_is_named() {
    assert_fails_with(
        &run(&["dynamics"], &state_json(16)),
        "q has 16 entries, the model has 17 joints",
    );
    assert_fails_with(
        &run(&["dynamics"], "{\"states\": [ {\"q\": [1,2,"),
        "stdin is not",
    );
    assert_fails_with(
        &run(&["dynamics"], "{\"states\":[{\"q\":[]}]}"),
        "missing field",
    );
    assert_fails_with(&run(&["dynamics"], "{\"stats\":[]}"), "unknown field");
    assert_fails_with(
        &run(
            &["dynamics"],
            &state_json(17).replace("\"qdd\":[0.1", "\"qdd\":[1e999"),
        ),
        "stdin is not",
    );
}

#[test]
fn bad_model_files_are_named() {
    let good = model::DEFAULT_URDF;
    let cases: Vec<(String, &str)> = vec![
        (
            good.replace("<child link=\"r_hand\"/>", "<child link=\"r_hnd\"/>"),
            "refers to link `r_hnd`, which is not defined",
        ),
        (
            good.replace("<link name=\"l_hand\">", "<link name=\"r_hand\">"),
            "duplicate link `r_hand`",
        ),
        (
            good.replacen("<mass value=\"4.5\"/>", "<mass value=\"-4.5\"/>", 1),
            "link `head` has mass -4.5",
        ),
        (
            good.replacen("<mass value=\"4.5\"/>", "<mass value=\"0\"/>", 1),
            "link `head` has mass 0",
        ),
        (
            good.replace("<child link=\"l_hand\"/>", "<child link=\"r_hand\"/>"),
            "do not form a tree: link `r_hand` is the child of both",
        ),
        (
            good.replace("<parent link=\"ground\"/>", "<parent link=\"head\"/>"),
            "the joints do not form a tree",
        ),
        (
            good.replace("<joint name=\"joint16\"", "<joint name=\"joint15\""),
            "duplicate joint `joint15`",
        ),
        (
            good.replace("<mass value=\"4.5\"/>", "<mass value=\"heavy\"/>"),
            "is not a finite number",
        ),
        (good.replace("</robot>", ""), "not valid XML"),
        (
            good.replace("head_point", "head_pt"),
            "frame `head_point` is missing",
        ),
        (
            good.replace(
                "type=\"revolute\">\n    <parent link=\"upper_body\"/>\n    <child link=\"head\"/>",
                "type=\"floating\">\n    <parent link=\"upper_body\"/>\n    <child link=\"head\"/>",
            ),
            "has type `floating`",
        ),
    ];
    for (text, needle) in cases {
        assert_ne!(text, good, "mutation for {needle:?} did not apply");
        assert_fails_with(&with_model(&text, &["model", "--urdf"], ""), needle);
    }
    // An impossible inertia tensor (triangle inequality).
    let bad = good.replacen("izz=\"0.006326666667\"", "izz=\"0.1\"", 1);
    assert_ne!(bad, good);
    assert_fails_with(
        &with_model(&bad, &["model", "--urdf"], ""),
        "triangle inequality",
    );
    assert_fails_with(
        &run(&["--model", "/nonexistent/x.urdf", "model", "--urdf"], ""),
        "cannot read model file",
    );
}
