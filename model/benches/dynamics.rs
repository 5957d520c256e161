//! Our dynamics against Pinocchio's C++, same model, same states, same run.
//!
//! `source scripts/pyenv.sh && cargo bench -p model --bench dynamics`
//!
//! Times [`model::rnea`], [`model::crba`] and [`model::forward_dynamics`] on ~100 random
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
use measure::bench::median;
use model::{crba, forward_dynamics, inverse_dynamics_with_friction, rnea, Data, Humanoid, Model};
use serde_json::Value;

/// Random states (about 100).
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

/// q uniform in [-1, 1] rad, q̇ in [-3, 3] rad/s, q̈ in [-10, 10] rad/s², and τ the torques
/// (Eq. (5), with friction) that produce that q̈, so forward dynamics sees realistic torques
/// and should give q̈ back.
fn random_states(model: &Model, data: &mut Data) -> Result<Vec<State>> {
    let n = model.nq();
    let mut rng = SplitMix64::new(0xBE7C_2024);
    let mut vec = |lo: f64, hi: f64| (0..n).map(|_| rng.range(lo, hi)).collect::<Vec<_>>();
    (0..STATES)
        .map(|k| {
            let (q, qd, qdd) = (vec(-1.0, 1.0), vec(-3.0, 3.0), vec(-10.0, 10.0));
            inverse_dynamics_with_friction(model, data, &q, &qd, &qdd)
                .with_context(|| format!("inverse dynamics, state {k}"))?;
            let tau = data.tau.clone();
            Ok(State { q, qd, qdd, tau })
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
        let _ = black_box(rnea(
            model,
            data,
            black_box(&s.q),
            black_box(&s.qd),
            black_box(&s.qdd),
        ));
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
        .args([
            "-c",
            "import sysconfig; print(sysconfig.get_paths()['purelib'])",
        ])
        .output()
        .with_context(|| format!("cannot run BIPED_PYTHON={}", Path::new(&python).display()))?;
    ensure!(
        out.status.success(),
        "BIPED_PYTHON failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let prefix = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim()).join("cmeel.prefix");
    for (file, package) in [
        ("include/pinocchio/algorithm/rnea.hpp", "pin"),
        ("include/eigen3/Eigen/Core", "cmeel-eigen"),
        (
            "include/urdfdom_headers/urdf_model/model.h",
            "cmeel-urdfdom-headers",
        ),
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
        // The same instruction set as ours (cargo's default target, baseline x86-64: SSE2, no
        // AVX, no FMA), so that the two compilers are compared, not two CPUs' features.
        "-march=x86-64",
        "-mtune=generic",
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
        // The wheel's libraries (the URDF parser fills our Model) are built for baseline x86-64,
        // where Eigen aligns to 16 bytes and frees with plain free(); held at 16 bytes here
        // too, whatever flags are tried (-march=native would make Eigen align to 32/64 and
        // free through its own header: a crash when the library's vectors are freed here).
        "-DEIGEN_MAX_ALIGN_BYTES=16",
        "-DEIGEN_MAX_STATIC_ALIGN_BYTES=16",
        "-DEIGEN_MALLOC_ALREADY_ALIGNED=1",
    ]
    .map(String::from)
    .into();
    args.extend([
        inc("include"),
        inc("include/eigen3"),
        inc("include/urdfdom_headers"),
    ]);
    args.extend([
        source.display().to_string(),
        "-o".into(),
        exe.display().to_string(),
    ]);
    args.extend([
        format!("-L{}", lib.display()),
        format!("-Wl,-rpath,{}", lib.display()),
    ]);
    args.extend(
        [
            "-lpinocchio_parsers",
            "-lpinocchio_default",
            "-lurdfdom_model",
            "-lboost_filesystem",
            "-lboost_serialization",
        ]
        .map(String::from),
    );

    let text = std::fs::read_to_string(&source)
        .with_context(|| format!("cannot read {}", source.display()))?;
    let stamp_path = dir.join("pin_bench.stamp");
    let stamp = format!("g++ {}\n{text}", args.join(" "));
    if exe.is_file() && std::fs::read_to_string(&stamp_path).is_ok_and(|s| s == stamp) {
        return Ok(exe);
    }
    match Command::new("g++").arg("--version").output() {
        Ok(o) if o.status.success() => {}
        _ => bail!("g++ not found: Pinocchio's C++ benchmark needs it (`apt-get install g++`)"),
    }
    eprintln!(
        "compiling {} with g++ -O3 -march=x86-64 (1-4 minutes; cached in {}) ...",
        source.display(),
        dir.display()
    );
    let out = Command::new("g++")
        .args(&args)
        .output()
        .context("cannot run g++")?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = err
            .lines()
            .filter(|l| l.contains("error"))
            .take(20)
            .collect();
        bail!(
            "compiling {} failed:\n{}\n(command: g++ {})",
            source.display(),
            tail.join("\n"),
            args.join(" ")
        );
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
    let v: Value =
        serde_json::from_slice(&result.stdout).context("pin_bench printed invalid JSON")?;
    let nums = |key: &str| -> Result<Vec<f64>> {
        v[key]
            .as_array()
            .with_context(|| format!("pin_bench: no `{key}`"))?
            .iter()
            .map(|x| x.as_f64().context("not a number"))
            .collect()
    };
    out.rnea.extend(nums("rnea_ns")?);
    out.crba.extend(nums("crba_ns")?);
    out.aba.extend(nums("aba_ns")?);
    out.chol.extend(nums("crba_nle_cholesky_ns")?);
    Ok(v)
}

/// One algorithm's per-call times, µs.
struct Summary {
    /// Median over all batches of all rounds.
    median: f64,
    /// Smallest and largest per-round median.
    lo: f64,
    hi: f64,
    /// Fastest batch.
    min: f64,
}

fn summary(v: &[f64]) -> Summary {
    let rounds: Vec<f64> = v
        .chunks(BATCHES)
        .map(|c| median(c.iter().copied()))
        .collect();
    let fold =
        |init: f64, f: fn(f64, f64) -> f64, xs: &[f64]| xs.iter().copied().fold(init, f) / 1e3;
    Summary {
        median: median(v.iter().copied()) / 1e3,
        lo: fold(f64::INFINITY, f64::min, &rounds),
        hi: fold(f64::NEG_INFINITY, f64::max, &rounds),
        min: fold(f64::INFINITY, f64::min, v),
    }
}

fn run() -> Result<()> {
    let humanoid = Humanoid::default_model().context("the shipped model file is invalid")?;
    let model = humanoid.fixed(Side::Right);
    let n = model.nq();
    let mut data = Data::new(model);
    let states = random_states(model, &mut data)?;

    // Our results once, outside timing: no errors, and the accelerations to check against.
    let mut ours_qdd = Vec::with_capacity(STATES * n);
    for (k, s) in states.iter().enumerate() {
        rnea(model, &mut data, &s.q, &s.qd, &s.qdd).with_context(|| format!("rnea, state {k}"))?;
        crba(model, &mut data, &s.q).with_context(|| format!("crba, state {k}"))?;
        forward_dynamics(model, &mut data, &s.q, &s.qd, &s.tau)
            .with_context(|| format!("forward dynamics, state {k}"))?;
        ours_qdd.extend_from_slice(&data.qdd);
    }

    // target/<profile>/deps/dynamics-… -> target/
    let exe = std::env::current_exe().context("cannot find the bench executable")?;
    let target = exe
        .ancestors()
        .nth(3)
        .context("unexpected bench executable location")?;
    let dir = target.join("pin_bench");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .context("no workspace root")?;

    let prefix = cmeel_prefix()?;
    let pin_exe = build_pin_bench(root, &dir, &prefix)?;
    let mut variants = [
        Variant::new(&dir, "as-is", (model.clone(), vec![1.0; n]), &states)?,
        Variant::new(&dir, "aligned", aligned_axes(model), &states)?,
    ];

    let mut ours = Times::default();
    let bar = measure::progress::runs(ROUNDS as u64, "dynamics bench");
    for round in 0..ROUNDS {
        if round % 2 == 0 {
            time_ours(model, &mut data, &states, &mut ours);
        }
        for v in variants.iter_mut() {
            v.out = run_pin_bench(&pin_exe, &v.urdf, &v.states, &mut v.times)?;
        }
        if round % 2 == 1 {
            time_ours(model, &mut data, &states, &mut ours);
        }
        bar.inc(1);
    }
    bar.finish_and_clear();

    // The same dynamics was timed: our accelerations against Pinocchio's, every variant.
    let mut checks = Vec::new();
    for v in &variants {
        for key in ["qdd_aba", "qdd_cholesky"] {
            let theirs = v.out[key]
                .as_array()
                .with_context(|| format!("pin_bench: no `{key}`"))?;
            ensure!(
                theirs.len() == ours_qdd.len(),
                "pin_bench: `{key}` has {} values, expected {}",
                theirs.len(),
                ours_qdd.len()
            );
            let err = theirs
                .iter()
                .zip(&ours_qdd)
                .enumerate()
                .map(|(i, (t, o))| (v.sign[i % n] * t.as_f64().unwrap_or(f64::NAN) - o).abs())
                .fold(0.0, f64::max);
            checks.push((format!("{} {key}", v.label), err));
        }
    }

    let pin_out = &variants[0].out;
    println!(
        "\ndynamics of the 17-dof humanoid (right support), {STATES} random states, \
         {ROUNDS} rounds x {BATCHES} batches x {REPS} passes"
    );
    println!(
        "Pinocchio {} (Eigen {}): g++ -O3 -march=x86-64; ours: the cargo bench profile \
         (no target-cpu): both baseline x86-64, SSE2 without AVX or FMA",
        pin_out["pinocchio"].as_str().unwrap_or("?"),
        pin_out["eigen"].as_str().unwrap_or("?")
    );
    let flipped = variants[1].sign.iter().filter(|s| **s < 0.0).count();
    println!(
        "pin as-is: our URDF as written; Pinocchio models a joint whose axis is minus a coordinate \
         axis ({flipped} of {n} here) as the slower JointModelRevoluteUnaligned"
    );
    println!(
        "pin aligned: the same dynamics with those axes flipped (JointModelRX/RY/RZ), their q and tau negated"
    );
    println!(
        "per call, µs: median over all batches, the range of the per-round medians, and the \
         fastest batch (least disturbed by the other core's load)\n"
    );
    println!(
        "{:<26} {:<10} {:>25} {:>25} {:>8} {:>8}",
        "", "pinocchio", "ours med (rounds) min", "pin med (rounds) min", "ratio", "min rat"
    );
    let [as_is, aligned] = &variants;
    type Pick = fn(&Times) -> &[f64];
    let rows: [(&str, &[f64], Pick); 4] = [
        ("inverse dynamics (rnea)", &ours.rnea, |t| &t.rnea),
        ("mass matrix (crba)", &ours.crba, |t| &t.crba),
        ("forward dyn. vs aba", &ours.fd, |t| &t.aba),
        ("forward dyn. vs crba+chol", &ours.fd, |t| &t.chol),
    ];
    let cell = |s: &Summary| format!("{:.3} ({:.2}-{:.2}) {:.3}", s.median, s.lo, s.hi, s.min);
    for (name, a, pick) in rows {
        let sa = summary(a);
        for (k, v) in [as_is, aligned].into_iter().enumerate() {
            let sb = summary(pick(&v.times));
            println!(
                "{:<26} {:<10} {:>25} {:>25} {:>8.2} {:>8.2}",
                if k == 0 { name } else { "" },
                v.label,
                cell(&sa),
                cell(&sb),
                sa.median / sb.median,
                sa.min / sb.min
            );
        }
    }
    let roundtrip = states
        .iter()
        .flat_map(|s| s.qdd.iter())
        .zip(&ours_qdd)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!("\nforward dynamics check, max |qdd| error over all states (rad/s²):");
    println!("  ours fd(id(qdd)) - qdd  {roundtrip:.2e}");
    for (what, err) in &checks {
        println!("  ours - pin {what:<12} {err:.2e}");
    }
    ensure!(
        checks.iter().all(|(_, e)| *e <= 1e-9),
        "our forward dynamics disagree with Pinocchio's: the timings above are not comparable"
    );
    Ok(())
}

/// One model as Pinocchio is given it: its URDF, the states in its joint signs, its timings.
struct Variant {
    label: &'static str,
    urdf: PathBuf,
    states: PathBuf,
    /// +1, or -1 where the variant's joint turns the other way (its q = -ours).
    sign: Vec<f64>,
    times: Times,
    out: Value,
}

impl Variant {
    fn new(
        dir: &Path,
        label: &'static str,
        (model, sign): (Model, Vec<f64>),
        states: &[State],
    ) -> Result<Self> {
        let urdf = dir.join(format!("humanoid_{label}.urdf"));
        std::fs::write(&urdf, model::urdf::write(&model)).context("cannot write the URDF")?;
        let path = dir.join(format!("states_{label}.txt"));
        let mut text = format!("{} {}\n", states.len(), model.nq());
        for s in states {
            for v in [&s.q, &s.qd, &s.qdd, &s.tau] {
                for (x, g) in v.iter().zip(&sign) {
                    write!(text, "{:?} ", g * x).context("format")?;
                }
            }
            text.push('\n');
        }
        std::fs::write(&path, text).context("cannot write the states")?;
        Ok(Self {
            label,
            urdf,
            states: path,
            sign,
            times: Times::default(),
            out: Value::Null,
        })
    }
}

/// `model` with every joint axis that is minus a coordinate axis flipped to plus it (so that
/// Pinocchio's URDF parser picks its specialised RX/RY/RZ joints), and the per-joint signs
/// (-1 where flipped): the flipped model at -q is the original at q, with -tau.
fn aligned_axes(model: &Model) -> (Model, Vec<f64>) {
    let mut m = model.clone();
    let sign = m
        .joints
        .iter_mut()
        .map(|j| {
            let minus_unit = (0..3).any(|k| j.axis[k] == -1.0) && j.axis.norm() == 1.0;
            if minus_unit {
                j.axis = -j.axis;
                -1.0
            } else {
                1.0
            }
        })
        .collect();
    (m, sign)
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
