//! gait.html in a real browser: the page `biped walk` writes for a short walk, loaded from disk
//! (offline: three.js is inside) by headless Chromium, driven by playwright-core
//! (`tests/browser/gait_page.cjs`), once with software WebGL and once with WebGL disabled. No
//! page errors; the frame it draws is not blank (both legs' colours show in the top view and
//! the side view, and with WebGL in the 3-D view; without it the page says in place of the 3-D
//! view that it needs WebGL); the animation advances (the time readout moves on and two
//! screenshots differ); the time slider moves to the last frame. The screenshots are kept in
//! `target/test-output/gait-page/` and `target/test-output/gait-page-no-webgl/`.
//!
//! Chromium comes from Debian (`apt-get install chromium`) and playwright-core from npm into
//! `target/node`; `scripts/test.sh` installs both. `BIPED_CHROMIUM` names another browser.

use std::path::{Path, PathBuf};
use std::process::Command;

use biped_tests::workspace_root;

fn chromium() -> PathBuf {
    if let Some(p) = std::env::var_os("BIPED_CHROMIUM").filter(|p| !p.is_empty()) {
        return PathBuf::from(p);
    }
    let p = PathBuf::from("/usr/bin/chromium");
    assert!(
        p.is_file(),
        "no Chromium at {}: `apt-get install -y chromium` (scripts/test.sh does), or set BIPED_CHROMIUM",
        p.display()
    );
    p
}

/// The frame number and count of a readout `t = … s, frame K / N, support …`.
fn frame_of(readout: &str) -> (u64, u64) {
    let frame = readout
        .split("frame ")
        .nth(1)
        .unwrap_or_else(|| panic!("readout without a frame: {readout:?}"));
    let mut it = frame.split([' ', '/', ',']).filter(|s| !s.is_empty());
    let k = it
        .next()
        .and_then(|s| s.parse().ok())
        .expect("frame number");
    let n = it.next().and_then(|s| s.parse().ok()).expect("frame count");
    (k, n)
}

/// RGB pixels of a PNG screenshot.
fn pixels(path: &Path) -> (usize, usize, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(path).expect("screenshot"),
    ));
    let mut reader = decoder.read_info().expect("png");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("png frame");
    let ch = info.color_type.samples();
    let px = buf[..info.buffer_size()]
        .chunks(ch)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    (info.width as usize, info.height as usize, px)
}

/// Pixels of the right leg's red and the left leg's blue (any shade) inside `x0..x1 × y0..y1`.
fn leg_pixels(
    img: &(usize, usize, Vec<[u8; 3]>),
    x: (usize, usize),
    y: (usize, usize),
) -> (usize, usize) {
    let (w, _, px) = img;
    let (mut red, mut blue) = (0, 0);
    for yy in y.0..y.1 {
        for xx in x.0..x.1 {
            let [r, g, b] = px[yy * w + xx];
            let (r, g, b) = (i32::from(r), i32::from(g), i32::from(b));
            if r > 110 && r > 2 * g && r > 2 * b {
                red += 1;
            }
            if b > 110 && b > 2 * r && b > g + 30 {
                blue += 1;
            }
        }
    }
    (red, blue)
}

/// What the driver reported (its JSON line) and its two screenshots.
struct Seen {
    json: serde_json::Value,
    first: (usize, usize, Vec<[u8; 3]>),
    second: (usize, usize, Vec<[u8; 3]>),
}

