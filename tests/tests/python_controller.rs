//! A controller in another language: the Python example `examples/python/controller.py`
//! (iceoryx2's Python package, PyPI `iceoryx2`) drives the real Rust plant in lockstep.
//!
//! - the Python side's wire contract (layouts, type names, service names and settings,
//!   iceoryx2 prefix) equals the Rust one, field by field;
//! - the plant and the Python controller run a lockstep `paper` run to the end: the plant
//!   saw only the Python controller, applied its torques (no rejection, next to no
//!   fallback), logged every period, and nothing is left in shared memory;
//! - a Python peer with a wrong type name, a wrong size or wrong service settings for the
//!   torque gets a clear error naming the service, and the plant is unaffected (a correct
//!   Python controller then runs it to the end);
//! - SIGTERM stops the Python controller cleanly, releasing its iceoryx2 resources.
//!
//! Needs `BIPED_PYTHON` (the venv of `scripts/pyenv.sh`, which installs `iceoryx2`): the
//! tests fail, never skip, without it.

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use biped_tests::{
    assert_no_leftovers, bin, domain, expect_clean_exit, leftovers, plant_log, python, read_json,
    test_dir, u64_of, wait_for_stderr, workspace_root, Proc,
};
use common::msg::{HeadPose, PlantState, TorqueCmd};
use core::mem::{align_of, offset_of, size_of};
use ipc::service::{Domain, Topic};
use ipc::Qos;
use serde_json::Value;

/// The tests that start processes run one at a time: three of them on this 2-core machine
/// at once would measure the scheduler, not the Python controller.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

fn examples() -> PathBuf {
    workspace_root().join("examples").join("python")
}

fn controller_py() -> String {
    examples().join("controller.py").display().to_string()
}

/// Most fallback periods a healthy Python controller may cost in the 1000-period run.
///
/// In lockstep the plant applies its fallback for a period only when the controller has been
/// silent for `plant.fallback_after` = 50 ms of wall time (before the first answer it waits
/// without limit, so Python's start-up costs nothing). A Python loop answers in well under a
/// millisecond, so the expected count is 0; each fallback period needs a 50 ms stall of the
/// Python process (a GC pause, the host descheduling this VM). 10 periods (1 % of the run)
/// means at least half a second of such stalls, more than the whole run normally takes,
/// while a controller that does not really answer (wrong service, no notify, wrong state_seq)
/// fails the other checks or costs every period after the first.
const MAX_FALLBACK_PERIODS: u64 = 10;

/// The example Python controller (`examples/python/controller.py`) on `dom`, with `extra`
/// arguments.
fn start_python_controller(dir: &std::path::Path, dom: &str, extra: &[&str]) -> Proc {
    let script = controller_py();
    let mut args = vec![script.as_str(), "--domain", dom];
    args.extend_from_slice(extra);
    Proc::start("py-controller", &python(), &args, dir)
}

/// The real plant in lockstep on config `paper`, for `max_time` s, writing into `out`.
fn start_plant(dir: &std::path::Path, dom: &str, max_time: &str, out: &str) -> Proc {
    let args = [
        "run",
        "--config",
        "paper",
        "--mode",
        "lockstep",
        "--domain",
        dom,
        "--max-time",
        max_time,
        "--out",
        out,
    ];
    Proc::start("plant", &bin("plant"), &args, dir)
}

