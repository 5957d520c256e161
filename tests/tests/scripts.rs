//! The short variants of scripts/soak.sh and scripts/chaos.sh: the same scripts, the same
//! bars (each script exits 0 only if every bar holds), a shorter run. The long runs and their
//! measured results are in docs/fallback.md.

use std::process::Command;

use biped_tests::{bin, test_dir, workspace_root};

/// One real-time rig at a time: two plants busy-polling at SCHED_FIFO would take both cores of
/// a small machine from their peers.
static REALTIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn script(name: &str, args: &[&str], env: &[(&str, &str)], tag: &str) {
    let _one = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = test_dir(tag);
    let out = dir.join("out");
    let bins = bin("biped").parent().expect("bin dir").to_path_buf();
    let o = Command::new("bash")
        .arg(workspace_root().join("scripts").join(name))
        .args(args)
        .env("OUT", &out)
        .env("BIN", &bins)
        .envs(env.iter().copied())
        .output()
        .unwrap_or_else(|e| panic!("cannot run {name}: {e}"));
    let text = String::from_utf8_lossy(&o.stdout);
    eprintln!("{text}{}", String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{name} {args:?}: {}\n{text}", o.status);
    assert!(text.contains("every bar holds"), "{text}");
}

#[test]
fn a_short_soak_holds_every_bar() {
    // 30 s in real time, warm-up 10 s.
    script("soak.sh", &["30"], &[("WARMUP", "10")], "soak");
}

#[test]
fn a_short_chaos_run_holds_every_bar() {
    // 40 s in real time, 5 SIGKILLs of controller or vision, each restarted after 0-5 s.
    script("chaos.sh", &["40", "5"], &[], "chaos");
}