/// gait.html of a short walk, written into `target/test-output/<dir>`, opened by the driver in
/// Chromium run in `mode` (`webgl` or `no-webgl`), after the checks both modes share: the
/// browser offers WebGL in `webgl` mode only, no page errors, the animation advances, the
/// slider reaches the last frame, both legs show in the top and side views and the two
/// screenshots differ.
fn open_gait_page(mode: &str, dir: &str) -> Seen {
    let root = workspace_root();
    let modules = root.join("target/node/node_modules");
    assert!(
        modules.join("playwright-core").is_dir(),
        "playwright-core is missing in {}: `npm install --prefix target/node playwright-core` \
         (scripts/test.sh does)",
        modules.display()
    );
    let out = root.join("target/test-output").join(dir);
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).expect("output dir");
    let mut cfg = biped::RunConfig::load("walk").expect("preset");
    cfg.run.max_time = 8.0;
    cfg.camera.source = vision::Source::Truth;
    let (outcome, _) = biped::walk::walk_one(&cfg, 25.0, &out).expect("walk");
    let page = out.join("gait.html");

    let run = Command::new("node")
        .arg(root.join("tests/browser/gait_page.cjs"))
        .arg(&page)
        .arg(&out)
        .arg(chromium())
        .arg(mode)
        .env("NODE_PATH", &modules)
        .output()
        .expect("run node");
    assert!(
        run.status.success(),
        "the browser driver failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let seen: serde_json::Value =
        serde_json::from_slice(&run.stdout).expect("the driver's JSON line");
    assert_eq!(
        seen["webgl"],
        mode == "webgl",
        "WebGL in the browser: {seen}"
    );
    assert_eq!(seen["errors"], serde_json::json!([]), "page errors: {seen}");
    assert!(
        seen["never_shown"].is_null(),
        "the page showed no frame in 10 s: {seen}"
    );
    let text = |k: &str| seen[k].as_str().unwrap_or_default().to_owned();
    let ((k1, n), (k2, n2)) = (frame_of(&text("first")), frame_of(&text("second")));
    assert_eq!(n as usize, outcome.frames.len(), "{seen}");
    assert_eq!(n, n2);
    // Frames played in 1 s (the animation loops, hence modulo); real time is 30 a second.
    let played = (k2 + n - k1) % n;
    assert!(
        (5..n / 2).contains(&played),
        "the animation advanced {played} frames in 1 s: {seen}"
    );
    assert_eq!(seen["last"].as_u64(), Some(n - 1));
    assert_eq!(frame_of(&text("slid")), (n, n), "the slider: {seen}");

    let a = pixels(&out.join("gait-first.png"));
    let b = pixels(&out.join("gait-second.png"));
    assert_eq!((a.0, a.1), (1240, 820), "screenshot size");
    // The stage is at (13, 60)..(1213, 660): the 3-D view on its left 720 px, the top view
    // at its upper right, the side view below.
    for (name, img) in [("first", &a), ("second", &b)] {
        let (rt, bt) = leg_pixels(img, (733, 1213), (60, 360));
        let (rs, bs) = leg_pixels(img, (733, 1213), (360, 660));
        assert!(rt > 20 && bt > 20, "{name}: top view, red {rt}, blue {bt}");
        assert!(
            rs > 100 && bs > 20,
            "{name}: side view, red {rs}, blue {bs}"
        );
    }
    let differ = a.2.iter().zip(&b.2).filter(|(p, q)| p != q).count();
    assert!(
        differ > 1000,
        "two screenshots 0.7 s apart differ in {differ} pixels only"
    );
    eprintln!(
        "gait page ({mode}): {} → {} ({played} frames in 1 s); {differ} pixels differ; \
         screenshots in {}",
        text("first"),
        text("second"),
        out.display()
    );
    Seen {
        json: seen,
        first: a,
        second: b,
    }
}

#[test]
fn gait_html_draws_the_walk_in_3d_and_its_animation_advances_in_chromium() {
    let seen = open_gait_page("webgl", "gait-page");
    assert!(
        seen.json["no_webgl"].is_null(),
        "a notice about WebGL shows: {}",
        seen.json
    );
    for (name, img) in [("first", &seen.first), ("second", &seen.second)] {
        let (r3, b3) = leg_pixels(img, (13, 733), (60, 660));
        assert!(
            r3 > 300 && b3 > 300,
            "{name}: 3-D view, legs' pixels red {r3}, blue {b3}"
        );
    }
}

#[test]
fn without_webgl_gait_html_draws_the_top_and_side_views_and_says_the_3d_view_needs_it() {
    let seen = open_gait_page("no-webgl", "gait-page-no-webgl");
    let notice = seen.json["no_webgl"].as_str().unwrap_or_default();
    assert!(
        notice.contains("WebGL") && notice.contains("3-D"),
        "no visible notice that the 3-D view needs WebGL: {}",
        seen.json
    );
    // The notice stands in place of the 3-D view: nothing of the walk is drawn there.
    for (name, img) in [("first", &seen.first), ("second", &seen.second)] {
        let (r3, b3) = leg_pixels(img, (13, 733), (60, 660));
        assert!(
            r3 < 50 && b3 < 50,
            "{name}: 3-D view without WebGL, legs' pixels red {r3}, blue {b3}"
        );
    }
}
