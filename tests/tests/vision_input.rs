//! The vision process against bad camera input, from a stand-in camera publishing on the
//! camera stream: a frame older than the one before is dropped and counted, frames of the
//! wrong size or encoding are refused and counted with a message naming both sides, and good
//! frames around them are estimated; the run's end (a SHUTDOWN frame) stops it cleanly.

use std::time::Duration;

use biped_tests::{bin, camera, config_with, domain, leftovers, read_json, test_dir, u64_of, Proc};
use common::msg::{frame_flags, FrameHeader};
use ipc::node::Node;
use ipc::service::Domain;

#[test]
fn stale_and_malformed_frames_are_dropped_counted_and_named() {
    let dir = test_dir("vision-input");
    let cfg_path = config_with(&dir, 2.0, camera);
    let cfg = biped::RunConfig::load(&cfg_path).expect("config");
    let dom = domain("vinput");
    let out = dir.to_string_lossy().into_owned();
    let mut vision = Proc::start(
        "vision",
        &bin("vision"),
        &[
            "run", "--config", &cfg_path, "--domain", &dom, "--out", &out, "--once",
        ],
        &dir,
    );
    let head = camera::HeadCamera::new(&cfg.camera, &cfg.course, &cfg.scene.target_pose());
    let template = head.header();
    let len = head.frame_bytes();
    let node = Node::join(&Domain::new(&dom).expect("domain"), "fake-camera").expect("node");
    // Room for a frame twice the size, for the wrong-size one.
    let frames = node.frame_output(4 * len).expect("frames");
    let send = |seq: u64, edit: &dyn Fn(&mut FrameHeader) -> usize| {
        let mut h = FrameHeader {
            run_id: 7,
            seq,
            state_seq: seq * 5,
            t_sim: seq as f64 * 0.005,
            ..template
        };
        let n = edit(&mut h);
        frames
            .publish_with(n, |hdr, px| {
                *hdr = h;
                px.fill(40);
            })
            .expect("publish");
        std::thread::sleep(Duration::from_millis(150));
    };
    // The vision process connects first: a few good frames until it has seen one.
    let t0 = std::time::Instant::now();
    while !vision.stderr().contains("estimating") && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(300));
    send(10, &|_| len);
    send(12, &|_| len);
    send(11, &|_| len); // older than the one before
    send(13, &|h| {
        h.encoding = 99;
        len
    });
    send(14, &|h| {
        h.width = 640;
        h.height = 480;
        h.stride = 3 * 640;
        4 * len
    });
    send(15, &|h| {
        h.stride = 3 * template.width;
        len / 2
    });
    send(16, &|_| len);
    let _ = frames.publish_with(0, |h, _| {
        *h = template;
        h.run_id = 7;
        h.seq = 17;
        h.flags = frame_flags::SHUTDOWN;
    });
    let st = vision
        .wait_timeout(Duration::from_secs(20))
        .expect("vision ends with the run");
    assert!(st.success(), "{}", vision.stderr());
    let s = read_json(&dir.join("summary_vision.json"));
    assert_eq!(u64_of(&s, "stale_frames"), 1, "{s}");
    assert_eq!(u64_of(&s, "refused_frames"), 3, "{s}");
    assert_eq!(
        u64_of(&s, "published"),
        3,
        "the good frames are estimated: {s}"
    );
    let err = vision.stderr();
    assert!(
        err.contains("frame 14 is 640×480, but `camera.width` × `camera.height` is 320×240"),
        "{err}"
    );
    assert!(err.contains("frame 13 is") && err.contains("rgb8"), "{err}");
    assert!(err.contains("frame 15 has"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    drop(frames);
    drop(node);
    assert!(leftovers(&dom).is_empty(), "{:?}", leftovers(&dom));
}
