//! The real processes over iceoryx2: with ψ from the camera (plant, vision, controller) in all
//! six start orders and with the motion capture (plant, controller) in both, the lockstep log
//! identical to the in-process runner's; a controller or the vision process killed mid-walk
//! and replaced; bad input refused; and nothing left in shared memory afterwards.

use std::path::Path;
use std::time::Duration;

use biped_tests::peer;
use biped_tests::{
    bin, camera, config_with, domain, leftovers, plant_log, plant_log_bytes, read_json, test_dir,
    wait_for_stderr, Proc,
};

/// The walking config with a shorter run.
fn config(dir: &Path, max_time: f64) -> String {
    config_with(dir, max_time, |_| {})
}

/// Start the processes in `order` (`pause` between starts) on `dom`, wait up to `timeout` for
/// the plant to end its run, then stop the others by PID: every exit must be clean (0).
/// Returns the processes (their stderr kept).
fn run_all(
    tag: &str,
    order: &[&str],
    cfg: &str,
    dom: &str,
    dir: &Path,
    pause: Duration,
    timeout: Duration,
) -> Vec<Proc> {
    let mut procs: Vec<Proc> = vec![];
    for (k, p) in order.iter().enumerate() {
        procs.push(start(p, cfg, dom, dir, &[]));
        if k + 1 < order.len() {
            std::thread::sleep(pause);
        }
    }
    let plant = procs.iter_mut().find(|p| p.name == "plant").expect("plant");
    let status = plant
        .wait_timeout(timeout)
        .expect("the plant should finish");
    assert!(status.success(), "{tag}: plant failed: {}", plant.stderr());
    for p in procs.iter_mut() {
        let st = p.stop().expect("stopped");
        assert!(
            st.success(),
            "{tag}: {} exited with {st}: {}",
            p.name,
            p.stderr()
        );
    }
    procs
}

/// The lockstep log in `dir` is `reference` byte for byte, and `dom` left nothing in shared
/// memory.
fn assert_same_log_and_nothing_left(tag: &str, dir: &Path, reference: &[u8], dom: &str) {
    let log = plant_log_bytes(dir);
    assert!(!log.is_empty(), "{tag}: no plant log");
    assert!(
        log == reference,
        "{tag}: the lockstep log differs from the in-process runner's"
    );
    let left = leftovers(dom);
    assert!(
        left.is_empty(),
        "{tag}: shared memory left behind: {left:?}"
    );
}

/// A lockstep plant, a controller waiting for the ψ of each state, or a vision process.
fn start(which: &str, cfg: &str, dom: &str, dir: &Path, extra: &[&str]) -> Proc {
    let mut args: Vec<&str> = match which {
        "plant" => vec!["--mode", "lockstep"],
        "controller" => vec!["--psi-wait-ms", "200"],
        _ => vec![],
    };
    args.extend_from_slice(extra);
    peer(which, cfg, dom, dir, &args)
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary.json"))
        .expect("json")
}

fn in_process_log(cfg: &str, dir: &Path) -> Vec<u8> {
    let d = dir.join("in-process");
    std::fs::create_dir_all(&d).expect("dir");
    let c = biped::RunConfig::load(cfg).expect("config");
    biped::Runner::new(&c)
        .expect("runner")
        .run(Some(&d), |_, _| {})
        .expect("run");
    plant_log_bytes(&d)
}

/// Every permutation of `names`.
fn orders<'a>(names: &[&'a str]) -> Vec<Vec<&'a str>> {
    if names.len() <= 1 {
        return vec![names.to_vec()];
    }
    let mut all = vec![];
    for (i, first) in names.iter().enumerate() {
        let mut rest = names.to_vec();
        rest.remove(i);
        for mut o in orders(&rest) {
            o.insert(0, first);
            all.push(o);
        }
    }
    all
}

