//! The generated contract files in the repository are what `biped contract` (the binary
//! built from HEAD) emits: `examples/python/wire.json` (the Python mirror loads it),
//! `examples/c/biped_wire.h` (C peers include it; a C compiler checks its sizes and offsets)
//! and `docs/wire.md` (the README's contract section links it). And the joint map they carry
//! is the support chain's: each support's table is the other's with the legs swapped.

use std::path::Path;

use biped_tests::{bin, workspace_root};

const REGENERATE: &str = "target/release/biped contract --json-out examples/python/wire.json \
                          --header-out examples/c/biped_wire.h --markdown-out docs/wire.md";

/// What `biped contract ARGS` prints.
fn emitted(args: &[&str]) -> String {
    let out = std::process::Command::new(bin("biped"))
        .arg("contract")
        .args(args)
        .output()
        .expect("cannot run biped");
    assert!(
        out.status.success(),
        "biped contract {args:?} failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("UTF-8")
}

fn in_repo(path: &str) -> String {
    let p = workspace_root().join(path);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("cannot read {}: {e}", p.display()))
}

fn assert_current(path: &str, emitted: &str) {
    let file = in_repo(path);
    if file != emitted {
        let line = file
            .lines()
            .zip(emitted.lines())
            .position(|(a, b)| a != b)
            .unwrap_or_else(|| file.lines().count().min(emitted.lines().count()));
        panic!(
            "{path} is not what `biped contract` emits (first difference at line {}): run \
             `{REGENERATE}`",
            line + 1
        );
    }
}

#[test]
fn the_contract_files_in_the_repository_are_what_biped_contract_emits() {
    assert_current("examples/python/wire.json", &emitted(&[]));
    assert_current("examples/c/biped_wire.h", &emitted(&["--c-header"]));
    assert_current("docs/wire.md", &emitted(&["--markdown"]));
    // A C compiler agrees with every size and offset (the header's _Static_asserts).
    let cc = std::process::Command::new("cc")
        .args(["-fsyntax-only", "-std=c11", "-x", "c"])
        .arg(Path::new(&workspace_root()).join("examples/c/biped_wire.h"))
        .output()
        .expect("cannot run cc");
    assert!(
        cc.status.success(),
        "the C header does not compile:\n{}",
        String::from_utf8_lossy(&cc.stderr)
    );
}

#[test]
fn each_supports_joint_map_is_the_others_with_the_legs_swapped() {
    let c: serde_json::Value = serde_json::from_str(&emitted(&[])).expect("contract JSON");
    let j = &c["joints"];
    let side = |s: &str| j[s].as_array().expect("a joint table").clone();
    let (right, left) = (side("right_support"), side("left_support"));
    assert_eq!((right.len(), left.len()), (17, 17));
    let joint = |e: &serde_json::Value| {
        let mut links = [
            e["parent_link"].as_str().expect("parent").to_owned(),
            e["child_link"].as_str().expect("child").to_owned(),
        ];
        links.sort();
        links
    };
    let num = |e: &serde_json::Value, k: &str| e[k].as_f64().expect(k);
    let swap: Vec<(usize, usize)> = j["leg_swap"]
        .as_array()
        .expect("leg_swap")
        .iter()
        .map(|p| {
            let idx = |i: usize| p[i].as_u64().expect("index") as usize;
            (idx(0), idx(1))
        })
        .collect();
    assert_eq!(swap, common::joints::LEG_SWAP.to_vec());
    for (i, r) in right.iter().enumerate().skip(1) {
        let to = swap.iter().find(|(f, _)| *f == i).map_or(i, |&(_, t)| t);
        let l = &left[to];
        assert_eq!(joint(r), joint(l), "joint{} ↔ joint{}", i + 1, to + 1);
        assert_eq!(num(r, "torque_limit"), num(l, "torque_limit"));
        assert!(num(r, "torque_limit") > 0.0, "joint{} is actuated", i + 1);
        if to != i {
            // The value's sign flips with the numbers: so do the limits.
            assert_eq!(num(l, "lower"), -num(r, "upper"), "joint{}", i + 1);
            assert_eq!(num(l, "upper"), -num(r, "lower"), "joint{}", i + 1);
        } else {
            assert_eq!(
                (num(l, "lower"), num(l, "upper")),
                (num(r, "lower"), num(r, "upper"))
            );
        }
    }
    // The support ankle is the supporting foot's own.
    assert_eq!(right[1]["parent_link"], "r_foot");
    assert_eq!(left[1]["parent_link"], "l_foot");
    assert_eq!(right[0]["torque_limit"], 0.0, "joint 1 is unactuated");
}
