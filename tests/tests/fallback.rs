//! The plant's balance fallback against real processes: a controller SIGKILLed mid-walk, a gap
//! of 10 s of real time (plant in real time) or 60 s of simulated time (plant in lockstep,
//! the fallback at free pace), then a new controller: no fall, the new walk takes at least 20
//! steps, and the torque does not jump when the fallback takes over nor when the new
//! controller takes back. Every process is stopped by its PID, each test on its own domain,
//! and nothing is left in shared memory.

use std::path::Path;
use std::time::{Duration, Instant};

use biped_tests::peer;
use biped_tests::{
    assert_no_leftovers, bin, config_with, domain, plant_log, read_json, test_dir, Proc,
};
use common::joints::swap_leg_roles;
use plant::wire::LogRecord;

/// One real-time rig at a time: two plants busy-polling at SCHED_FIFO would take both cores of
/// a small machine from their peers.
static REALTIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Steps the new controller must walk after the gap.
const STEPS_AFTER: usize = 20;

/// The largest torque steps (N·m, any joint, one period to the next) allowed over the first
/// 5 ms of a handover into the fallback and into the new controller: twice the largest measured
/// in-process over the instants of two steps (22 and 0.5 N·m, `cargo test --release -p biped
/// --test fallback -- --nocapture`; here up to 13.4 and 0.7). A contact event of the new law
/// may step its torque soon after.
const HANDOVER_IN: f64 = 44.0;
const HANDOVER_OUT: f64 = 1.5;

fn plant(cfg: &str, dom: &str, dir: &Path, mode: &str) -> Proc {
    peer("plant", cfg, dom, dir, &["--mode", mode])
}

/// A controller; `rt` asks for SCHED_FIFO 45 (below the plant's 50), as `biped run` does in
/// real time.
fn controller(name: &str, cfg: &str, dom: &str, dir: &Path, d: f64, rt: bool) -> Proc {
    let out = dir.join(name);
    std::fs::create_dir_all(&out).expect("dir");
    let out = out.to_string_lossy().into_owned();
    let d = d.to_string();
    Proc::start(
        name,
        &bin("controller"),
        &[
            "run",
            "--config",
            cfg,
            "--domain",
            dom,
            "--d",
            &d,
            "--out",
            &out,
            "--rt-priority",
            if rt { "45" } else { "0" },
        ],
        dir,
    )
}

/// The simulated time (s) and the forward steps in the plant's newest progress line
/// (`plant: t = 12.3 s, 15 steps, support left`).
fn progress(p: &Proc) -> Option<(f64, u32)> {
    p.stderr().lines().rev().find_map(|l| {
        let rest = l.strip_prefix("plant: t = ")?;
        let mut w = rest.split(' ');
        let t = w.next()?.parse().ok()?;
        let steps = w.nth(1)?.parse().ok()?;
        Some((t, steps))
    })
}

fn progress_t(p: &Proc) -> Option<f64> {
    progress(p).map(|(t, _)| t)
}