#[test]
fn with_the_camera_every_start_order_gives_the_in_process_log() {
    let base = test_dir("orders-camera");
    let cfg = config_with(&base, 0.6, camera);
    let reference = in_process_log(&cfg, &base);
    let all = orders(&["plant", "vision", "controller"]);
    assert_eq!(all.len(), 6);
    for order in all {
        let tag = order.iter().map(|n| &n[..1]).collect::<String>();
        let dir = base.join(&tag);
        std::fs::create_dir_all(&dir).expect("dir");
        let dom = domain(&format!("cam-{tag}"));
        let procs = run_all(
            &tag,
            &order,
            &cfg,
            &dom,
            &dir,
            Duration::from_millis(200),
            Duration::from_secs(120),
        );
        assert_same_log_and_nothing_left(&tag, &dir, &reference, &dom);
        // Every 5th state (200 Hz) became a frame, and every frame a ψ.
        let plant: serde_json::Value = summary(&dir);
        assert_eq!(plant["camera_frames"].as_u64(), Some(120), "{tag}: {plant}");
        let v: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join("summary_vision.json")).expect("vision summary"),
        )
        .expect("json");
        assert_eq!(v["published"].as_u64(), Some(120), "{tag}: {v}");
        assert_eq!(v["stale_frames"].as_u64(), Some(0), "{tag}");
        let vision = procs.iter().find(|p| p.name == "vision").expect("vision");
        assert!(
            !vision.stderr().contains("truth"),
            "{tag}: the vision process must not touch the truth"
        );
    }
}

#[test]
fn with_the_motion_capture_both_start_orders_give_the_in_process_log() {
    let base = test_dir("orders-mocap");
    let cfg = config(&base, 1.0);
    let reference = in_process_log(&cfg, &base);
    for order in orders(&["plant", "controller"]) {
        let tag = order.iter().map(|n| &n[..1]).collect::<String>();
        let dir = base.join(&tag);
        std::fs::create_dir_all(&dir).expect("dir");
        let dom = domain(&format!("mocap-{tag}"));
        run_all(
            &tag,
            &order,
            &cfg,
            &dom,
            &dir,
            Duration::from_millis(300),
            Duration::from_secs(60),
        );
        assert_same_log_and_nothing_left(&tag, &dir, &reference, &dom);
        let s = summary(&dir);
        assert_eq!(s["mocap_poses"].as_u64(), Some(1000), "{tag}: {s}");
        assert_eq!(s["camera_frames"].as_u64(), Some(0), "{tag}: {s}");
    }
}

#[test]
fn the_vision_process_reads_nothing_of_the_plants_camera_section() {
    // A config without `[camera]` at all: the vision process takes the camera's calibration
    // from the frames, so it starts, says it waits for them, and stops cleanly.
    let dir = test_dir("vision-no-camera");
    let cfg = config(&dir, 1.0);
    let text = std::fs::read_to_string(&cfg).expect("config");
    let mut table: toml::Table = text.parse().expect("TOML");
    assert!(
        table.remove("camera").is_some(),
        "the config has a [camera]"
    );
    std::fs::write(&cfg, toml::to_string(&table).expect("TOML")).expect("write");
    let dom = domain("vnocam");
    let mut v = start("vision", &cfg, &dom, &dir, &[]);
    wait_for_stderr(&mut v, "waiting for the plant", Duration::from_secs(20));
    v.signal(libc::SIGTERM);
    let st = v.wait_timeout(Duration::from_secs(5)).expect("stops");
    assert_eq!(st.code(), Some(0), "{}", v.stderr());
    assert!(!v.stderr().contains("error"), "{}", v.stderr());
}

/// What a vision swap left: the test's directory, the plant's summary, and the second vision
/// process's `summary_vision.json` and stderr.
struct VisionSwap {
    dir: biped_tests::TestDir,
    cfg: String,
    plant: serde_json::Value,
    second: serde_json::Value,
    second_stderr: String,
}

