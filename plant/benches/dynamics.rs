//! Our dynamics against Pinocchio's C++, same model, same states, same run.
//!
//! `source scripts/pyenv.sh && cargo bench -p plant --bench dynamics`
//!
//! Times [`plant::rnea`], [`plant::crba`] and [`plant::forward_dynamics`] on ~100 random
//! states of the humanoid rooted at the right foot, and Pinocchio's `rnea`, `crba`, `aba` and
//! `crba + nonLinearEffects + cholesky::{decompose, solve}` through `scripts/pin_bench.cpp`,
//! compiled with g++ against the headers and libraries of the PyPI `pin` wheel in the
//! `BIPED_PYTHON` venv (cached in `target/pin_bench/`). Python is never in the timed loop: its
//! call overhead would flatter us.
//!
//! Method, the same on both sides: a warm-up, then batches of `REPS` passes over all states,
//! each batch giving one per-call time; ours and Pinocchio alternate in `ROUNDS` rounds (the
//! machine has 2 noisy cores, so drift hits both) and the table reports the median over all
//! batches of all rounds, with the spread of the per-round medians.

use std::fmt::Write as _;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::Instant;

use anyhow::{bail, ensure, Context, Result};
use common::{Side, SplitMix64};
use plant::{crba, forward_dynamics, rnea, Data, Humanoid, Model};
use serde_json::Value;

/// Random states (the issue asks for ~100).
const STATES: usize = 100;
/// Rounds of (ours, Pinocchio), alternating which goes first.
const ROUNDS: usize = 5;
/// Timed batches per algorithm per round.
const BATCHES: usize = 11;
/// Passes over all states per batch (~1 ms–10 ms a batch).
const REPS: usize = 20;
/// Untimed passes over all states before each algorithm's batches.
const WARMUP: usize = 20;

/// One random state; `tau` is the input of forward dynamics.
struct State {
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    tau: Vec<f64>,
}

fn random_states(n: usize) -> Vec<State> {
    let mut rng = SplitMix64::new(0xBE7C_4_2024);
    let mut vec = |lo: f64, hi: f64| (0..n).map(|_| rng.range(lo, hi)).collect::<Vec<_>>();
    (0..STATES)
        .map(|_| State {
            q: vec(-1.0, 1.0),
            qd: vec(-3.0, 3.0),
            qdd: vec(-10.0, 10.0),
            tau: vec(-50.0, 50.0),
        })
        .collect()
}

/// Per-call nanoseconds of `f` for each of `BATCHES` batches (the method of pin_bench.cpp).
fn time_batches(states: &[State], mut f: impl FnMut(&State)) -> Vec<f64> {
    for _ in 0..WARMUP {
        states.iter().for_each(&mut f);
    }
    (0..BATCHES)
        .map(|_| {
            let t0 = Instant::now();
            for _ in 0..REPS {
                states.iter().for_each(&mut f);
            }
            t0.elapsed().as_nanos() as f64 / (REPS * states.len()) as f64
        })
        .collect()
}

/// Per-batch times of ours, one vector per algorithm.
#[derive(Default)]
struct Times {
    rnea: Vec<f64>,
    crba: Vec<f64>,
    fd: Vec<f64>,
    aba: Vec<f64>,
    chol: Vec<f64>,
}

fn time_ours(model: &Model, data: &mut Data, states: &[State], out: &mut Times) {
    // Errors were ruled out before timing; black_box keeps the calls and their results.
    out.rnea.extend(time_batches(states, |s| {
        let _ = black_box(rnea(model, data, black_box(&s.q), black_box(&s.qd), black_box(&s.qdd)));
        black_box(&data.tau);
    }));
    out.crba.extend(time_batches(states, |s| {
        let _ = black_box(crba(model, data, black_box(&s.q)));
        black_box(&data.mass_matrix);
    }));
    out.fd.extend(time_batches(states, |s| {
        let _ = black_box(forward_dynamics(
            model,
            data,
            black_box(&s.q),
            black_box(&s.qd),
            black_box(&s.tau),
        ));
        black_box(&data.qdd);
    }));
}

