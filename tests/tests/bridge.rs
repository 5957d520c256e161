//! Two iceoryx2 domains joined only by two `bridge` processes over Zenoh: the plant on domain
//! A, vision and the controller on domain B. In lockstep the plant's log is byte for byte the
//! one-domain run's and the in-process runner's; in real time a bridge killed mid-run is
//! covered by the plant's fallback and the run goes on when it is back; and the same over two
//! network namespaces joined by a veth pair ("two hosts"). Every process is stopped by PID and
//! nothing is left in shared memory.

use std::path::Path;
use std::time::Duration;

use biped_tests::{
    assert_no_leftovers, bin, camera, config_with, domain, plant_log, plant_log_bytes, read_json,
    test_dir, u64_of, wait_for_stderr, Proc,
};

/// A free TCP port on loopback (bound, read, released).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// How a process is started: directly, or inside a network namespace.
#[derive(Clone, Copy)]
enum Host<'a> {
    Here,
    Netns(&'a str),
}

fn spawn(host: Host, name: &str, which: &str, args: &[&str], dir: &Path) -> Proc {
    match host {
        Host::Here => Proc::start(name, &bin(which), args, dir),
        Host::Netns(ns) => {
            let program = bin(which);
            let program = program.to_string_lossy().into_owned();
            let mut all = vec!["netns", "exec", ns, program.as_str()];
            all.extend_from_slice(args);
            // `ip netns exec` execs the program: the PID is the program's.
            Proc::start(name, Path::new("ip"), &all, dir)
        }
    }
}

fn bridge(host: Host, name: &str, dom: &str, how: &str, endpoint: &str, dir: &Path) -> Proc {
    let out = dir.to_string_lossy().into_owned();
    spawn(
        host,
        name,
        "bridge",
        &["run", "--domain", dom, how, endpoint, "--out", &out],
        dir,
    )
}