/// A lockstep walk of `max_time` s with ψ from the camera; the vision process SIGKILLed once
/// the plant has logged `kill_at` periods, and a new one started 300 ms later on the same
/// domain. Checks that the walk ends without a fall and leaves nothing in shared memory.
fn vision_swap(tag: &str, max_time: f64, kill_at: usize) -> VisionSwap {
    let dir = test_dir(tag);
    let cfg = config_with(&dir, max_time, camera);
    let dom = domain(tag);
    let mut plant = start("plant", &cfg, &dom, &dir, &[]);
    let first_dir = dir.join("vision1");
    std::fs::create_dir_all(&first_dir).expect("dir");
    let out1 = first_dir.to_string_lossy().into_owned();
    let mut first = start("vision", &cfg, &dom, &dir, &["--out", &out1]);
    let mut ctl = start("controller", &cfg, &dom, &dir, &[]);
    let rows = || plant_log(&dir).len();
    let t0 = std::time::Instant::now();
    while rows() < kill_at && t0.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        rows() >= kill_at,
        "the walk did not get to {kill_at} periods: {}",
        plant.stderr()
    );
    first.signal(libc::SIGKILL);
    let _ = first.wait_timeout(Duration::from_secs(5));
    std::thread::sleep(Duration::from_millis(300));
    let second_dir = dir.join("vision2");
    std::fs::create_dir_all(&second_dir).expect("dir");
    let out2 = second_dir.to_string_lossy().into_owned();
    let mut second = start("vision", &cfg, &dom, &dir, &["--out", &out2]);
    let status = plant
        .wait_timeout(Duration::from_secs(240))
        .expect("the plant should finish");
    assert!(status.success(), "plant failed: {}", plant.stderr());
    let _ = second.stop();
    let _ = ctl.stop();
    let s = summary(&dir);
    assert!(
        s["fall"].is_null(),
        "the robot fell across the vision swap: {s}\n{}",
        second.stderr()
    );
    assert!(
        s["sim_time_s"].as_f64().unwrap_or(0.0) >= max_time - 1e-6,
        "{s}"
    );
    assert!(
        leftovers(&dom).is_empty() || {
            std::thread::sleep(Duration::from_millis(500));
            leftovers(&dom).is_empty()
        }
    );
    VisionSwap {
        second: read_json(&second_dir.join("summary_vision.json")),
        second_stderr: second.stderr(),
        dir,
        cfg,
        plant: s,
    }
}

#[test]
fn the_vision_process_killed_mid_walk_is_replaced_and_the_walk_goes_on() {
    // The plant's log reaches the file a chunk every 2 s of wall time, so the kill lands at
    // the first chunk holding 2000 periods: 2 s into a lockstep run, 3 to 10 s of simulated
    // time at 1.5 to 5 times real time; 14 s leaves the new vision process the rest.
    let swap = vision_swap("vswap", 14.0, 2000);
    // The new vision process served the rest of the walk with valid ψ.
    assert!(
        swap.second["valid"].as_u64().unwrap_or(0) >= 100,
        "{}",
        swap.second
    );
    // The controller bridged the gap on the last ψ (its gate), not on a fallback: states
    // went out without the ψ they waited for, answered with a ψ older than one frame.
    let ctl_summary = read_json(&swap.dir.join("summary_controller.json"));
    assert!(
        ctl_summary["without_fresh_psi"].as_u64().unwrap_or(0) > 0,
        "no state went without its ψ across the swap: {ctl_summary}"
    );
    let psi = read_json(&swap.dir.join("psi_controller.json"));
    let max_age = psi["max_age_s"].as_f64().unwrap_or(0.0);
    assert!(
        max_age > 0.005,
        "ψ never older than one camera frame (5 ms) across the swap: {psi}"
    );
    assert_eq!(
        swap.plant["fallback_periods"].as_u64(),
        Some(0),
        "{}",
        swap.plant
    );
}

#[test]
fn a_vision_process_started_far_along_the_course_resumes_at_the_saved_psi() {
    // Killed 18 s into the walk, several metres on: farther than half the course's period of
    // repeating marker codes (4.5 m), where a search from the run's starting place can lock
    // onto the wrong period or find nothing.
    let kill_t = 18.0;
    let swap = vision_swap("vfar", 30.0, (kill_t * 1000.0) as usize);
    assert_eq!(swap.second["resumed"].as_u64(), Some(1), "{}", swap.second);
    assert!(
        swap.second_stderr
            .contains("the search starts at the ψ saved at"),
        "{}",
        swap.second_stderr
    );
    // Every valid ψ of the new process is where the head truly is: millimetres, not a
    // course period, away.
    let rec = logbook::Recording::read(&swap.dir.join("run.mcap")).expect("run.mcap");
    let names = plant::record::topic::NAMES;
    let truth: std::collections::HashMap<u64, plant::eval::Truth> = rec
        .messages::<plant::eval::Truth>(names[plant::record::topic::TRUTH])
        .map(|t| (t.seq, t))
        .collect();
    let w_t_r = ipc::config::ConfigFile::load(&swap.cfg)
        .expect("config")
        .scene
        .target_pose();
    let head_x0 = truth
        .values()
        .min_by_key(|t| t.seq)
        .expect("truth")
        .head_position[0];
    let mut errors: Vec<f64> = rec
        .messages::<common::msg::HeadPose>(names[plant::record::topic::PSI])
        .filter(|p| p.valid != 0 && p.t_sim_capture > kill_t + 0.2)
        .filter_map(|p| {
            let t = truth.get(&p.state_seq)?;
            let h = common::msg::pose_from_wire(t.head_position, t.head_orientation);
            Some(vision::psi_error(&p, &(w_t_r.inverse() * h)).0)
        })
        .collect();
    errors.sort_by(f64::total_cmp);
    assert!(
        errors.len() >= 1000,
        "{} valid ψ after the swap",
        errors.len()
    );
    let p95 = errors[errors.len() * 95 / 100];
    assert!(p95 < 0.01, "ψ error p95 {p95} m after the swap");
    // Far enough along for the test to mean something, and the walk went on after.
    let log = plant_log(&swap.dir);
    let at = |t: f64| log.iter().find(|r| r.t >= t).expect("record");
    let (k, end) = (at(kill_t), log.last().expect("record"));
    assert!(
        k.head[0] - head_x0 > 2.5,
        "only {} m along at the kill",
        k.head[0] - head_x0
    );
    assert!(
        end.switches >= k.switches + 8,
        "{} support switches after the swap",
        end.switches - k.switches
    );
}

