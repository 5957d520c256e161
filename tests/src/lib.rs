//! Helpers for the end-to-end tests in `tests/tests/`: where the workspace, its built binaries
//! and the reference Python interpreter are.

use std::path::PathBuf;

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
    let exe = std::env::current_exe().expect("cannot find the running test executable");
    let mut dir = exe.parent().map(PathBuf::from).unwrap_or_default();
    if dir.ends_with("deps") {
        dir.pop();
    }
    let path = dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    assert!(
        path.is_file(),
        "the `{name}` binary is missing at {}: build it first with the same profile, e.g. \
         `cargo build --release -p {name}` (or run `bash scripts/test.sh`)",
        path.display()
    );
    path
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
