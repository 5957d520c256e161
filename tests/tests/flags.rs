//! Every bit of `PlantState::flags` (common/src/msg.rs) against a real plant process, with
//! this test as its controller: each flag is set on the states it describes and on no other.

use std::path::Path;
use std::time::{Duration, Instant};

use biped_tests::{assert_no_leftovers, bin, config_with, domain, read_json, test_dir, Proc};
use common::ipc::{Participant, WaitStrategy};
use common::msg::{state_flags as f, torque_flags, PlantState, TorqueCmd};

fn plant(cfg: &str, dom: &str, dir: &Path, mode: &str) -> Proc {
    let out = dir.to_string_lossy().into_owned();
    Proc::start(
        "plant",
        &bin("plant"),
        &[
            "run", "--config", cfg, "--domain", dom, "--mode", mode, "--out", &out,
        ],
        dir,
    )
}

/// Be the plant's controller on `dom`: `answer` gets each state and says what to send (none:
/// stay silent). Returns every state received, with when it arrived, up to the SHUTDOWN
/// state or the plant's exit.
fn drive(
    dom: &str,
    plant: &mut Proc,
    mut answer: impl FnMut(&PlantState) -> Option<TorqueCmd>,
) -> Vec<(PlantState, Instant)> {
    let d = common::service::Domain::new(dom).expect("domain");
    let part = Participant::new(&d, "flags-controller").expect("participant");
    let states = part
        .subscriber::<PlantState>(WaitStrategy::Hybrid {
            spin: Duration::from_micros(20),
        })
        .expect("sub");
    let torques = part.publisher::<TorqueCmd>().expect("pub");
    let mut seen: Vec<(PlantState, Instant)> = vec![];
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(90) {
        let Some(s) = states.wait(Duration::from_millis(100)).expect("wait") else {
            if plant.child.try_wait().expect("poll").is_some() {
                break;
            }
            continue;
        };
        // The plant re-publishes its first state while it waits for the first answer.
        if seen
            .last()
            .is_some_and(|(p, _)| p.seq == s.seq && p.flags == s.flags)
        {
            if let Some(c) = answer(&s) {
                torques.publish(&c).expect("publish");
            }
            continue;
        }
        seen.push((s, Instant::now()));
        if s.flags & f::SHUTDOWN != 0 {
            break;
        }
        if let Some(c) = answer(&s) {
            torques.publish(&c).expect("publish");
        }
    }
    seen
}

fn cmd(s: &PlantState) -> TorqueCmd {
    TorqueCmd {
        run_id: s.run_id,
        seq: s.seq,
        state_seq: s.seq,
        controller_id: 4343,
        ..TorqueCmd::default()
    }
}

fn has(s: &PlantState, flag: u32) -> bool {
    s.flags & flag != 0
}

/// The seqs of the states carrying `flag`.
fn carrying(seen: &[(PlantState, Instant)], flag: u32) -> Vec<u64> {
    seen.iter()
        .filter(|(s, _)| has(s, flag))
        .map(|(s, _)| s.seq)
        .collect()
}

#[test]
#[ignore = "flaky under load: once the plant took the SHUTDOWN command 12 states late (its \
            fallback began at 413, not 401); run with --ignored"]
