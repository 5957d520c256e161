//! `biped sweep`, fast: two seeds, one D, a few steps, with the camera in the loop, under
//! the nominal and the knocked-over-markers conditions: every run is in the table and the
//! JSON, with its counts, and its picture (drawn again from the JSON by `--redraw`).

use biped::experiments::sweep::{run as sweep, SweepArgs};

#[test]
fn a_short_sweep_writes_a_table_and_json_with_every_run() {
    let out = std::env::temp_dir().join(format!("biped-sweep-test-{}", std::process::id()));
    let args = SweepArgs {
        seeds: "1-2".into(),
        d: vec![25.0],
        steps: 3,
        source: biped::walk::SourceArg::Vision,
        condition: vec!["nominal".into(), "missing".into()],
        common: biped::experiments::Common {
            config: Some("walk".into()),
            set: vec![],
            threads: 2,
        },
        out: out.clone(),
        redraw: vec![],
    };
    let tables = sweep(&args).expect("sweep");
    assert_eq!(tables.len(), 2);
    for t in &tables {
        let name = t.condition.as_str();
        let seeds: Vec<u64> = t.runs.iter().map(|r| r.seed).collect();
        assert_eq!(seeds, vec![1, 2], "{name}");
        for r in &t.runs {
            assert!(
                r.reached(3),
                "{name} seed {}: {} steps, {:?}",
                r.seed,
                r.steps,
                r.stopped
            );
            assert!(r.frames > 0 && r.valid <= r.frames, "{name}: {r:?}");
            assert_eq!(
                r.valid + r.lost + r.implausible,
                r.frames,
                "{name}: every frame counted once: {r:?}"
            );
        }
        let md = std::fs::read_to_string(out.join(format!("{name}.md"))).expect("markdown");
        assert!(md.contains("2 of 2 runs reach 3 steps"), "{md}");
        assert_eq!(
            md.lines().filter(|l| l.starts_with("| 25 |")).count(),
            2,
            "{md}"
        );
        let json: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(format!("{name}.json"))).expect("json"),
        )
        .expect("valid JSON");
        assert_eq!(json["runs"].as_array().map(Vec::len), Some(2));
        assert_eq!(json["condition"], name);
        // The picture: one pair of bars per run, and `--redraw` draws it again from the JSON.
        let svg_path = out.join(format!("{name}.svg"));
        let svg = std::fs::read_to_string(&svg_path).expect("picture");
        assert!(svg.contains("2 of 2 runs reach 3 steps"), "{svg}");
        assert!(svg.contains("25/1") && svg.contains("25/2"), "{svg}");
        std::fs::remove_file(&svg_path).expect("remove the picture");
        let again = sweep(&SweepArgs {
            redraw: vec![out.join(format!("{name}.json"))],
            ..args.clone()
        })
        .expect("redraw");
        assert_eq!(again[0].runs.len(), 2);
        assert_eq!(std::fs::read_to_string(&svg_path).expect("redrawn"), svg);
    }
    std::fs::remove_dir_all(&out).ok();
}