#[test]
fn python_contract_matches_rust() {
    let dom = Domain::new("contract-check").expect("domain");
    let out = std::process::Command::new(python())
        .arg(examples().join("biped_ipc.py"))
        .args(["--contract", dom.as_str()])
        .output()
        .expect("cannot run the Python interpreter of BIPED_PYTHON");
    assert!(
        out.status.success(),
        "biped_ipc.py --contract failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let py: Value = serde_json::from_slice(&out.stdout).expect("contract JSON");
    let rust = biped::cli::contract().expect("contract");
    assert_eq!(py["version"], rust.version);
    assert_eq!(
        py["messages"].as_object().map(|m| m.len()),
        Some(rust.messages.len()),
        "Python messages {:?}",
        py["messages"]
    );
    for (name, m) in &rust.messages {
        let p = &py["messages"][name];
        assert_eq!(p["type_name"], m.type_name, "type name of {name}");
        assert_eq!(p["size"], m.size, "size of {name} as ctypes lays it out");
        assert_eq!(p["align"], m.align, "align of {name}");
        let offsets = p["offsets"].as_object().expect("offsets");
        assert_eq!(
            offsets.len(),
            m.fields.len(),
            "{name}: Python fields {offsets:?}"
        );
        for f in &m.fields {
            assert_eq!(offsets[f.name], f.offset, "offset of {name}.{}", f.name);
        }
    }
    // The layouts the Rust side declares are the ones the compiler lays out.
    assert_eq!(rust.messages["PlantState"].size, size_of::<PlantState>());
    assert_eq!(rust.messages["TorqueCmd"].align, align_of::<TorqueCmd>());
    assert_eq!(
        rust.messages["HeadPose"].fields.last().map(|f| f.offset),
        Some(offset_of!(HeadPose, _reserved))
    );
    assert_eq!(py["node_name_pattern"], rust.node_name_pattern);
    let name = py["node_name"].as_str().expect("node name");
    assert!(
        dom.owns_node(name) && name.starts_with(&format!("{dom}.py-")),
        "{name}"
    );
    for topic in Topic::ALL {
        let key = topic.spec().short;
        let t = &py["topics"][key];
        let q = Qos::of(topic);
        assert_eq!(t["service"], dom.service_name(topic), "{key}");
        assert_eq!(t["event_service"], dom.event_service_name(topic), "{key}");
        assert_eq!(t["message"], topic.spec().message, "{key}");
        assert_eq!(t["history"], q.history, "{key} history");
        assert_eq!(t["buffer"], q.buffer, "{key} buffer");
        assert_eq!(t["max_publishers"], q.max_publishers, "{key}");
        assert_eq!(t["max_subscribers"], q.max_subscribers, "{key}");
        assert_eq!(t["max_nodes"], q.max_nodes, "{key}");
        assert_eq!(t["max_borrowed_samples"], q.max_borrowed_samples, "{key}");
        assert_eq!(
            t["notify"],
            serde_json::to_value(topic.spec().notify).expect("notify settings"),
            "{key} notify settings"
        );
    }
}

#[test]
fn python_controller_drives_the_lockstep_plant() {
    let _serial = serial();
    let t0 = Instant::now();
    let dir = test_dir("python-controller");
    let dom = domain("py");
    let out = dir.join("plant");
    let out_s = out.display().to_string();
    let mut plant = start_plant(&dir, &dom, "1.0", &out_s);
    let mut py = start_python_controller(&dir, &dom, &["--once"]);
    let py_pid = py.pid();

    let status = plant
        .wait_timeout(Duration::from_secs(20))
        .unwrap_or_else(|| {
            panic!(
                "the plant did not finish within 20 s; plant:\n{}\npython:\n{}",
                plant.stderr(),
                py.stderr()
            )
        });
    assert!(
        status.success(),
        "plant exited with {status}:\n{}\npython:\n{}",
        plant.stderr(),
        py.stderr()
    );
    // With --once the controller leaves on the plant's SHUTDOWN state.
    expect_clean_exit(&mut py, Duration::from_secs(5));
    assert!(
        py.stderr().contains("the plant ended the run; answered"),
        "python:\n{}",
        py.stderr()
    );

    let summary = read_json(&out.join("summary.json"));
    let periods = u64_of(&summary, "periods");
    assert_eq!(periods, 1000, "1.0 s at dt = 1 ms, no fall: {summary}");
    assert_eq!(
        summary["controllers"],
        serde_json::json!([py_pid]),
        "the plant must have seen the Python controller (pid {py_pid}) and only it"
    );
    let fallback = u64_of(&summary, "fallback_periods");
    assert!(
        fallback <= MAX_FALLBACK_PERIODS,
        "{fallback} fallback periods (at most {MAX_FALLBACK_PERIODS}): the Python controller \
         did not answer in time; python:\n{}",
        py.stderr()
    );
    assert_eq!(u64_of(&summary, "rejected_torques"), 0, "{summary}");
    assert_eq!(summary["interrupted"], false);
    assert!(summary["error"].is_null(), "{summary}");

    // One log record per period (run.log_every = 1 in `paper`).
    assert_eq!(plant_log(&out).len() as u64, periods, "plant log records");

    let timing = read_json(&out.join("timing_plant.json"));
    let rt = &timing["round_trip"];
    assert!(
        u64_of(rt, "count") >= periods - fallback,
        "every answered period has a matched round trip: {rt}"
    );
    eprintln!(
        "python controller round trip (plant's timing_plant.json): p50 {:.1} µs, p90 {:.1} µs, \
         p99 {:.1} µs; state → python p50 {:.1} µs, torque → plant p50 {:.1} µs; \
         {fallback} fallback periods; {:.2} s wall for the plant",
        rt["p50_us"].as_f64().unwrap_or(f64::NAN),
        rt["p90_us"].as_f64().unwrap_or(f64::NAN),
        rt["p99_us"].as_f64().unwrap_or(f64::NAN),
        timing["state_to_controller"]["p50_us"]
            .as_f64()
            .unwrap_or(f64::NAN),
        timing["torque_to_plant"]["p50_us"]
            .as_f64()
            .unwrap_or(f64::NAN),
        summary["wall_time_s"].as_f64().unwrap_or(f64::NAN),
    );

    assert_no_leftovers(&dom);
    assert!(t0.elapsed() < Duration::from_secs(20), "{:?}", t0.elapsed());
}

/// A Python peer that opens the torque service with a wrong payload or settings.
const WRONG_PEER: &str = r#"
import ctypes, sys
sys.path.insert(0, sys.argv[1])
import biped_ipc as w

domain, variant = sys.argv[2], sys.argv[3]
if variant == "name":      # same layout, another type name (an older wire version)
    class Wrong(ctypes.Structure):
        _fields_ = list(w.TorqueCmd._fields_)
        @staticmethod
        def type_name():
            return "biped::v1::TorqueCmd"
    w.MESSAGE_TYPES["TorqueCmd"] = Wrong
elif variant == "size":    # the right name, one field more
    class Wrong(ctypes.Structure):
        _fields_ = list(w.TorqueCmd._fields_) + [("extra", ctypes.c_double)]
        @staticmethod
        def type_name():
            return w.TorqueCmd.type_name()
    w.MESSAGE_TYPES["TorqueCmd"] = Wrong
else:                      # the right type, a history the service does not offer
    w.TOPICS["torque"]["history"] = 2
part = w.Participant(domain, "wrong-peer")
try:
    part.publisher("torque")
except w.IpcError as e:
    print(f"wrong-peer: {e}", file=sys.stderr)
    sys.exit(3)
finally:
    part.close()
print("wrong-peer: the torque service accepted me", file=sys.stderr)
"#;

#[test]
fn python_peer_with_a_wrong_torque_type_is_refused_and_the_plant_goes_on() {
    let _serial = serial();
    let dir = test_dir("python-wrong-type");
    let dom = domain("pywrong");
    let out = dir.join("plant");
    let out_s = out.display().to_string();
    let mut plant = start_plant(&dir, &dom, "0.5", &out_s);
    // The plant has created the torque service (with the Rust type) once it says this.
    wait_for_stderr(
        &mut plant,
        "waiting for a controller",
        Duration::from_secs(10),
    );
    let service = Domain::new(&dom)
        .expect("domain")
        .service_name(Topic::Torque);
    let examples_s = examples().display().to_string();
    for (variant, expect) in [
        ("name", "IncompatibleTypes"),
        ("size", "IncompatibleTypes"),
        ("history", "DoesNotSupportRequestedMinHistorySize"),
    ] {
        let mut peer = Proc::start(
            &format!("wrong-peer-{variant}"),
            &python(),
            &["-c", WRONG_PEER, &examples_s, &dom, variant],
            &dir,
        );
        let status = peer
            .wait_timeout(Duration::from_secs(10))
            .unwrap_or_else(|| panic!("wrong peer ({variant}) hangs:\n{}", peer.stderr()));
        let err = peer.stderr();
        assert_eq!(
            status.code(),
            Some(3),
            "wrong peer ({variant}) must be refused; stderr:\n{err}"
        );
        assert!(
            err.contains(expect) && err.contains(&service),
            "wrong peer ({variant}): the error must say {expect} and name {service}:\n{err}"
        );
        assert!(
            plant.child.try_wait().expect("try_wait").is_none(),
            "the plant died after the wrong peer ({variant}):\n{}",
            plant.stderr()
        );
    }

    // The plant is unaffected: a correct Python controller now runs it to the end.
    let mut py = start_python_controller(&dir, &dom, &["--once"]);
    let py_pid = py.pid();
    let status = plant
        .wait_timeout(Duration::from_secs(15))
        .unwrap_or_else(|| panic!("plant did not finish:\n{}", plant.stderr()));
    assert!(status.success(), "plant: {status}\n{}", plant.stderr());
    expect_clean_exit(&mut py, Duration::from_secs(5));
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(u64_of(&summary, "periods"), 500, "{summary}");
    assert_eq!(summary["controllers"], serde_json::json!([py_pid]));
    assert_eq!(u64_of(&summary, "rejected_torques"), 0, "{summary}");
    assert!(u64_of(&summary, "fallback_periods") <= MAX_FALLBACK_PERIODS);
    assert!(
        !plant.stderr().contains("error"),
        "plant stderr:\n{}",
        plant.stderr()
    );
    assert_no_leftovers(&dom);
}

#[test]
fn python_controller_stops_cleanly_on_sigterm() {
    let _serial = serial();
    let dir = test_dir("python-sigterm");
    let dom = domain("pyterm");
    let mut py = start_python_controller(&dir, &dom, &[]);
    wait_for_stderr(&mut py, "waiting for the plant", Duration::from_secs(10));
    assert!(
        !leftovers(&dom).is_empty(),
        "the Python node's files must carry the domain's prefix biped_{dom}_"
    );
    py.signal(libc::SIGTERM);
    let status = py
        .wait_timeout(Duration::from_secs(3))
        .unwrap_or_else(|| panic!("SIGTERM did not stop it:\n{}", py.stderr()));
    assert!(status.success(), "{status}\n{}", py.stderr());
    assert!(py.stderr().contains("interrupted"), "{}", py.stderr());
    assert_no_leftovers(&dom);
}