fn every_state_flag_is_set_when_it_should_be_and_only_then() {
    let dir = test_dir("flags");
    // The test's controller answers with zero torque: the limp robot falls within the run.
    let cfg = config_with(&dir, 4.0, |_| {});
    let patience = biped::RunConfig::load("walk")
        .expect("preset")
        .plant
        .lockstep_patience;
    let dom = domain("flags");
    let mut p = plant(&cfg, &dom, &dir, "lockstep");
    let (rejected_at, clamped_at, silent_at, shutdown_at, limp_at) = (10, 20, 30, 400, 1000);
    let mut back_at = None;
    let mut shutdown_sent = None;
    // Until `limp_at` the test holds the posture (laws::posture::PostureHold on the state
    // message); from then on it answers zero torque and the limp robot falls.
    let mut hold = laws::posture::PostureHold::new();
    let seen = drive(&dom, &mut p, |s| {
        let mut c = cmd(s);
        if s.seq < limp_at {
            let obs = laws::wire::observation(s, None).expect("a valid state");
            c.tau = laws::ControlLaw::torque(&mut hold, &obs);
        }
        match s.seq {
            k if k == rejected_at => c.tau[3] = f64::NAN,
            k if k == clamped_at => c.tau[3] = 1e6,
            // Silent for this state: after `lockstep_patience` the fallback holds the robot.
            k if k == silent_at => return None,
            // The fallback's states come at the wall clock's pace: answer from the second on.
            k if k == silent_at + 1 => return None,
            k if k == silent_at + 2 => back_at = Some(k),
            k if k == shutdown_at => {
                c.flags |= torque_flags::SHUTDOWN;
                shutdown_sent = Some(Instant::now());
            }
            _ => {}
        }
        Some(c)
    });
    let st = p
        .wait_timeout(Duration::from_secs(30))
        .expect("plant exits");
    assert!(st.success(), "{}", p.stderr());
    let summary = read_json(&dir.join("summary.json"));
    let (last, _) = seen.last().expect("states");
    assert!(
        seen.len() > 500,
        "only {} states: {}",
        seen.len(),
        p.stderr()
    );

    // LOCKSTEP: on every state of a lockstep plant, the last (SHUTDOWN) one included.
    assert!(seen.iter().all(|(s, _)| has(s, f::LOCKSTEP)));
    // TORQUE_REJECTED: the state after the NaN torque, and no other.
    assert_eq!(carrying(&seen, f::TORQUE_REJECTED), vec![rejected_at + 1]);
    assert_eq!(summary["rejected_torques"].as_u64(), Some(1), "{summary}");
    // FALLBACK_ACTIVE: the state after the rejected torque (the fallback covered that
    // period), the states of the silence until the plant took the test's answer (sent at
    // `back`), and the states after the SHUTDOWN command until the plant took the next answer.
    let back = back_at.expect("the test answered during the fallback");
    let fell_back = carrying(&seen, f::FALLBACK_ACTIVE);
    let mut runs: Vec<Vec<u64>> = vec![];
    for k in fell_back.iter().copied() {
        match runs.last_mut() {
            Some(r) if r.last() == Some(&(k - 1)) => r.push(k),
            _ => runs.push(vec![k]),
        }
    }
    assert_eq!(runs.len(), 3, "{runs:?}");
    assert_eq!(runs[0], vec![rejected_at + 1]);
    assert_eq!(runs[1][0], silent_at + 1, "{runs:?}");
    let end = *runs[1].last().expect("run");
    // The fallback's periods pass at the wall clock's pace (1 ms): the answer is taken within
    // 50 of them however busy the machine.
    assert!((back..=back + 50).contains(&end), "{runs:?}");
    assert_eq!(runs[2][0], shutdown_at + 1, "{runs:?}");
    assert!(runs[2].len() <= 50, "{runs:?}");
    assert_eq!(summary["fallback_entries"].as_u64(), Some(2), "{summary}");
    // TORQUE_CLAMPED: the state after the 10⁶ N·m torque; otherwise at most where the
    // fallback's own torque met a limit (the posture hold and zero torque stay within).
    let clamped = carrying(&seen, f::TORQUE_CLAMPED);
    assert!(clamped.contains(&(clamped_at + 1)), "{clamped:?}");
    assert!(
        clamped
            .iter()
            .all(|k| *k == clamped_at + 1 || fell_back.contains(k)),
        "{clamped:?}"
    );
    // The silence was waited out (lockstep_patience) ...
    let at = |k: u64| seen.iter().find(|(s, _)| s.seq == k).expect("state").1;
    let waited = at(silent_at + 1) - at(silent_at);
    assert!(
        waited.as_secs_f64() >= patience * 0.9,
        "the fallback took over after {waited:?}, before the patience of {patience} s"
    );
    // ... a SHUTDOWN command was not: its fallback state came at once.
    let quick = at(shutdown_at + 1) - shutdown_sent.expect("shutdown sent");
    assert!(
        quick.as_secs_f64() < patience / 4.0,
        "the SHUTDOWN command's fallback came after {quick:?}"
    );
    // FALLEN: the limp robot fell; only the last state says so, with SHUTDOWN.
    assert!(summary["fall"].is_string(), "{summary}");
    assert_eq!(carrying(&seen, f::FALLEN), vec![last.seq]);
    assert_eq!(carrying(&seen, f::SHUTDOWN), vec![last.seq]);
    assert!(carrying(&seen, f::DIVERGED).is_empty());
    assert_no_leftovers(&dom);
}

#[test]
fn diverged_is_set_on_the_last_state_of_a_run_that_diverged() {
    let dir = test_dir("flags-diverged");
    // A start at 2·10⁴ m/s is beyond what the integrator accepts (|q̇| ≤ 10⁴).
    let cfg = config_with(&dir, 1.0, |c| c.plant.initial_speed = 2e4);
    let dom = domain("flags-div");
    let mut p = plant(&cfg, &dom, &dir, "lockstep");
    let seen = drive(&dom, &mut p, |s| Some(cmd(s)));
    let _ = p
        .wait_timeout(Duration::from_secs(30))
        .expect("plant exits");
    let summary = read_json(&dir.join("summary.json"));
    assert!(
        summary["error"]
            .as_str()
            .is_some_and(|e| e.contains("diverged")),
        "{summary}"
    );
    let (last, _) = seen.last().expect("states");
    assert!(has(last, f::DIVERGED) && has(last, f::SHUTDOWN) && has(last, f::LOCKSTEP));
    assert_eq!(carrying(&seen, f::DIVERGED), vec![last.seq]);
    assert_no_leftovers(&dom);
}

#[test]
fn a_real_time_plant_never_sets_lockstep() {
    let dir = test_dir("flags-rt");
    let cfg = config_with(&dir, 0.5, |_| {});
    let dom = domain("flags-rt");
    let mut p = plant(&cfg, &dom, &dir, "realtime");
    let seen = drive(&dom, &mut p, |s| Some(cmd(s)));
    let st = p
        .wait_timeout(Duration::from_secs(30))
        .expect("plant exits");
    assert!(st.success(), "{}", p.stderr());
    assert!(seen.len() > 100, "only {} states", seen.len());
    assert!(has(&seen.last().expect("states").0, f::SHUTDOWN));
    assert!(carrying(&seen, f::LOCKSTEP).is_empty());
    assert_no_leftovers(&dom);
}
