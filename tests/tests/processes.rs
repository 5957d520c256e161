//! The three real processes over iceoryx2: any start order, the lockstep log identical to the
//! in-process runner's, a controller killed mid-walk and replaced, and nothing left in shared
//! memory afterwards.

use std::path::Path;
use std::time::Duration;

use biped_tests::{bin, domain, leftovers, test_dir, Proc};

/// The walking config with a shorter run, edited by `edit`, written to `dir/config.toml`;
/// returns its path.
fn config_with(dir: &Path, max_time: f64, edit: impl FnOnce(&mut biped::RunConfig)) -> String {
    let mut cfg = biped::RunConfig::load("walk").expect("preset");
    cfg.run.max_time = max_time;
    edit(&mut cfg);
    let path = dir.join("config.toml");
    std::fs::write(&path, cfg.to_toml().expect("toml")).expect("write config");
    path.to_string_lossy().into_owned()
}

/// The walking config with a shorter run.
fn config(dir: &Path, max_time: f64) -> String {
    config_with(dir, max_time, |_| {})
}

/// Start the three processes in `order` (`pause` between starts) on `dom`, wait up to
/// `timeout` for the plant to end its run, then stop the others: every exit must be clean.
/// Returns the processes (their stderr kept).
fn run_three(
    tag: &str,
    order: [&str; 3],
    cfg: &str,
    dom: &str,
    dir: &Path,
    pause: Duration,
    timeout: Duration,
) -> Vec<Proc> {
    let mut procs: Vec<Proc> = vec![];
    for (k, p) in order.iter().enumerate() {
        procs.push(start(p, cfg, dom, dir, &[]));
        if k < 2 {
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
    let log = std::fs::read(dir.join("log.csv")).expect("log");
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

fn start(which: &str, cfg: &str, dom: &str, dir: &Path, extra: &[&str]) -> Proc {
    let out = dir.to_string_lossy().into_owned();
    let mut args: Vec<&str> = vec!["run", "--config", cfg, "--domain", dom];
    let own_out = extra.contains(&"--out");
    match which {
        "plant" => args.extend(["--mode", "lockstep", "--out", &out]),
        "controller" if own_out => args.extend(["--psi-wait-ms", "200"]),
        "controller" => args.extend(["--psi-wait-ms", "200", "--out", &out]),
        _ => {}
    }
    args.extend_from_slice(extra);
    Proc::start(which, &bin(which), &args, dir)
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
    std::fs::read(d.join("log.csv")).expect("log")
}

#[test]
fn any_start_order_gives_the_in_process_log_and_leaves_nothing_behind() {
    let base = test_dir("orders");
    let cfg = config(&base, 1.0);
    let reference = in_process_log(&cfg, &base);
    for order in [
        ["plant", "vision", "controller"],
        ["controller", "vision", "plant"],
        ["vision", "controller", "plant"],
    ] {
        let tag = order.join("-");
        let dir = base.join(&tag);
        std::fs::create_dir_all(&dir).expect("dir");
        let dom = domain(&tag[..8]);
        run_three(
            &tag,
            order,
            &cfg,
            &dom,
            &dir,
            Duration::from_millis(300),
            Duration::from_secs(60),
        );
        assert_same_log_and_nothing_left(&tag, &dir, &reference, &dom);
    }
}

#[test]
fn with_psi_from_the_camera_the_three_processes_give_the_in_process_log() {
    let dir = test_dir("vision-source");
    let cfg = config_with(&dir, 1.5, |c| {
        c.vision.source = vision::Source::Vision;
        c.vision.rate_hz = vision::config::CAMERA_RATE_HZ;
    });
    let reference = in_process_log(&cfg, &dir);
    let dom = domain("visn");
    let procs = run_three(
        "vision",
        ["vision", "controller", "plant"],
        &cfg,
        &dom,
        &dir,
        Duration::ZERO,
        Duration::from_secs(120),
    );
    // The vision process rendered and estimated every 5th state (200 Hz), as the runner did.
    let vision = &procs[0];
    assert!(
        vision.stderr().contains("ψ from the camera: 300 frames"),
        "{}",
        vision.stderr()
    );
    assert_same_log_and_nothing_left("vision", &dir, &reference, &dom);
}

#[test]
fn a_killed_controller_is_replaced_mid_walk_and_the_plant_lives_on() {
    let dir = test_dir("swap");
    let cfg = config(&dir, 8.0);
    let dom = domain("swap");
    let mut plant = start("plant", &cfg, &dom, &dir, &[]);
    let _vision = start("vision", &cfg, &dom, &dir, &[]);
    let mut first = start("controller", &cfg, &dom, &dir, &[]);
    // Let it walk a while (the log is flushed every 1000 rows).
    let rows = || {
        std::fs::read_to_string(dir.join("log.csv"))
            .map(|s| s.lines().count())
            .unwrap_or(0)
    };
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
    std::thread::sleep(Duration::from_millis(400));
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
        s["sim_time_s"].as_f64().unwrap_or(0.0) >= 8.0 - 1e-6,
        "the run should go on to the end: {s}"
    );
    assert!(s["fall"].is_null(), "the robot fell after the swap: {s}");
    let stderr = plant.stderr();
    assert!(
        stderr.contains("took over") && stderr.contains("holding the posture"),
        "{stderr}"
    );
}

#[test]
fn the_posture_controller_can_take_over() {
    let dir = test_dir("posture");
    let cfg = config(&dir, 1.0);
    let dom = domain("posture");
    let mut plant = start("plant", &cfg, &dom, &dir, &[]);
    let _vision = start("vision", &cfg, &dom, &dir, &[]);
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
    std::fs::write(&path, "[plant]\nfriction = -1\n[controller]\nkpp = 3\n").expect("write");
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
    use common::ipc::{Participant, WaitStrategy};
    use common::msg::{state_flags, PlantState, TorqueCmd};
    let dir = test_dir("nan");
    let cfg = config(&dir, 0.3);
    let dom = domain("nan");
    let mut plant = start("plant", &cfg, &dom, &dir, &[]);
    // This test is the controller: hold still, but poison every 10th answer.
    let d = common::service::Domain::new(&dom).expect("domain");
    let part = Participant::new(&d, "nan-controller").expect("participant");
    let states = part
        .subscriber::<PlantState>(WaitStrategy::Hybrid {
            spin: Duration::from_micros(20),
        })
        .expect("sub");
    let torques = part.publisher::<TorqueCmd>().expect("pub");
    let (mut sent, mut poisoned) = (0u64, 0u64);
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
        let mut cmd = TorqueCmd {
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
    assert!(
        plant.stderr().contains("not finite") || plant.stderr().contains("non-finite"),
        "{}",
        plant.stderr()
    );
    // The log never shows a non-finite torque: rejected ones were replaced by the fallback.
    let log = std::fs::read_to_string(dir.join("log.csv")).expect("log");
    assert!(
        !log.contains("NaN") && !log.contains("inf"),
        "a rejected torque reached the log"
    );
    assert!(leftovers(&dom).is_empty());
}