#[test]
fn a_killed_controller_is_replaced_mid_walk_and_the_plant_lives_on() {
    let dir = test_dir("swap");
    // Long enough that the kill lands mid-walk however fast the lockstep runs.
    let cfg = config(&dir, 20.0);
    let dom = domain("swap");
    let mut plant = start("plant", &cfg, &dom, &dir, &[]);
    let mut first = start("controller", &cfg, &dom, &dir, &[]);
    // Let it walk a while (the log reaches the file at least every 2 s).
    let rows = || plant_log(&dir).len();
    let t0 = std::time::Instant::now();
    while rows() < 3000 && t0.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        rows() >= 3000,
        "the walk did not get going: {}",
        plant.stderr()
    );
    first.signal(libc::SIGKILL);
    let _ = first.wait_timeout(Duration::from_secs(5));
    // Longer than `plant.lockstep_patience` (1 s): the fallback holds the robot until the new
    // controller answers, and its walk starts from standing (a new walk taking over mid-step
    // with no fallback between does not always keep its feet: docs/fallback.md, the 0 s gaps).
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        plant.child.try_wait().expect("poll").is_none(),
        "the plant died with its controller: {}",
        plant.stderr()
    );
    let second_dir = dir.join("second");
    std::fs::create_dir_all(&second_dir).expect("dir");
    let out2 = second_dir.to_string_lossy().into_owned();
    let mut second = start("controller", &cfg, &dom, &dir, &["--out", &out2]);
    let status = plant
        .wait_timeout(Duration::from_secs(90))
        .expect("the plant should finish");
    assert!(status.success(), "plant failed: {}", plant.stderr());
    second.stop();
    let s = summary(&dir);
    let ids = s["controllers"].as_array().expect("ids").len();
    assert_eq!(ids, 2, "two controllers should have driven the plant: {s}");
    assert!(
        s["fallback_entries"].as_u64() >= Some(1),
        "the silence should have been noticed: {s}"
    );
    assert!(s["fallback_periods"].as_u64().unwrap_or(0) >= 2, "{s}");
    assert!(
        s["sim_time_s"].as_f64().unwrap_or(0.0) >= 20.0 - 1e-6,
        "the run should go on to the end: {s}"
    );
    assert!(s["fall"].is_null(), "the robot fell after the swap: {s}");
    let stderr = plant.stderr();
    assert!(
        stderr.contains("took over") && stderr.contains("the fallback holds the robot"),
        "{stderr}"
    );
}

#[test]
fn the_posture_controller_can_take_over() {
    let dir = test_dir("posture");
    let cfg = config(&dir, 1.0);
    let dom = domain("posture");
    let mut plant = start("plant", &cfg, &dom, &dir, &[]);
    let mut ctl = start("controller", &cfg, &dom, &dir, &["--law", "posture"]);
    let status = plant.wait_timeout(Duration::from_secs(60)).expect("finish");
    assert!(status.success(), "{}", plant.stderr());
    ctl.stop();
    let s = summary(&dir);
    assert_eq!(s["rejected_torques"].as_u64(), Some(0));
    assert_eq!(s["controllers"].as_array().map(Vec::len), Some(1));
}