fn peer(host: Host, which: &str, cfg: &str, dom: &str, dir: &Path, extra: &[&str]) -> Proc {
    let out = dir.to_string_lossy().into_owned();
    let mut args = vec!["run", "--config", cfg, "--domain", dom, "--out", &out];
    args.extend_from_slice(extra);
    spawn(host, which, which, &args, dir)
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

/// Waits for `plant` to end its run (exit 0), then stops `others` by PID: each must exit 0.
fn finish(plant: &mut Proc, others: &mut [Proc], timeout: Duration) {
    let status = plant.wait_timeout(timeout).unwrap_or_else(|| {
        panic!(
            "the plant did not finish within {timeout:?}: {}",
            plant.stderr()
        )
    });
    assert!(status.success(), "plant failed: {}", plant.stderr());
    for p in others.iter_mut() {
        let st = p.stop().expect("stopped");
        assert!(st.success(), "{} exited with {st}: {}", p.name, p.stderr());
        assert!(
            !p.stderr().contains("panicked"),
            "{}: {}",
            p.name,
            p.stderr()
        );
    }
}

/// The lockstep run with ψ from the camera: plant on A; vision, controller on B; two bridges.
/// Returns the plant's log.
fn lockstep_across(
    hosts: [Host; 2],
    endpoint_a: &str,
    endpoint_b: &str,
    cfg: &str,
    dir: &Path,
) -> Vec<u8> {
    let (dir_a, dir_b) = (dir.join("a"), dir.join("b"));
    for d in [&dir_a, &dir_b] {
        std::fs::create_dir_all(d).expect("dir");
    }
    let (dom_a, dom_b) = (domain("brA"), domain("brB"));
    let mut others = vec![
        bridge(hosts[0], "bridge-a", &dom_a, "--listen", endpoint_a, &dir_a),
        bridge(
            hosts[1],
            "bridge-b",
            &dom_b,
            "--connect",
            endpoint_b,
            &dir_b,
        ),
        peer(hosts[1], "vision", cfg, &dom_b, &dir_b, &[]),
        peer(
            hosts[1],
            "controller",
            cfg,
            &dom_b,
            &dir_b,
            &["--psi-wait-ms", "200"],
        ),
    ];
    let mut plant = peer(
        hosts[0],
        "plant",
        cfg,
        &dom_a,
        &dir_a,
        &["--mode", "lockstep"],
    );
    finish(&mut plant, &mut others, Duration::from_secs(180));
    assert_no_leftovers(&dom_a);
    assert_no_leftovers(&dom_b);
    let s = read_json(&dir_a.join("summary.json"));
    assert_eq!(u64_of(&s, "camera_frames"), 120, "{s}");
    assert_eq!(u64_of(&s, "fallback_periods"), 0, "{s}");
    let v = read_json(&dir_b.join("summary_vision.json"));
    assert_eq!(
        u64_of(&v, "published"),
        120,
        "every frame crossed and became a ψ: {v}"
    );
    // The hops the bridges saw: states and frames out of A, torques and ψ back.
    let ta = read_json(&dir_a.join("timing_bridge.json"));
    let tb = read_json(&dir_b.join("timing_bridge.json"));
    for (t, hops) in [
        (
            &ta,
            &[
                "state_to_bridge",
                "image_to_bridge",
                "torque_across_link",
                "psi_across_link",
                "controller_round_trip",
            ] as &[&str],
        ),
        (
            &tb,
            &[
                "state_across_link",
                "image_across_link",
                "torque_to_bridge",
                "psi_to_bridge",
            ] as &[&str],
        ),
    ] {
        for h in hops {
            assert!(t[h]["count"].as_u64().unwrap_or(0) > 0, "{h} missing: {t}");
        }
    }
    plant_log_bytes(&dir_a)
}

#[test]
fn lockstep_across_two_bridges_gives_the_one_domain_and_in_process_log() {
    let dir = test_dir("bridge-lockstep");
    let cfg = config_with(&dir, 0.6, camera);
    let reference = in_process_log(&cfg, &dir);
    // The same config on one domain.
    let one = dir.join("one");
    std::fs::create_dir_all(&one).expect("dir");
    let dom = domain("br1");
    let mut others = vec![
        peer(Host::Here, "vision", &cfg, &dom, &one, &[]),
        peer(
            Host::Here,
            "controller",
            &cfg,
            &dom,
            &one,
            &["--psi-wait-ms", "200"],
        ),
    ];
    let mut plant = peer(
        Host::Here,
        "plant",
        &cfg,
        &dom,
        &one,
        &["--mode", "lockstep"],
    );
    finish(&mut plant, &mut others, Duration::from_secs(120));
    let one_domain = plant_log_bytes(&one);
    assert!(!one_domain.is_empty());
    assert!(
        one_domain == reference,
        "one domain differs from in-process"
    );
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let across = lockstep_across(
        [Host::Here; 2],
        &endpoint,
        &endpoint,
        &cfg,
        &dir.join("two"),
    );
    assert!(
        across == one_domain,
        "the lockstep log across the bridges differs from the one-domain run's"
    );
}

#[test]
fn a_bridge_killed_in_real_time_is_covered_by_the_fallback_and_the_run_goes_on() {
    let dir = test_dir("bridge-realtime");
    // The plant's fallback hands the robot back once it stands at rest, or after 2 s of
    // settling: the controller drives again within the run whatever the gait did at the cut.
    let cfg = config_with(&dir, 6.0, |c| c.plant.settle_limit = 2.0);
    let (dir_a, dir_b) = (dir.join("a"), dir.join("b"));
    for d in [&dir_a, &dir_b] {
        std::fs::create_dir_all(d).expect("dir");
    }
    let (dom_a, dom_b) = (domain("rtA"), domain("rtB"));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut bridge_a = bridge(
        Host::Here,
        "bridge-a",
        &dom_a,
        "--listen",
        &endpoint,
        &dir_a,
    );
    let mut bridge_b = bridge(
        Host::Here,
        "bridge-b",
        &dom_b,
        "--connect",
        &endpoint,
        &dir_b,
    );
    let controller = peer(Host::Here, "controller", &cfg, &dom_b, &dir_b, &[]);
    let mut plant = peer(
        Host::Here,
        "plant",
        &cfg,
        &dom_a,
        &dir_a,
        &["--mode", "realtime"],
    );
    // Let it walk 1.5 s of the 6 s (real time: wall time is simulated time), then cut the
    // link: kill bridge B, start it again as soon as bridge A has seen the link go. (The log
    // on disk grows by chunks, so it cannot time the cut; it tells where the cut fell.)
    wait_for_stderr(&mut plant, "controller answered", Duration::from_secs(60));
    std::thread::sleep(Duration::from_millis(1500));
    bridge_b.signal(libc::SIGKILL);
    let cut_at = plant_log(&dir_a).len() as u64;
    let _ = bridge_b.wait_timeout(Duration::from_secs(5));
    wait_for_stderr(&mut bridge_a, "the link is down", Duration::from_secs(5));
    let dir_b2 = dir_b.join("again");
    std::fs::create_dir_all(&dir_b2).expect("dir");
    let bridge_b2 = bridge(
        Host::Here,
        "bridge-b2",
        &dom_b,
        "--connect",
        &endpoint,
        &dir_b2,
    );
    let mut others = vec![bridge_a, bridge_b2, controller];
    finish(&mut plant, &mut others, Duration::from_secs(60));
    assert_no_leftovers(&dom_a);
    assert_no_leftovers(&dom_b);
    let s = read_json(&dir_a.join("summary.json"));
    assert!(
        u64_of(&s, "fallback_entries") >= 1,
        "the silence was not noticed: {s}"
    );
    let periods = u64_of(&s, "periods");
    let covered = u64_of(&s, "fallback_periods");
    // The cut lasts as long as the bridge takes to see the link down and be restarted: a few
    // to a few hundred periods beyond the 50 ms the last torque stays in force.
    assert!(covered >= 1, "the fallback covered the cut: {s}");
    // The run goes on: the controller drives again once the link is back, for at least half
    // a second (a fall after the cut ends the walk: reported, and a failure if it comes
    // sooner).
    let log = plant_log(&dir_a);
    assert_eq!(log.len() as u64, periods, "every period logged: {s}");
    let last_fallback = log.iter().rposition(|r| r.fallback != 0).unwrap_or(0);
    assert!(
        last_fallback as u64 >= cut_at,
        "the fallback drove before the cut at period {cut_at} only: {s}"
    );
    let after = log.len() - 1 - last_fallback;
    assert!(
        after >= 500,
        "the controller drove {after} periods after the fallback handed back (cut at period \
         {cut_at}): {s}"
    );
    assert!(s["error"].is_null() && s["interrupted"] == false, "{s}");
    assert_eq!(
        s["controllers"].as_array().map(Vec::len),
        Some(1),
        "one controller: {s}"
    );
    // The remote controller's latency, on the plant's one clock, and the bridge's hops.
    let ta = read_json(&dir_a.join("timing_bridge.json"));
    for hop in [
        "controller_round_trip",
        "torque_across_link",
        "state_to_bridge",
    ] {
        assert!(ta[hop]["count"].as_u64().unwrap_or(0) > 1000, "{hop}: {ta}");
    }
    eprintln!(
        "link cut at period {cut_at}: fallback entries {}, periods {covered} of {periods}, \
         fall {}; controller round trip p50 {} µs, p99 {} µs; across the link: state p50 {} µs \
         (bridge B), torque p50 {} µs",
        s["fallback_entries"],
        s["fall"],
        ta["controller_round_trip"]["p50_us"],
        ta["controller_round_trip"]["p99_us"],
        read_json(&dir_b2.join("timing_bridge.json"))["state_across_link"]["p50_us"],
        ta["torque_across_link"]["p50_us"],
    );
    let a = &others[0];
    assert!(
        a.stderr().contains("the peer is connected"),
        "{}",
        a.stderr()
    );
}

/// Two network namespaces joined by a veth pair, removed on drop.
struct Netns {
    names: [String; 2],
}

impl Netns {
    /// `None` (and why) where namespaces cannot be made.
    fn create(tag: &str) -> Result<(Self, [String; 2]), String> {
        let id = std::process::id() % 10_000;
        let names = [format!("bra{tag}{id}"), format!("brb{tag}{id}")];
        let veth = [format!("vba{id}"), format!("vbb{id}")];
        let ns = Netns {
            names: names.clone(),
        };
        let subnet = 10 + id % 200;
        let addrs = [format!("10.213.{subnet}.1"), format!("10.213.{subnet}.2")];
        let run = |args: &[&str]| -> Result<(), String> {
            let out = std::process::Command::new("ip")
                .args(args)
                .output()
                .map_err(|e| format!("ip {}: {e}", args.join(" ")))?;
            if out.status.success() {
                Ok(())
            } else {
                Err(format!(
                    "ip {}: {}",
                    args.join(" "),
                    String::from_utf8_lossy(&out.stderr).trim()
                ))
            }
        };
        for n in &names {
            run(&["netns", "add", n])?;
        }
        run(&[
            "link", "add", &veth[0], "netns", &names[0], "type", "veth", "peer", "name", &veth[1],
            "netns", &names[1],
        ])?;
        for i in 0..2 {
            run(&[
                "-n",
                &names[i],
                "addr",
                "add",
                &format!("{}/24", addrs[i]),
                "dev",
                &veth[i],
            ])?;
            run(&["-n", &names[i], "link", "set", &veth[i], "up"])?;
            run(&["-n", &names[i], "link", "set", "lo", "up"])?;
        }
        Ok((ns, addrs))
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        // Deleting a namespace deletes its end of the veth pair, and so the pair.
        for n in &self.names {
            let _ = std::process::Command::new("ip")
                .args(["netns", "del", n])
                .status();
        }
    }
}

#[test]
fn two_hosts_as_network_namespaces_joined_by_a_veth_pair() {
    let dir = test_dir("bridge-netns");
    let cfg = config_with(&dir, 0.6, camera);
    let reference = in_process_log(&cfg, &dir);
    let port = free_port();
    match Netns::create("t") {
        Ok((ns, addrs)) => {
            let listen = format!("tcp/{}:{port}", addrs[0]);
            let hosts = [Host::Netns(&ns.names[0]), Host::Netns(&ns.names[1])];
            let across = lockstep_across(hosts, &listen, &listen, &cfg, &dir.join("ns"));
            assert!(across == reference, "the log across the namespaces differs");
        }
        Err(why) => {
            eprintln!("network namespaces cannot be made here ({why}); two domains on loopback");
            let ep = format!("tcp/127.0.0.1:{port}");
            let across = lockstep_across([Host::Here; 2], &ep, &ep, &cfg, &dir.join("lo"));
            assert!(across == reference, "the log across the bridges differs");
        }
    }
}
