//! The two processes: the parent re-executes this binary as the child of a case, pins
//! both to their cores, waits for the child to stop, and lists the shared-memory
//! resources before and after the run (nothing may be left behind).

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};

use crate::Case;

/// Pins the calling process to CPU `core` (0-based); a failure leaves it unpinned.
pub fn pin_to_core(core: usize) {
    // SAFETY: a zeroed cpu_set_t is valid; CPU_SET writes within it.
    unsafe {
        let mut set: libc::cpu_set_t = core::mem::zeroed();
        libc::CPU_SET(core, &mut set);
        libc::sched_setaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &set);
    }
}

/// Starts this executable as the child of `case`, meeting the parent at `peer` (domain,
/// socket or shm path), with the parent's hybrid spin time (µs) and pinning choice.
pub fn spawn_child(case: Case, peer: &str, hybrid_spin_us: u64, no_pin: bool) -> Result<Child> {
    let exe = std::env::current_exe()?;
    let mut cmd = Command::new(exe);
    cmd.args(["--role", case.role(), "--peer", peer]);
    cmd.args(["--hybrid-spin-us", &hybrid_spin_us.to_string()]);
    if no_pin {
        cmd.arg("--no-pin");
    }
    cmd.spawn().context("spawning the child process")
}

/// Waits for the child to exit by itself after the stop message; kills it by PID if it
/// does not within 5 s.
pub fn finish_child(child: &mut Child) -> Result<()> {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        if let Some(status) = child.try_wait()? {
            if !status.success() {
                bail!("child {} exited with {status}", child.id());
            }
            return Ok(());
        }
        if Instant::now() > deadline {
            eprintln!("child {} did not stop, killing it", child.id());
            child.kill()?;
            child.wait()?;
            bail!("child had to be killed");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Every entry of `/dev/shm` and iceoryx2's root directory (recursively), to compare
/// before and after the run.
pub fn resource_listing() -> BTreeSet<PathBuf> {
    ipc::resource_entries().into_iter().collect()
}

/// Prints how many entries [`resource_listing`] found `before` the run and now, what is
/// new (left behind) and what disappeared meanwhile; an error if anything was left behind.
pub fn check_left_behind(before: &BTreeSet<PathBuf>) -> Result<()> {
    let after = resource_listing();
    let leaked: Vec<_> = after.difference(before).collect();
    let removed: Vec<_> = before.difference(&after).collect();
    println!(
        "\nshared memory: {} entries in /dev/shm + iceoryx2 root before, {} after",
        before.len(),
        after.len()
    );
    if leaked.is_empty() {
        println!("  nothing left behind");
    } else {
        println!("  LEFT BEHIND:");
        for p in &leaked {
            println!("    {}", p.display());
        }
    }
    for p in &removed {
        println!("  (disappeared meanwhile, not ours: {})", p.display());
    }
    if !leaked.is_empty() {
        bail!("{} resources left behind", leaked.len());
    }
    Ok(())
}
