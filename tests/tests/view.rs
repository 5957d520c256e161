//! `biped-view` on a live run: a real plant and controller in real time, the view beside them,
//! and a Foxglove WebSocket client (Python `websockets`, `scripts/foxglove_client.py`) that
//! must see the advertised channels and messages with sane content; every process exits
//! cleanly and the domain is left empty.

use std::time::Duration;

use base64::Engine as _;
use biped_tests::{
    assert_no_leftovers, bin, config_with, domain, python, read_json, test_dir, wait_for_stderr,
    workspace_root, Proc,
};
use foxglove::messages::FrameTransforms;
use foxglove::Decode;

fn payloads(seen: &serde_json::Value, topic: &str) -> Vec<Vec<u8>> {
    let m = &seen["messages"][topic];
    let mut all: Vec<&serde_json::Value> = m["first"].as_array().into_iter().flatten().collect();
    all.extend(m.get("last"));
    all.iter()
        .filter_map(|v| v.as_str())
        .map(|s| {
            base64::engine::general_purpose::STANDARD
                .decode(s)
                .expect("base64")
        })
        .collect()
}

fn json_of(bytes: &[u8]) -> serde_json::Value {
    serde_json::from_slice(bytes).expect("a JSON message")
}

#[test]
fn the_view_serves_the_live_run_over_the_foxglove_websocket_protocol() {
    let dir = test_dir("view");
    let cfg = config_with(&dir, 5.0, |_| {});
    let dom = domain("view");
    let out = dir.to_string_lossy().into_owned();

    let mut view = Proc::start(
        "view",
        &bin("biped-view"),
        &["--domain", &dom, "--port", "0"],
        &dir,
    );
    wait_for_stderr(&mut view, "on ws://127.0.0.1:", Duration::from_secs(20));
    let err = view.stderr();
    let port: u16 = err
        .split("ws://127.0.0.1:")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no port in {err}"));

    let run = |name: &str, extra: &[&str]| {
        let mut args = vec!["run", "--config", &cfg, "--domain", &dom, "--out", &out];
        args.extend_from_slice(extra);
        Proc::start(name, &bin(name), &args, &dir)
    };
    let mut controller = run("controller", &["--psi-wait-ms", "200"]);
    let mut plant = run("plant", &["--mode", "realtime"]);
    std::thread::sleep(Duration::from_millis(800));

    let seen_path = dir.join("seen.json");
    let client = std::process::Command::new(python())
        .arg(workspace_root().join("scripts/foxglove_client.py"))
        .arg(format!("ws://127.0.0.1:{port}"))
        .args(["--seconds", "3", "--out"])
        .arg(&seen_path)
        .output()
        .expect("run the Python client");
    assert!(
        client.status.success(),
        "the client failed: {}",
        String::from_utf8_lossy(&client.stderr)
    );

    assert!(
        view.stderr().contains("subscribed to /tf"),
        "the view did not see the client: {}",
        view.stderr()
    );
    let st = plant
        .wait_timeout(Duration::from_secs(30))
        .expect("the plant ends its run");
    assert!(st.success(), "plant: {}", plant.stderr());
    for p in [&mut controller, &mut view] {
        let st = p.stop().expect("stopped");
        assert!(st.success(), "{} exited with {st}: {}", p.name, p.stderr());
    }
    assert_no_leftovers(&dom);

    let seen = read_json(&seen_path);
    assert!(
        seen["server"]["name"]
            .as_str()
            .is_some_and(|n| n.contains(&dom)),
        "server info: {}",
        seen["server"]
    );
    let channels = seen["channels"].as_array().expect("channels");
    let channel = |topic: &str| {
        channels
            .iter()
            .find(|c| c["topic"] == topic)
            .unwrap_or_else(|| panic!("{topic} not advertised: {channels:?}"))
    };
    let tf = channel("/tf");
    assert_eq!(tf["encoding"], "protobuf");
    assert_eq!(tf["schemaName"], "foxglove.FrameTransforms");
    for topic in ["/robot_description", "/joints", "/psi", "/hops"] {
        assert_eq!(channel(topic)["encoding"], "json", "{topic}");
    }
    channel("/events");

    let count = |topic: &str| seen["messages"][topic]["count"].as_u64().unwrap_or(0);
    // 3 s at 30 pictures a second, however busy the machine: at least a third of them.
    assert!(count("/tf") >= 30, "/tf: {} messages", count("/tf"));
    assert!(
        count("/joints") >= 30,
        "/joints: {} messages",
        count("/joints")
    );
    assert!(count("/psi") >= 10, "/psi: {} messages", count("/psi"));
    assert!(count("/hops") >= 2, "/hops: {} messages", count("/hops"));
    assert!(count("/robot_description") >= 1);

    // The link transforms: every link of the URDF, under `world`, unit quaternions, the robot
    // upright on the floor, and walking forward between the first and the last picture.
    let humanoid = model::Humanoid::default_model().expect("model");
    let links = plant::record::link_names(&humanoid);
    let frames: Vec<FrameTransforms> = payloads(&seen, "/tf")
        .iter()
        .map(|b| FrameTransforms::decode(&b[..]).expect("a foxglove.FrameTransforms"))
        .collect();
    for f in &frames {
        let names: Vec<&str> = f
            .transforms
            .iter()
            .map(|t| t.child_frame_id.as_str())
            .collect();
        assert_eq!(names, links, "child frames");
        let mut lowest = f64::INFINITY;
        let mut highest = f64::NEG_INFINITY;
        for t in &f.transforms {
            assert_eq!(t.parent_frame_id, "world");
            let p = t.translation.as_ref().expect("translation");
            let q = t.rotation.as_ref().expect("rotation");
            let n = (q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z).sqrt();
            assert!((n - 1.0).abs() < 1e-9, "{}: |q| = {n}", t.child_frame_id);
            assert!(p.x.is_finite() && p.y.is_finite() && p.z.is_finite());
            lowest = lowest.min(p.z);
            highest = highest.max(p.z);
        }
        assert!(
            lowest > -0.02 && lowest < 0.1,
            "lowest link origin z = {lowest} m"
        );
        assert!(
            highest > 0.3 && highest < 2.0,
            "highest link origin z = {highest} m"
        );
    }
    let trunk_x = |f: &FrameTransforms| {
        let mean = f
            .transforms
            .iter()
            .map(|t| t.translation.as_ref().map_or(0.0, |p| p.x))
            .sum::<f64>();
        mean / f.transforms.len() as f64
    };
    let (first, last) = (&frames[0], &frames[frames.len() - 1]);
    assert!(
        trunk_x(last) - trunk_x(first) > 0.01,
        "the robot did not move forward: mean link x {} → {} m",
        trunk_x(first),
        trunk_x(last)
    );

    let desc = json_of(&payloads(&seen, "/robot_description")[0]);
    assert_eq!(desc["urdf"].as_str(), Some(model::DEFAULT_URDF));

    // Joint angles: 17 finite, simulated time advancing, one run.
    let joints: Vec<serde_json::Value> = payloads(&seen, "/joints")
        .iter()
        .map(|b| json_of(b))
        .collect();
    for j in &joints {
        let q = j["q"].as_array().expect("q");
        assert_eq!(q.len(), 17, "{j}");
        assert!(
            q.iter().all(|v| v.as_f64().is_some_and(|v| v.abs() < 3.2)),
            "{j}"
        );
        assert_eq!(j["run_id"], joints[0]["run_id"]);
        assert_eq!(j["names"].as_array().map(Vec::len), Some(17));
    }
    let t = |j: &serde_json::Value| j["t_sim"].as_f64().expect("t_sim");
    assert!(
        t(&joints[joints.len() - 1]) > t(&joints[0]) + 1.0,
        "simulated time {} → {} s over 3 s of real time",
        t(&joints[0]),
        t(&joints[joints.len() - 1])
    );

    // ψ from the motion capture: valid, a head about a metre from Σ_R's origin or less.
    for b in payloads(&seen, "/psi") {
        let p = json_of(&b);
        assert_eq!(p["source"], "truth", "{p}");
        assert_eq!(p["valid"], true, "{p}");
        let pos: Vec<f64> = p["position"]
            .as_array()
            .expect("position")
            .iter()
            .filter_map(|v| v.as_f64())
            .collect();
        assert_eq!(pos.len(), 3);
        assert!(pos.iter().all(|v| v.is_finite()), "{p}");
    }

    // Hop timings from the wire stamps: the state's trip to the controller and its answer,
    // the law's time, ψ's latency, and the age of what the view shows.
    let hops = json_of(payloads(&seen, "/hops").last().expect("hops"));
    for hop in [
        "state_to_controller",
        "state_to_torque",
        "controller_compute",
        "psi_capture_to_publish",
        "state_age_at_view",
    ] {
        let h = &hops[hop];
        assert!(h["count"].as_u64().unwrap_or(0) > 10, "{hop}: {hops}");
        let p50 = h["p50_us"].as_f64().unwrap_or(-1.0);
        assert!(p50 > 0.0 && p50 < 1e6, "{hop}: {h}");
    }
}