/// Where Pinocchio's C++ lives: `<site-packages>/cmeel.prefix` of the `BIPED_PYTHON` venv.
fn cmeel_prefix() -> Result<PathBuf> {
    let Some(python) = std::env::var_os("BIPED_PYTHON").filter(|p| !p.is_empty()) else {
        bail!("BIPED_PYTHON is not set: run `source scripts/pyenv.sh` first (it creates the Pinocchio venv)");
    };
    let out = Command::new(&python)
        .args(["-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"])
        .output()
        .with_context(|| format!("cannot run BIPED_PYTHON={}", Path::new(&python).display()))?;
    ensure!(out.status.success(), "BIPED_PYTHON failed: {}", String::from_utf8_lossy(&out.stderr));
    let prefix = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim()).join("cmeel.prefix");
    for (file, package) in [
        ("include/pinocchio/algorithm/rnea.hpp", "pin"),
        ("include/eigen3/Eigen/Core", "cmeel-eigen"),
        ("include/urdfdom_headers/urdf_model/model.h", "cmeel-urdfdom-headers"),
    ] {
        ensure!(
            prefix.join(file).is_file(),
            "{} is missing: the venv lacks the PyPI package `{package}` (listed in scripts/requirements.txt); \
             re-run `source scripts/pyenv.sh`",
            prefix.join(file).display()
        );
    }
    Ok(prefix)
}

/// Compile scripts/pin_bench.cpp into `dir` unless the cached binary was built from the same
/// source with the same command.
fn build_pin_bench(root: &Path, dir: &Path, prefix: &Path) -> Result<PathBuf> {
    let source = root.join("scripts/pin_bench.cpp");
    let exe = dir.join("pin_bench");
    let inc = |p: &str| format!("-I{}", prefix.join(p).display());
    let lib = prefix.join("lib");
    let mut args: Vec<String> = [
        "-O3",
        "-march=native",
        "-DNDEBUG",
        "-std=c++17",
        // pinocchio::pinocchio_headers' interface definitions (its CMake config).
        "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
        "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
        "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
        "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
        "-DPINOCCHIO_WITH_URDFDOM",
        "-DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3",
        "-DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0",
        "-DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0",
    ]
    .map(String::from)
    .into();
    args.extend([inc("include"), inc("include/eigen3"), inc("include/urdfdom_headers")]);
    args.extend([source.display().to_string(), "-o".into(), exe.display().to_string()]);
    args.extend([format!("-L{}", lib.display()), format!("-Wl,-rpath,{}", lib.display())]);
    args.extend(["-lurdfdom_model", "-lboost_filesystem"].map(String::from));

    let text = std::fs::read_to_string(&source).with_context(|| format!("cannot read {}", source.display()))?;
    let stamp_path = dir.join("pin_bench.stamp");
    let stamp = format!("g++ {}\n{text}", args.join(" "));
    if exe.is_file() && std::fs::read_to_string(&stamp_path).is_ok_and(|s| s == stamp) {
        return Ok(exe);
    }
    match Command::new("g++").arg("--version").output() {
        Ok(o) if o.status.success() => {}
        _ => bail!("g++ not found: Pinocchio's C++ benchmark needs it (`apt-get install g++`)"),
    }
    eprintln!("compiling {} with g++ -O3 -march=native (about a minute; cached in {}) ...", source.display(), dir.display());
    let out = Command::new("g++").args(&args).output().context("cannot run g++")?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = err.lines().filter(|l| l.contains("error")).take(20).collect();
        bail!("compiling {} failed:\n{}\n(command: g++ {})", source.display(), tail.join("\n"), args.join(" "));
    }
    std::fs::write(&stamp_path, stamp).context("cannot write the build stamp")?;
    Ok(exe)
}

