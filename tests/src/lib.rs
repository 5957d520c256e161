//! Helpers for the end-to-end tests in `tests/tests/`: where the workspace, its built binaries
//! and the reference Python interpreter are.

use std::path::{Path, PathBuf};

/// The workspace root (the directory holding `scripts/`, `model/` and the crates).
pub fn workspace_root() -> PathBuf {
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    here.parent().map(PathBuf::from).unwrap_or(here)
}

/// A binary built by this workspace, e.g. `bin("plant")`.
///
/// `env!("CARGO_BIN_EXE_<name>")` only exists for the binaries of a test's own crate, so the
/// binary is found next to the running test: tests run from `target/<profile>/deps/`, binaries
/// live in `target/<profile>/`. Panics with the command to run when it has not been built.
pub fn bin(name: &str) -> PathBuf {
    let path = bin_dir().join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    assert!(
        path.is_file(),
        "the `{name}` binary is missing at {}: build it first with the same profile, e.g. \
         `cargo build --release -p {name}` (or run `bash scripts/test.sh`)",
        path.display()
    );
    path
}

/// An example program built by this workspace, e.g. `example("controller_loop")`: examples
/// live in `target/<profile>/examples/` (built by `cargo build --all-targets`). Panics with
/// the command to run when it has not been built.
pub fn example(name: &str) -> PathBuf {
    let bin = bin_dir()
        .join("examples")
        .join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    assert!(
        bin.is_file(),
        "the example `{name}` is missing at {}: build it first with the same profile, e.g. \
         `cargo build --release --workspace --all-targets` (or run `bash scripts/test.sh`)",
        bin.display()
    );
    bin
}

/// Where the binaries of the running test's profile are (`target/<profile>/`).
fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("cannot find the running test executable");
    let mut dir = exe.parent().map(PathBuf::from).unwrap_or_default();
    if dir.ends_with("deps") {
        dir.pop();
    }
    dir
}

/// The Python interpreter with Pinocchio, from `BIPED_PYTHON`. Panics (a test failure, never a
/// silent skip) when it is not set: the Pinocchio cross-check is a required test.
pub fn python() -> PathBuf {
    match std::env::var_os("BIPED_PYTHON") {
        Some(p) if !p.is_empty() => PathBuf::from(p),
        _ => panic!(
            "BIPED_PYTHON is not set: run `source scripts/pyenv.sh` first (it creates the \
             Pinocchio venv in target/pyenv and exports BIPED_PYTHON), or use `bash scripts/test.sh`"
        ),
    }
}

/// A child process of a test, stopped by its PID (SIGTERM, then SIGKILL after a grace
/// period) when dropped, so a failing test never leaves processes behind.
pub struct Proc {
    /// The child.
    pub child: std::process::Child,
    /// A name for messages.
    pub name: String,
    /// Where its stderr goes.
    pub stderr_path: PathBuf,
}

impl Proc {
    /// Start `program` with `args`, stdout and stderr into files `dir/<name>.out` / `.err`.
    pub fn start(
        name: &str,
        program: &std::path::Path,
        args: &[&str],
        dir: &std::path::Path,
    ) -> Proc {
        let out = std::fs::File::create(dir.join(format!("{name}.out"))).expect("stdout file");
        let err_path = dir.join(format!("{name}.err"));
        let err = std::fs::File::create(&err_path).expect("stderr file");
        let child = std::process::Command::new(program)
            .args(args)
            .stdin(std::process::Stdio::null())
            .stdout(out)
            .stderr(err)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", program.display()));
        Proc {
            child,
            name: name.to_string(),
            stderr_path: err_path,
        }
    }

    /// Its PID.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Send `signal` to the process (by PID).
    pub fn signal(&self, signal: i32) {
        // SAFETY: kill(2) with a PID we own and a valid signal number.
        unsafe { libc::kill(self.child.id() as i32, signal) };
    }

    /// Wait up to `timeout` for it to exit; its exit status, or `None` if still running.
    pub fn wait_timeout(
        &mut self,
        timeout: std::time::Duration,
    ) -> Option<std::process::ExitStatus> {
        let t0 = std::time::Instant::now();
        loop {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some(s);
            }
            if t0.elapsed() > timeout {
                return None;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    }

    /// SIGTERM, wait up to 5 s, then SIGKILL. Returns the exit status.
    pub fn stop(&mut self) -> Option<std::process::ExitStatus> {
        if let Ok(Some(s)) = self.child.try_wait() {
            return Some(s);
        }
        self.signal(libc::SIGTERM);
        if let Some(s) = self.wait_timeout(std::time::Duration::from_secs(5)) {
            return Some(s);
        }
        self.signal(libc::SIGKILL);
        self.child.wait().ok()
    }

    /// What its threads are doing, from `/proc` (state, kernel wait channel, CPU ticks
    /// user+system), one line per thread: for the message of a test that timed out on it.
    pub fn threads(&self) -> String {
        let task = format!("/proc/{}/task", self.pid());
        let Ok(entries) = std::fs::read_dir(&task) else {
            return format!("{task}: gone");
        };
        let mut lines: Vec<String> = entries
            .flatten()
            .map(|e| {
                let p = e.path();
                let read = |f: &str| std::fs::read_to_string(p.join(f)).unwrap_or_default();
                let stat = read("stat");
                // Fields after the parenthesised name: state is the 1st, utime/stime the 12th/13th.
                let after = stat.rsplit_once(") ").map_or("", |(_, a)| a);
                let f: Vec<&str> = after.split_whitespace().collect();
                format!(
                    "thread {} {:?}: state {} wchan {} ticks {}+{}",
                    e.file_name().to_string_lossy(),
                    read("comm").trim(),
                    f.first().unwrap_or(&"?"),
                    read("wchan"),
                    f.get(11).unwrap_or(&"?"),
                    f.get(12).unwrap_or(&"?"),
                )
            })
            .collect();
        lines.sort();
        lines.join("\n")
    }

    /// Its stderr so far.
    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr_path).unwrap_or_default()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.stop();
    }
}