/// Lets the new controller walk until the plant has counted `STEPS_AFTER` + 4 more steps
/// (its progress lines), then stops the plant by its PID (SIGTERM: a clean stop, exit 0).
fn walk_on_then_stop(tag: &str, p: &mut Proc, timeout: Duration) {
    let (_, at_start) = progress(p).unwrap_or((0.0, 0));
    let t0 = Instant::now();
    loop {
        if let Some(st) = p.child.try_wait().expect("poll") {
            panic!(
                "{tag}: the plant stopped ({st}) before the new walk's steps: {}",
                p.stderr()
            );
        }
        let (_, steps) = progress(p).unwrap_or((0.0, 0));
        if steps >= at_start + STEPS_AFTER as u32 + 4 {
            break;
        }
        assert!(
            t0.elapsed() < timeout,
            "{tag}: {} steps after the new controller started within {timeout:?}: {}",
            steps - at_start,
            p.stderr()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let st = p.stop().expect("stopped");
    assert!(st.success(), "{tag}: {}", p.stderr());
}

/// The simulated time at which the fallback took over, from the plant's message.
fn fallback_t(p: &Proc) -> Option<f64> {
    let err = p.stderr();
    let line = err
        .lines()
        .find(|l| l.contains("the fallback holds the robot"))?;
    line.split("at t = ")
        .nth(1)?
        .split(' ')
        .next()?
        .parse()
        .ok()
}

/// The largest change of any joint's torque from one record to the next over records
/// `from..to` (N·m), following the role numbering across a support switch.
fn largest_step(log: &[LogRecord], from: usize, to: usize) -> f64 {
    let mut m: f64 = 0.0;
    for k in from.max(1)..to.min(log.len()) {
        let (a, b) = (&log[k - 1], &log[k]);
        let mut prev = a.tau;
        if a.support != b.support {
            swap_leg_roles(&mut prev);
        }
        for (now, before) in b.tau.iter().zip(&prev) {
            m = m.max((now - before).abs());
        }
    }
    m
}

/// What a gap run did, read from the plant's log and summary.
struct Gap {
    /// Simulated times of the first and the last period of the fallback, s.
    fallback: (f64, f64),
    /// Forward steps after the fallback ended.
    steps_after: usize,
    /// Largest torque step (N·m) during the walk before the gap (from 1 s on), when the
    /// fallback took over (its ramp + 50 ms), when the new controller took back (the same).
    step_walk: f64,
    step_in: f64,
    step_out: f64,
    /// The same over the first 5 ms of each handover.
    first_in: f64,
    first_out: f64,
}

fn read_gap(dir: &Path, ramp: f64) -> Gap {
    let s = read_json(&dir.join("summary.json"));
    assert!(s["fall"].is_null(), "the robot fell: {s}");
    assert!(s["error"].is_null(), "{s}");
    assert!(
        s["fallback_entries"].as_u64() >= Some(1),
        "the gap was not noticed: {s}"
    );
    let log = plant_log(dir);
    // The gap is the longest run of fallback periods; on a loaded machine a live controller
    // may also miss `plant.fallback_after` now and then (each such entry is counted too).
    let mut best: Option<(usize, usize)> = None;
    let mut k = 0;
    while k < log.len() {
        if log[k].fallback == 0 {
            k += 1;
            continue;
        }
        let start = k;
        while k < log.len() && log[k].fallback != 0 {
            k += 1;
        }
        if best.is_none_or(|(f, l)| k - start > l + 1 - f) {
            best = Some((start, k - 1));
        }
    }
    let (first, last) = best.expect("a fallback in the log");
    let dt = log[1].t - log[0].t;
    let window = ((ramp + 0.05) / dt).round() as usize;
    let t_end = log[last].t;
    let times = s["switch_times"].as_array().expect("switch_times");
    let lengths = s["step_lengths"].as_array().expect("step_lengths");
    let steps_after = times
        .iter()
        .zip(lengths)
        .filter(|(t, l)| t.as_f64() > Some(t_end) && l.as_f64() > Some(0.0))
        .count();
    let walk_from = (1.0 / dt) as usize;
    Gap {
        fallback: (log[first].t, t_end),
        steps_after,
        step_walk: largest_step(&log, walk_from, first),
        step_in: largest_step(&log, first, first + window),
        step_out: largest_step(&log, last + 1, last + 1 + window),
        first_in: largest_step(&log, first, first + 5),
        first_out: largest_step(&log, last + 1, last + 6),
    }
}

fn check_gap(tag: &str, g: &Gap, gap: f64) {
    eprintln!(
        "{tag}: fallback {:.3}..{:.3} s, {} steps after; largest torque step {:.1} N·m in the \
         walk, {:.1} ({:.1} in 5 ms) when the fallback took over, {:.1} ({:.1} in 5 ms) when \
         the new controller took back",
        g.fallback.0,
        g.fallback.1,
        g.steps_after,
        g.step_walk,
        g.step_in,
        g.first_in,
        g.step_out,
        g.first_out
    );
    let held = g.fallback.1 - g.fallback.0;
    assert!(
        held >= gap - 0.5,
        "{tag}: the fallback held {held:.2} s, not the {gap} s gap"
    );
    assert!(
        g.steps_after >= STEPS_AFTER,
        "{tag}: the new controller walked {} steps, not {STEPS_AFTER}",
        g.steps_after
    );
    // Bumpless both ways: over the first 5 ms of each handover the torque moves by a few
    // N·m a period at most (the offset fades over the ramp) ...
    assert!(
        g.first_in <= HANDOVER_IN && g.first_out <= HANDOVER_OUT,
        "{tag}: torque jump at a handover: {:.1} N·m (fallback in), {:.1} N·m (new controller)",
        g.first_in,
        g.first_out
    );
    // ... and over the ramp + 50 ms no step beyond what the walk itself does (the new walk's
    // gait events step its torque as the walk's do).
    assert!(
        g.step_in <= g.step_walk && g.step_out <= g.step_walk,
        "{tag}: torque jump at a handover ({:.1}, {:.1} N·m) beyond the walk's largest step \
         {:.1} N·m",
        g.step_in,
        g.step_out,
        g.step_walk
    );
}

/// Real time: the controller SIGKILLed 6 s of wall time into the walk, a new one started 10 s
/// later.
fn realtime_gap(d: f64) {
    let _one = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let tag = format!("rt-d{d}");
    let dir = test_dir(&tag);
    let gap = 10.0;
    // The plant is stopped once the new walk has its steps; the run's limits are far off.
    let cfg = config_with(&dir, 120.0, |c| c.run.steps = 1000);
    let ramp = biped::RunConfig::load("walk")
        .expect("preset")
        .plant
        .fallback_ramp;
    let dom = domain(&tag);
    let mut p = plant(&cfg, &dom, &dir, "realtime");
    let mut first = controller("controller1", &cfg, &dom, &dir, d, true);
    biped_tests::wait_for_stderr(&mut p, "controller answered", Duration::from_secs(60));
    std::thread::sleep(Duration::from_secs(6));
    first.signal(libc::SIGKILL);
    let _ = first.wait_timeout(Duration::from_secs(5));
    std::thread::sleep(Duration::from_secs_f64(gap));
    assert!(
        p.child.try_wait().expect("poll").is_none(),
        "{tag}: the plant stopped during the gap: {}",
        p.stderr()
    );
    let mut second = controller("controller2", &cfg, &dom, &dir, d, true);
    walk_on_then_stop(&tag, &mut p, Duration::from_secs(60));
    let st = second.stop().expect("stopped");
    assert!(st.success(), "{tag}: {}", second.stderr());
    let g = read_gap(&dir, ramp);
    check_gap(&tag, &g, gap);
    assert_no_leftovers(&dom);
}

/// Lockstep, the fallback at free pace: the controller SIGKILLed 3 s into the walk, a new one
/// started once the fallback has held 60 s of simulated time.
fn lockstep_gap(d: f64) {
    let tag = format!("ls-d{d}");
    let dir = test_dir(&tag);
    let gap = 60.0;
    let cfg = config_with(&dir, 300.0, |c| {
        c.run.steps = 1000;
        c.plant.fallback_pace = sim::FallbackPace::Free;
    });
    let ramp = biped::RunConfig::load("walk")
        .expect("preset")
        .plant
        .fallback_ramp;
    let dom = domain(&tag);
    let mut p = plant(&cfg, &dom, &dir, "lockstep");
    let mut first = controller("controller1", &cfg, &dom, &dir, d, false);
    let t0 = Instant::now();
    while progress_t(&p).unwrap_or(0.0) < 3.0 && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    first.signal(libc::SIGKILL);
    let _ = first.wait_timeout(Duration::from_secs(5));
    biped_tests::wait_for_stderr(
        &mut p,
        "the fallback holds the robot",
        Duration::from_secs(10),
    );
    let since = fallback_t(&p).expect("the fallback's start");
    let t0 = Instant::now();
    while progress_t(&p).unwrap_or(0.0) < since + gap && t0.elapsed() < Duration::from_secs(120) {
        assert!(
            p.child.try_wait().expect("poll").is_none(),
            "{tag}: the plant stopped during the gap: {}",
            p.stderr()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut second = controller("controller2", &cfg, &dom, &dir, d, false);
    walk_on_then_stop(&tag, &mut p, Duration::from_secs(180));
    let st = second.stop().expect("stopped");
    assert!(st.success(), "{tag}: {}", second.stderr());
    let g = read_gap(&dir, ramp);
    check_gap(&tag, &g, gap);
    assert_no_leftovers(&dom);
}

#[test]
fn a_10_s_gap_in_real_time_at_d_25() {
    realtime_gap(25.0);
}

#[test]
fn a_10_s_gap_in_real_time_at_d_50() {
    realtime_gap(50.0);
}

#[test]
fn a_60_s_gap_in_lockstep_at_d_25() {
    lockstep_gap(25.0);
}

#[test]
fn a_60_s_gap_in_lockstep_at_d_50() {
    lockstep_gap(50.0);
}

/// Records the torque and the fallback flag of every period of an in-process run.
#[derive(Default)]
struct Torques(Vec<([f64; 17], bool)>);

impl sim::Probe for Torques {
    fn period(
        &mut self,
        _: &sim::Plant,
        _: u64,
        _: &common::msg::PlantState,
        drive: &sim::Drive,
    ) -> anyhow::Result<()> {
        self.0.push((drive.tau, drive.fallback));
        Ok(())
    }
}

#[test]
fn a_gap_in_process_and_across_three_processes_applies_the_same_torques_bit_for_bit() {
    // The same gap both ways: the walk's link cut at 6 s for 1 s of simulated time (lockstep,
    // ψ from the motion capture), the plant's own supervisor holding the robot, then the walk
    // back. In-process: `biped::fallback::run_gap`; across processes: `plant run --cut-link`.
    let (start, length, end) = (6.0, 1.0, 10.0);
    let dir = test_dir("gap-twin");
    let cfg = config_with(&dir, end, |_| {});
    let dom = domain("gap-twin");
    let mut p = peer(
        "plant",
        &cfg,
        &dom,
        &dir,
        &["--cut-link", &format!("{start},{length}")],
    );
    let mut c = Proc::start(
        "controller",
        &bin("controller"),
        &[
            "run",
            "--config",
            &cfg,
            "--domain",
            &dom,
            "--psi-wait-ms",
            "200",
            "--once",
        ],
        &dir,
    );
    let st = p
        .wait_timeout(Duration::from_secs(120))
        .expect("the plant ends");
    assert!(st.success(), "plant: {}", p.stderr());
    let st = c
        .wait_timeout(Duration::from_secs(10))
        .expect("the controller ends");
    assert!(st.success(), "controller: {}", c.stderr());
    assert_no_leftovers(&dom);
    let across = plant_log(&dir);

    let walk = biped::RunConfig::load(&cfg).expect("config");
    let gap = biped::fallback::Gap {
        steps_after: u32::MAX,
        max_after: end - start - length,
        ..biped::fallback::Gap::new(start, length)
    };
    let mut inside = Torques::default();
    let o = biped::fallback::run_gap_probed(&walk, walk.controller.vla.d, &gap, &mut inside)
        .expect("in-process gap");
    assert!(o.fall.is_none() && o.error.is_none(), "{o:?}");
    assert!(o.switches_during > 0 || o.steps_after > 0, "{o:?}");

    assert_eq!(across.len(), inside.0.len(), "periods across / in-process");
    let fallback_periods = across.iter().filter(|r| r.fallback != 0).count();
    assert!(
        fallback_periods as f64 >= length / 0.001,
        "the fallback drove {fallback_periods} periods of a {length} s cut"
    );
    for (k, (r, (tau, fallback))) in across.iter().zip(&inside.0).enumerate() {
        assert_eq!(r.fallback != 0, *fallback, "period {k}: who drove");
        let same = r
            .tau
            .iter()
            .zip(tau)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(
            same,
            "period {k} (t = {:.3} s): {:?} across, {tau:?} in-process",
            r.t, r.tau
        );
    }
}
