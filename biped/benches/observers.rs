//! What an extra subscriber costs the loop: the three processes in real time with ψ from the
//! camera (config `walk`, D = 25, `BIPED_RT_SECONDS` s, default 30), alternately without
//! observers and with iceoryx2's `iox2 service hz` attached to the state stream and to the
//! camera stream, `BIPED_ROUNDS` rounds each (default 2), and once in lockstep each way
//! (speed). Prints per run and the medians: period error p50/p99, deadline misses, camera
//! rate, ψ age when used, drift, lockstep speed.
//!
//! `bash scripts/tools.sh` installs `iox2` (the tests' script does it), then
//! `cargo build --release --workspace && cargo bench -p biped --bench observers`
//! (`-- --quick`: 10 s, one round; `-- --figure FILE.svg`: the table's period error, misses
//! and lockstep speed as bar charts). Progress on stderr.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use biped::launch::{run, RunArgs};
use biped::svg;
use measure::bench::{arg_after, env_or, median};

fn tools() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/tools/bin")
}

/// `iox2 service hz` on `service` until killed.
fn hz(service: &str) -> anyhow::Result<Child> {
    let path = format!(
        "{}:{}",
        tools().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    Ok(Command::new(tools().join("iox2"))
        .args(["service", "hz", service])
        .env("PATH", path)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()?)
}

#[derive(Debug, Clone, Copy)]
struct Row {
    p50: f64,
    p99: f64,
    misses_pct: f64,
    camera_hz: f64,
    psi_age_p99_ms: f64,
    drift_ms: f64,
    speed: f64,
}

fn one(
    out: &Path,
    tag: &str,
    mode: plant::node::Mode,
    seconds: f64,
    observe: bool,
) -> anyhow::Result<Row> {
    let domain = format!("obs-{}-{tag}", std::process::id());
    let args = RunArgs {
        config: "walk".into(),
        d: Some(25.0),
        steps: Some(u32::MAX),
        max_time: Some(seconds),
        mode,
        law: None,
        source: biped::walk::SourceArg::Vision,
        out: out.join(tag),
        domain: Some(domain.clone()),
        set: vec![],
    };
    let observers = std::thread::spawn(move || -> anyhow::Result<Vec<Child>> {
        if !observe {
            return Ok(vec![]);
        }
        // Attach once the run's services exist.
        std::thread::sleep(Duration::from_millis(1500));
        Ok(vec![
            hz(&format!("{domain}/plant/state"))?,
            hz(&format!("{domain}/camera/image"))?,
        ])
    });
    let r = run(&args)?;
    for mut c in observers
        .join()
        .map_err(|_| anyhow::anyhow!("observer thread"))??
    {
        let _ = c.kill();
        let _ = c.wait();
    }
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join(tag).join("timing.json"))?)?;
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let pe = &timing["plant"]["period_error"];
    Ok(Row {
        p50: f(&pe["p50_us"]),
        p99: f(&pe["p99_us"]),
        misses_pct: 100.0 * f(&timing["deadline_misses"]) / f(&timing["periods"]),
        camera_hz: f(&timing["camera_frames"]) / r.sim_time_s,
        psi_age_p99_ms: f(&timing["vision_path"]["psi_age_when_used"]["p99_us"]) / 1e3,
        drift_ms: f(&timing["drift_s"]) * 1e3,
        speed: r.speed_x_real_time,
    })
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let figure = arg_after(&args, "--figure").map(PathBuf::from);
    anyhow::ensure!(
        tools().join("iox2").exists(),
        "iox2 is missing: `source scripts/tools.sh` installs it into target/tools"
    );
    let seconds = env_or("BIPED_RT_SECONDS", if quick { 10.0 } else { 30.0 });
    let rounds = env_or("BIPED_ROUNDS", if quick { 1.0 } else { 2.0 }) as usize;
    let out = std::env::temp_dir().join(format!("biped-observers-{}", std::process::id()));
    let mut rows: [Vec<Row>; 2] = [vec![], vec![]];
    let bar = measure::progress::runs(2 * rounds as u64 + 2, "observers");
    for k in 0..rounds {
        for (i, observe) in [false, true].into_iter().enumerate() {
            let tag = format!("rt-{k}-{}", if observe { "hz" } else { "none" });
            let r = one(&out, &tag, plant::node::Mode::Realtime, seconds, observe)?;
            measure::progress::note(&bar, format!("{tag}: {r:?}"));
            rows[i].push(r);
            bar.inc(1);
        }
    }
    let mut speed = [0.0; 2];
    for (i, observe) in [false, true].into_iter().enumerate() {
        let tag = format!("lockstep-{}", if observe { "hz" } else { "none" });
        let r = one(&out, &tag, plant::node::Mode::Lockstep, seconds, observe)?;
        measure::progress::note(&bar, format!("{tag}: {r:?}"));
        speed[i] = r.speed;
        bar.inc(1);
    }
    bar.finish_and_clear();
    println!("\n=== results (medians of {rounds} real-time runs of {seconds} s each) ===");
    println!("| observers | period error p50 µs | p99 µs | misses % | camera Hz | ψ age p99 ms | drift ms | lockstep speed × real time |");
    println!("|---|---|---|---|---|---|---|---|");
    for (i, name) in ["none", "iox2 hz on state + camera"].iter().enumerate() {
        let m = |g: fn(&Row) -> f64| median(rows[i].iter().map(g));
        println!(
            "| {name} | {:.1} | {:.1} | {:.3} | {:.1} | {:.1} | {:.2} | {:.2} |",
            m(|r| r.p50),
            m(|r| r.p99),
            m(|r| r.misses_pct),
            m(|r| r.camera_hz),
            m(|r| r.psi_age_p99_ms),
            m(|r| r.drift_ms),
            speed[i]
        );
    }
    if let Some(path) = figure {
        let names = ["no observer", "iox2 hz on state + camera"];
        let panel = |title: &str, unit: &str, v: [f64; 2]| {
            svg::bars(
                title,
                unit,
                &[String::new()],
                &names
                    .iter()
                    .zip(v)
                    .enumerate()
                    .map(|(k, (n, v))| svg::Bars {
                        name: (*n).into(),
                        color: svg::PALETTE[k],
                        values: vec![v],
                    })
                    .collect::<Vec<_>>(),
                false,
            )
        };
        let m = |i: usize, g: fn(&Row) -> f64| median(rows[i].iter().map(g));
        let pics = [
            panel(
                "Real time: period error p99",
                "µs",
                [m(0, |r| r.p99), m(1, |r| r.p99)],
            ),
            panel(
                "Real time: deadline misses",
                "% of periods",
                [m(0, |r| r.misses_pct), m(1, |r| r.misses_pct)],
            ),
            panel("Lockstep speed", "× real time", speed),
        ];
        std::fs::write(&path, svg::row(&pics))?;
        eprintln!("wrote {}", path.display());
    }
    let _ = std::fs::remove_dir_all(&out);
    Ok(())
}