#[test]
fn a_bad_config_or_domain_is_refused_by_every_process() {
    let dir = test_dir("badcfg");
    let path = dir.join("bad.toml");
    std::fs::write(&path, "[plant]\nfriction = -1\n[controller.vla]\nkpp = 3\n").expect("write");
    let p = path.to_string_lossy().into_owned();
    for (which, needle) in [
        ("plant", "plant.friction"),
        ("controller", "unknown field `kpp`"),
    ] {
        let mut proc = Proc::start(
            which,
            &bin(which),
            &["run", "--config", &p, "--domain", &domain("bad")],
            &dir,
        );
        let st = proc.wait_timeout(Duration::from_secs(10)).expect("exits");
        assert_eq!(st.code(), Some(1), "{which}");
        assert!(proc.stderr().contains(needle), "{which}: {}", proc.stderr());
    }
    let mut proc = Proc::start(
        "plant",
        &bin("plant"),
        &["run", "--domain", "bad/domain"],
        &dir,
    );
    let st = proc.wait_timeout(Duration::from_secs(10)).expect("exits");
    assert_eq!(st.code(), Some(1));
    assert!(proc.stderr().contains("--domain"), "{}", proc.stderr());
}

#[test]
fn torques_with_nan_or_inf_are_rejected_counted_and_never_integrated() {
    use common::msg::{state_flags, PlantState, TorqueCmd};
    use ipc::{Participant, WaitStrategy};
    let dir = test_dir("nan");
    let cfg = config(&dir, 0.3);
    let dom = domain("nan");
    let mut plant = start("plant", &cfg, &dom, &dir, &[]);
    // This test is the controller: hold still, but poison every 10th answer.
    let d = ipc::service::Domain::new(&dom).expect("domain");
    let part = Participant::new(&d, "nan-controller").expect("participant");
    let states = part
        .subscriber::<PlantState>(WaitStrategy::Hybrid {
            spin: Duration::from_micros(20),
        })
        .expect("sub");
    let torques = part.publisher::<TorqueCmd>().expect("pub");
    let (mut sent, mut poisoned, mut flagged) = (0u64, 0u64, 0u64);
    let t0 = std::time::Instant::now();
    while t0.elapsed() < Duration::from_secs(60) {
        let Some(s) = states.wait(Duration::from_millis(100)).expect("wait") else {
            if plant.child.try_wait().expect("poll").is_some() {
                break;
            }
            continue;
        };
        if s.flags & state_flags::SHUTDOWN != 0 {
            break;
        }
        if s.flags & state_flags::TORQUE_REJECTED != 0 {
            flagged += 1;
        }
        let mut cmd = TorqueCmd {
            run_id: s.run_id,
            seq: sent,
            state_seq: s.seq,
            controller_id: 4242,
            ..TorqueCmd::default()
        };
        if s.seq % 10 == 5 {
            cmd.tau[3 + (s.seq as usize / 10) % 10] = if s.seq % 20 == 5 {
                f64::NAN
            } else {
                f64::INFINITY
            };
            poisoned += 1;
        }
        torques.publish(&cmd).expect("publish");
        sent += 1;
    }
    let status = plant
        .wait_timeout(Duration::from_secs(30))
        .expect("plant finishes");
    assert!(status.success(), "{}", plant.stderr());
    drop((states, torques, part));
    let s = summary(&dir);
    assert!(poisoned >= 20, "only {poisoned} poisoned torques were sent");
    assert_eq!(s["rejected_torques"].as_u64(), Some(poisoned), "{s}");
    // The state after each rejected torque says so (the last one's state may be the
    // SHUTDOWN state, which the loop above stops at).
    assert!(
        flagged + 1 >= poisoned && flagged <= poisoned,
        "{flagged} flagged of {poisoned}"
    );
    assert!(
        plant.stderr().contains("not finite") || plant.stderr().contains("non-finite"),
        "{}",
        plant.stderr()
    );
    // The log never shows a non-finite torque: rejected ones were replaced by the fallback.
    let log = plant_log(&dir);
    assert!(!log.is_empty(), "no plant log");
    assert!(
        log.iter().all(|r| r.tau.iter().all(|t| t.is_finite())),
        "a rejected torque reached the log"
    );
    assert!(leftovers(&dom).is_empty());
}