/// A fresh scratch directory for one test under the system temp dir
/// (`biped-e2e-<pid>-<name>`). Removed when the test passes; kept, with its path printed,
/// when the test fails (it panics), so that the logs of a failure can be read.
pub struct TestDir(PathBuf);

impl TestDir {
    /// The directory, as a path.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl std::ops::Deref for TestDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TestDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TestDir {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("test failed: its files are kept in {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A fresh [`TestDir`] named `name`.
pub fn test_dir(name: &str) -> TestDir {
    let d = std::env::temp_dir().join(format!("biped-e2e-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("test dir");
    TestDir(d)
}

/// A domain (iceoryx2 service prefix) unique to this test and process.
pub fn domain(tag: &str) -> String {
    format!("t{}-{tag}", std::process::id())
}

/// Files of `domain` left in shared memory or iceoryx2's directories.
pub fn leftovers(domain: &str) -> Vec<PathBuf> {
    ipc::domain_files(&ipc::service::Domain::new(domain).expect("domain"))
}

/// Starts the workspace binary `which` (`plant`, `controller`, `vision`) as one of a run's
/// processes, in `dir`: `which run --config CFG --domain DOM --out DIR EXTRA…` (no `--out DIR`
/// if `extra` has its own `--out`). Named `which` (its stdout and stderr files in `dir`).
pub fn peer(which: &str, cfg: &str, dom: &str, dir: &Path, extra: &[&str]) -> Proc {
    let out = dir.to_string_lossy().into_owned();
    let mut args = vec!["run", "--config", cfg, "--domain", dom];
    if !extra.contains(&"--out") {
        args.extend(["--out", &out]);
    }
    args.extend_from_slice(extra);
    Proc::start(which, &bin(which), &args, dir)
}

/// Waits until `proc`'s stderr contains `needle`; panics with the stderr after `timeout`.
pub fn wait_for_stderr(proc: &mut Proc, needle: &str, timeout: std::time::Duration) {
    let t0 = std::time::Instant::now();
    loop {
        let err = proc.stderr();
        if err.contains(needle) {
            return;
        }
        if let Ok(Some(status)) = proc.child.try_wait() {
            panic!(
                "{} exited ({status}) before saying {needle:?}; stderr:\n{err}",
                proc.name
            );
        }
        assert!(
            t0.elapsed() < timeout,
            "{} did not say {needle:?} within {timeout:?}; stderr:\n{err}\nits threads:\n{}",
            proc.name,
            proc.threads()
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// Waits for `proc` to exit on its own and asserts success.
pub fn expect_clean_exit(proc: &mut Proc, timeout: std::time::Duration) {
    let status = proc.wait_timeout(timeout).unwrap_or_else(|| {
        panic!(
            "{} still running after {timeout:?}; stderr:\n{}",
            proc.name,
            proc.stderr()
        )
    });
    assert!(
        status.success(),
        "{} exited with {status}; stderr:\n{}",
        proc.name,
        proc.stderr()
    );
}

/// The JSON in `path`; panics naming the file.
pub fn read_json(path: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `v[key]` as an integer; panics naming the key.
pub fn u64_of(v: &serde_json::Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("{key} missing or not an integer in {v}"))
}

/// Asserts that nothing of `domain` is left in /dev/shm or iceoryx2's directories; the
/// last process of a domain to leave removes what is left, so allow it a moment.
pub fn assert_no_leftovers(domain: &str) {
    let t0 = std::time::Instant::now();
    loop {
        let left = leftovers(domain);
        if left.is_empty() {
            return;
        }
        assert!(
            t0.elapsed() < std::time::Duration::from_secs(2),
            "shared memory left behind in domain {domain}: {left:#?}"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// The walking config with a run of `max_time` s, edited by `edit`, written to
/// `dir/config.toml`; returns its path.
pub fn config_with(
    dir: &std::path::Path,
    max_time: f64,
    edit: impl FnOnce(&mut biped::RunConfig),
) -> String {
    let mut cfg = biped::RunConfig::load("walk").expect("preset");
    cfg.run.max_time = max_time;
    edit(&mut cfg);
    let path = dir.join("config.toml");
    std::fs::write(&path, cfg.to_toml().expect("toml")).expect("write config");
    path.to_string_lossy().into_owned()
}

/// Edits a config to take ψ from the camera at 200 Hz.
pub fn camera(c: &mut biped::RunConfig) {
    c.camera.source = vision::Source::Vision;
    c.camera.rate_hz = vision::config::CAMERA_RATE_HZ;
}

/// The plant's per-period records in `dir/run.mcap` so far (a log still being written, or cut
/// by a kill, reads up to its last flush); none if there is no readable file yet.
pub fn plant_log(dir: &Path) -> Vec<plant::wire::LogRecord> {
    logbook::Recording::read(&dir.join("run.mcap"))
        .map(|r| plant::record::log_records(&r))
        .unwrap_or_default()
}

/// The bytes of every per-period record in `dir/run.mcap` (what two runs compare bit for bit).
pub fn plant_log_bytes(dir: &Path) -> Vec<u8> {
    plant_log(dir)
        .iter()
        .flat_map(|r| common::contract::as_bytes(r).to_vec())
        .collect()
}