/// One run of the Pinocchio side: its per-batch times and its accelerations.
fn run_pin_bench(exe: &Path, urdf: &Path, states: &Path, out: &mut Times) -> Result<Value> {
    let result = Command::new(exe)
        .arg(urdf)
        .arg(states)
        .args([BATCHES, REPS, WARMUP].map(|x| x.to_string()))
        .output()
        .with_context(|| format!("cannot run {}", exe.display()))?;
    ensure!(
        result.status.success(),
        "{} failed ({}): {}",
        exe.display(),
        result.status,
        String::from_utf8_lossy(&result.stderr)
    );
    let v: Value = serde_json::from_slice(&result.stdout).context("pin_bench printed invalid JSON")?;
    let nums = |key: &str| -> Result<Vec<f64>> {
        v[key].as_array().with_context(|| format!("pin_bench: no `{key}`"))?.iter().map(|x| x.as_f64().context("not a number")).collect()
    };
    out.rnea.extend(nums("rnea_ns")?);
    out.crba.extend(nums("crba_ns")?);
    out.aba.extend(nums("aba_ns")?);
    out.chol.extend(nums("crba_nle_cholesky_ns")?);
    Ok(v)
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// "median µs (min–max of the per-round medians)".
fn summary(v: &[f64]) -> (f64, f64, f64) {
    let rounds: Vec<f64> = v.chunks(BATCHES).map(median).collect();
    let lo = rounds.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = rounds.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (median(v) / 1e3, lo / 1e3, hi / 1e3)
}

fn run() -> Result<()> {
    let humanoid = Humanoid::default_model().context("the shipped model file is invalid")?;
    let model = humanoid.fixed(Side::Right);
    let n = model.nq();
    let states = random_states(n);
    let mut data = Data::new(model);

    // Our results once, outside timing: no errors, and the accelerations to check against.
    let mut ours_qdd = Vec::with_capacity(STATES * n);
    for (k, s) in states.iter().enumerate() {
        rnea(model, &mut data, &s.q, &s.qd, &s.qdd).with_context(|| format!("rnea, state {k}"))?;
        crba(model, &mut data, &s.q).with_context(|| format!("crba, state {k}"))?;
        forward_dynamics(model, &mut data, &s.q, &s.qd, &s.tau).with_context(|| format!("forward dynamics, state {k}"))?;
        ours_qdd.extend_from_slice(&data.qdd);
    }

    // target/<profile>/deps/dynamics-… -> target/
    let exe = std::env::current_exe().context("cannot find the bench executable")?;
    let target = exe.ancestors().nth(3).context("unexpected bench executable location")?;
    let dir = target.join("pin_bench");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().context("no workspace root")?;

    let prefix = cmeel_prefix()?;
    let pin_exe = build_pin_bench(root, &dir, &prefix)?;
    let urdf = dir.join("humanoid_right.urdf");
    std::fs::write(&urdf, plant::urdf::write(model)).context("cannot write the URDF")?;
    let states_path = dir.join("states.txt");
    let mut text = format!("{STATES} {n}\n");
    for s in &states {
        for v in [&s.q, &s.qd, &s.qdd, &s.tau] {
            for x in v.iter() {
                write!(text, "{x:?} ").context("format")?;
            }
        }
        text.push('\n');
    }
    std::fs::write(&states_path, text).context("cannot write the states")?;

    let (mut ours, mut pin) = (Times::default(), Times::default());
    let mut pin_out = Value::Null;
    for round in 0..ROUNDS {
        eprintln!("round {}/{ROUNDS} ...", round + 1);
        if round % 2 == 0 {
            time_ours(model, &mut data, &states, &mut ours);
            pin_out = run_pin_bench(&pin_exe, &urdf, &states_path, &mut pin)?;
        } else {
            pin_out = run_pin_bench(&pin_exe, &urdf, &states_path, &mut pin)?;
            time_ours(model, &mut data, &states, &mut ours);
        }
    }

    // The same dynamics was timed: our accelerations against both of Pinocchio's.
    let max_err = |key: &str| -> Result<f64> {
        let theirs = pin_out[key].as_array().with_context(|| format!("pin_bench: no `{key}`"))?;
        ensure!(theirs.len() == ours_qdd.len(), "pin_bench: `{key}` has {} values, expected {}", theirs.len(), ours_qdd.len());
        Ok(theirs.iter().zip(&ours_qdd).map(|(t, o)| (t.as_f64().unwrap_or(f64::NAN) - o).abs()).fold(0.0, f64::max))
    };
    let (err_aba, err_chol) = (max_err("qdd_aba")?, max_err("qdd_cholesky")?);

    println!(
        "\ndynamics of the 17-dof humanoid (right support), {STATES} random states, {ROUNDS} rounds x {BATCHES} batches x {REPS} passes"
    );
    println!(
        "Pinocchio {} (Eigen {}), g++ -O3 -march=native; ours: cargo bench profile",
        pin_out["pinocchio"].as_str().unwrap_or("?"),
        pin_out["eigen"].as_str().unwrap_or("?")
    );
    println!("per call, median µs (range of per-round medians)\n");
    println!("{:<40} {:>22} {:>22} {:>12}", "", "ours", "pinocchio", "ours/pin");
    let rows: [(&str, &[f64], &[f64]); 4] = [
        ("inverse dynamics (rnea)", &ours.rnea, &pin.rnea),
        ("mass matrix (crba)", &ours.crba, &pin.crba),
        ("forward dynamics vs aba", &ours.fd, &pin.aba),
        ("forward dynamics vs crba+nle+cholesky", &ours.fd, &pin.chol),
    ];
    for (name, a, b) in rows {
        let (ma, la, ha) = summary(a);
        let (mb, lb, hb) = summary(b);
        println!(
            "{name:<40} {:>22} {:>22} {:>12.2}",
            format!("{ma:.3} ({la:.3}-{ha:.3})"),
            format!("{mb:.3} ({lb:.3}-{hb:.3})"),
            ma / mb
        );
    }
    println!("\nforward dynamics check, max |qdd ours - pinocchio|: aba {err_aba:.2e}, crba+cholesky {err_chol:.2e}");
    ensure!(
        err_aba <= 1e-8 && err_chol <= 1e-8,
        "our forward dynamics disagree with Pinocchio's: the timings above are not comparable"
    );
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dynamics bench: {e:#}");
            ExitCode::FAILURE
        }
    }
}