#[test]
fn every_process_stops_cleanly_on_sigterm_while_it_waits_for_its_peers() {
    let dir = test_dir("sigterm-waiting");
    let cfg = config_with(&dir, 1.0, camera);
    for which in ["plant", "vision", "controller"] {
        let dom = domain(&format!("term-{which}"));
        let mut p = start(which, &cfg, &dom, &dir, &[]);
        // Each says what it waits for (its peers are not there), at its first wait.
        wait_for_stderr(&mut p, "waiting for", Duration::from_secs(20));
        p.signal(libc::SIGTERM);
        let st = p
            .wait_timeout(Duration::from_secs(5))
            .unwrap_or_else(|| panic!("{which} ignored SIGTERM: {}", p.stderr()));
        assert_eq!(st.code(), Some(0), "{which}: {}", p.stderr());
        assert!(!p.stderr().contains("error"), "{which}: {}", p.stderr());
        let t0 = std::time::Instant::now();
        while !leftovers(&dom).is_empty() && t0.elapsed() < Duration::from_secs(2) {
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(leftovers(&dom).is_empty(), "{which}: {:?}", leftovers(&dom));
    }
}

#[test]
fn controller_and_vision_outlive_a_killed_plant_and_serve_the_next_run() {
    let dir = test_dir("plant-restart");
    let cfg = config_with(&dir, 0.6, camera);
    let dom = domain("prestart");
    let vision_dir = dir.join("vision");
    let ctl_dir = dir.join("controller");
    for d in [&vision_dir, &ctl_dir] {
        std::fs::create_dir_all(d).expect("dir");
    }
    let (vo, co) = (
        vision_dir.to_string_lossy().into_owned(),
        ctl_dir.to_string_lossy().into_owned(),
    );
    let mut vision = start("vision", &cfg, &dom, &dir, &["--out", &vo]);
    let mut ctl = start("controller", &cfg, &dom, &dir, &["--out", &co]);
    // The first plant run is killed mid-walk.
    let first = dir.join("first");
    std::fs::create_dir_all(&first).expect("dir");
    let mut plant = start("plant", &cfg, &dom, &first, &[]);
    let rows = || plant_log(&first).len();
    let t0 = std::time::Instant::now();
    while rows() < 200 && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        rows() >= 200,
        "the first run did not get going: {}",
        plant.stderr()
    );
    plant.signal(libc::SIGKILL);
    let _ = plant.wait_timeout(Duration::from_secs(5));
    std::thread::sleep(Duration::from_millis(500));
    for p in [&mut vision, &mut ctl] {
        assert!(
            p.child.try_wait().expect("poll").is_none(),
            "{} died with the plant: {}",
            p.name,
            p.stderr()
        );
    }
    // A second plant run on the same domain, served by the same processes.
    let second = dir.join("second");
    std::fs::create_dir_all(&second).expect("dir");
    let mut plant2 = start("plant", &cfg, &dom, &second, &[]);
    let st = plant2
        .wait_timeout(Duration::from_secs(120))
        .expect("the second run should finish");
    assert!(st.success(), "{}", plant2.stderr());
    let s = summary(&second);
    assert!(s["fall"].is_null(), "{s}");
    assert_eq!(s["fallback_periods"].as_u64(), Some(0), "{s}");
    assert_eq!(s["camera_frames"].as_u64(), Some(120), "{s}");
    assert!(ctl.stderr().contains("a new plant run"), "{}", ctl.stderr());
    assert!(
        vision.stderr().contains("a new plant run"),
        "{}",
        vision.stderr()
    );
    for p in [&mut vision, &mut ctl] {
        let st = p.stop().expect("stopped");
        assert_eq!(st.code(), Some(0), "{}: {}", p.name, p.stderr());
    }
    let v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(vision_dir.join("summary_vision.json")).expect("summary"),
    )
    .expect("json");
    assert_eq!(v["runs"].as_u64(), Some(2), "{v}");
    // The killed plant's nodes were cleaned up by the next to join its domain (the second
    // plant), and the rest left cleanly.
    let t0 = std::time::Instant::now();
    while !leftovers(&dom).is_empty() && t0.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(leftovers(&dom).is_empty(), "{:?}", leftovers(&dom));
}
