//! Every bit of `PlantState::flags` (common/src/msg.rs) against a real plant process, with
//! this test as its controller: each flag is set on the states it describes and on no other.
//!
//! The flags are read from the plant's own record of every state it published (run.mcap),
//! not from the states this test received: while the fallback holds the robot the plant
//! does not wait for its controller, and a reader descheduled for a few periods loses the
//! oldest states (a subscriber keeps the newest 4, `ipc::Qos`). Under load this
//! test once missed the 12 states after its SHUTDOWN command that way and read the
//! fallback's start as 12 states late.

use std::path::Path;
use std::time::{Duration, Instant};

use biped_tests::peer;
use biped_tests::{assert_no_leftovers, config_with, domain, read_json, test_dir, Proc};
use common::msg::{state_flags as f, torque_flags, PlantState, TorqueCmd, NO_SEQ};
use ipc::{Participant, WaitStrategy};

fn plant(cfg: &str, dom: &str, dir: &Path, mode: &str) -> Proc {
    let out = dir.to_string_lossy().into_owned();
    peer("plant", cfg, dom, dir, &["--mode", mode, "--out", &out])
}

/// Be the plant's controller on `dom`: `answer` gets each state and says what to send (none:
/// stay silent). Returns every state received, with when it arrived, up to the SHUTDOWN
/// state or the plant's exit.
fn drive(
    dom: &str,
    plant: &mut Proc,
    mut answer: impl FnMut(&PlantState) -> Option<TorqueCmd>,
) -> Vec<(PlantState, Instant)> {
    let d = ipc::service::Domain::new(dom).expect("domain");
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
fn carrying(states: &[PlantState], flag: u32) -> Vec<u64> {
    states
        .iter()
        .filter(|s| has(s, flag))
        .map(|s| s.seq)
        .collect()
}

/// Every state the plant published, in order: its record in `dir/run.mcap` (each state
/// once; the first, re-published while the plant waited for its first answer, once), then
/// the run's last (SHUTDOWN) state, which is published but not recorded, as this test
/// received it.
fn published(dir: &Path, seen: &[(PlantState, Instant)]) -> Vec<PlantState> {
    let rec = logbook::Recording::read(&dir.join("run.mcap")).expect("run.mcap");
    let mut states: Vec<PlantState> = rec
        .messages::<PlantState>(plant::record::topic::NAMES[plant::record::topic::STATE])
        .collect();
    if let Some((last, _)) = seen.last().filter(|(s, _)| has(s, f::SHUTDOWN)) {
        states.push(*last);
    }
    states
}

/// The test's answers the plant took (its record of the torques it accepted), by seq.
fn taken(dir: &Path) -> Vec<TorqueCmd> {
    let rec = logbook::Recording::read(&dir.join("run.mcap")).expect("run.mcap");
    rec.messages::<TorqueCmd>(plant::record::topic::NAMES[plant::record::topic::TORQUE])
        .collect()
}

/// The fallback run ending at state `end` ended with an answer the test sent during it (to a
/// state from `from` on), taken at once: the answer applied in period `end`
/// (`torque_seq_applied` of state `end + 1`) was stamped after state `end − 2` was published
/// (the plant looks for answers every period after publishing its state; one period of slack
/// for a sender preempted between its stamp and its send) and before state `end + 1`.
fn taken_at_once(states: &[PlantState], cmds: &[TorqueCmd], from: u64, end: u64) {
    let state = |k: u64| {
        states
            .iter()
            .find(|s| s.seq == k)
            .expect("a published state")
    };
    let applied = state(end + 1).torque_seq_applied;
    assert!(
        (from..=end).contains(&applied),
        "the fallback ending at {end} ended with the answer to {applied}, not one sent during it"
    );
    let cmd = cmds
        .iter()
        .find(|c| c.seq == applied)
        .expect("the answer in the plant's record");
    assert!(
        cmd.stamp_publish_ns > state(end - 2).stamp_publish_ns
            && cmd.stamp_publish_ns < state(end + 1).stamp_publish_ns,
        "the answer to {applied}, sent at {} ns, was taken in period {end} (states published at \
         {} and {} ns)",
        cmd.stamp_publish_ns,
        state(end - 2).stamp_publish_ns,
        state(end + 1).stamp_publish_ns
    );
}

/// When this test received the first state after `seq` (the state itself may have been lost
/// to a full subscriber buffer; any later one came later).
fn received_after(seen: &[(PlantState, Instant)], seq: u64) -> Instant {
    seen.iter()
        .find(|(s, _)| s.seq > seq)
        .expect("a state after it")
        .1
}

#[test]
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
            // The fallback's states come at the wall clock's pace: answer from the second on
            // (the first the test receives: a full buffer may have lost some).
            k if k == silent_at + 1 => return None,
            k if k > silent_at + 1 && back_at.is_none() => back_at = Some(k),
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
    let states = published(&dir, &seen);
    let last = states.last().expect("states");
    assert!(has(last, f::SHUTDOWN), "the last state: {last:?}");
    assert!(
        states.len() > 500,
        "only {} states: {}",
        states.len(),
        p.stderr()
    );
    // Each state once, in order.
    assert!(
        states.windows(2).all(|w| w[1].seq == w[0].seq + 1),
        "the record skips or repeats a state"
    );
    let lost = states.len() - seen.len().min(states.len());
    eprintln!(
        "{} states published, {} received by the test ({lost} lost while it was descheduled)",
        states.len(),
        seen.len()
    );

    // LOCKSTEP: on every state of a lockstep plant, the last (SHUTDOWN) one included.
    assert!(states.iter().all(|s| has(s, f::LOCKSTEP)));
    // TORQUE_REJECTED: the state after the NaN torque, and no other.
    assert_eq!(carrying(&states, f::TORQUE_REJECTED), vec![rejected_at + 1]);
    assert_eq!(summary["rejected_torques"].as_u64(), Some(1), "{summary}");
    // FALLBACK_ACTIVE: the state after the rejected torque (the fallback covered that
    // period), the states of the silence until the plant took the test's answer (sent at
    // `back`), and the states after the SHUTDOWN command until the plant took the next answer.
    let back = back_at.expect("the test answered during the fallback");
    let fell_back = carrying(&states, f::FALLBACK_ACTIVE);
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
    // Each ended with an answer the test sent during it, taken at once however late the test
    // (descheduled under load) sent it.
    let cmds = taken(&dir);
    taken_at_once(&states, &cmds, back, *runs[1].last().expect("run"));
    assert_eq!(runs[2][0], shutdown_at + 1, "{runs:?}");
    taken_at_once(
        &states,
        &cmds,
        shutdown_at + 1,
        *runs[2].last().expect("run"),
    );
    assert_eq!(summary["fallback_entries"].as_u64(), Some(2), "{summary}");
    // TORQUE_CLAMPED: the state after the 10⁶ N·m torque; otherwise at most where the
    // fallback's own torque met a limit (the posture hold and zero torque stay within).
    let clamped = carrying(&states, f::TORQUE_CLAMPED);
    assert!(clamped.contains(&(clamped_at + 1)), "{clamped:?}");
    assert!(
        clamped
            .iter()
            .all(|k| *k == clamped_at + 1 || fell_back.contains(k)),
        "{clamped:?}"
    );
    // The silence was waited out (lockstep_patience) ...
    let at = |k: u64| seen.iter().find(|(s, _)| s.seq == k).expect("state").1;
    let waited = received_after(&seen, silent_at) - at(silent_at);
    assert!(
        waited.as_secs_f64() >= patience * 0.9,
        "the fallback took over after {waited:?}, before the patience of {patience} s"
    );
    // ... a SHUTDOWN command was not: its fallback state came at once.
    let quick = received_after(&seen, shutdown_at) - shutdown_sent.expect("shutdown sent");
    assert!(
        quick.as_secs_f64() < patience / 4.0,
        "the SHUTDOWN command's fallback came after {quick:?}"
    );
    // FALLEN: the limp robot fell; only the last state says so, with SHUTDOWN.
    assert!(summary["fall"].is_string(), "{summary}");
    assert_eq!(carrying(&states, f::FALLEN), vec![last.seq]);
    assert_eq!(carrying(&states, f::SHUTDOWN), vec![last.seq]);
    assert!(carrying(&states, f::DIVERGED).is_empty());
    // torque_seq_applied: NO_SEQ (and no stamp) exactly on the states of a step the fallback
    // drove, and on the first; otherwise the seq of a command the plant took, stamped when it
    // took it.
    assert_eq!(states[0].torque_seq_applied, NO_SEQ);
    for s in &states[1..] {
        let fallback = has(s, f::FALLBACK_ACTIVE);
        assert_eq!(s.torque_seq_applied == NO_SEQ, fallback, "state {}", s.seq);
        assert_eq!(s.stamp_torque_applied_ns == 0, fallback, "state {}", s.seq);
        if !fallback {
            assert!(
                cmds.iter().any(|c| c.seq == s.torque_seq_applied),
                "state {} says command {} was applied, which the plant never took",
                s.seq,
                s.torque_seq_applied
            );
        }
    }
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
    let states = published(&dir, &seen);
    let last = states.last().expect("states");
    assert!(has(last, f::DIVERGED) && has(last, f::SHUTDOWN) && has(last, f::LOCKSTEP));
    assert_eq!(carrying(&states, f::DIVERGED), vec![last.seq]);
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
    let states = published(&dir, &seen);
    assert!(states.len() > 100, "only {} states", states.len());
    assert!(has(states.last().expect("states"), f::SHUTDOWN));
    assert!(carrying(&states, f::LOCKSTEP).is_empty());
    assert_no_leftovers(&dom);
}
