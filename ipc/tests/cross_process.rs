//! A real second process (this test binary re-executed as a "controller") exchanges
//! `PlantState` / `TorqueCmd` over iceoryx2 shared memory in a unique domain; afterwards
//! nothing of the domain may be left in `/dev/shm` or iceoryx2's directory.

use std::process::{Child, Command};
use std::time::{Duration, Instant};

use common::msg::{state_flags, PlantState, TorqueCmd};
use ipc::service::Domain;
use ipc::{domain_files, Participant, WaitStrategy};

const CHILD_ENV: &str = "BIPED_TEST_CONTROLLER_DOMAIN";

/// Not a test by itself: the body of the child process the tests spawn (this test binary run
/// with `--ignored --exact child_controller`). Ignored in a normal run; run alone, without the
/// parent's domain, it fails.
#[test]
#[ignore = "the child process of the cross-process tests, started by them"]
fn child_controller() {
    let domain = std::env::var(CHILD_ENV)
        .unwrap_or_else(|_| panic!("{CHILD_ENV} is not set: this is the tests' child process"));
    let domain = Domain::new(&domain).expect("domain from parent");
    let p = Participant::new(&domain, "test-controller").expect("join");
    let rx = p
        .subscriber::<PlantState>(WaitStrategy::Blocking)
        .expect("state subscriber");
    let tx = p.publisher::<TorqueCmd>().expect("torque publisher");
    let mut seq = 0;
    let deadline = Instant::now() + Duration::from_secs(30);
    while Instant::now() < deadline {
        let Some(state) = rx.wait(Duration::from_millis(50)).expect("wait") else {
            continue;
        };
        if state.flags & state_flags::SHUTDOWN != 0 {
            return;
        }
        let mut cmd = TorqueCmd {
            seq,
            state_seq: state.seq,
            stamp_state_received_ns: ipc::monotonic_ns(),
            controller_id: std::process::id(),
            ..Default::default()
        };
        cmd.tau[1..].copy_from_slice(&state.q[1..]);
        tx.publish(&cmd).expect("publish");
        seq += 1;
    }
    panic!("the plant never sent SHUTDOWN");
}

fn spawn_controller(domain: &Domain) -> Child {
    Command::new(std::env::current_exe().expect("test exe"))
        .args([
            "--ignored",
            "--exact",
            "child_controller",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, domain.as_str())
        .spawn()
        .expect("spawn child")
}

/// Waits for the child's exit; kills it by PID after `timeout`.
fn reap(child: &mut Child, timeout: Duration) -> bool {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if let Some(status) = child.try_wait().expect("try_wait") {
            return status.success();
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = child.kill();
    let _ = child.wait();
    false
}

/// Publishes state `seq` until a torque answering it arrives (the child may still be
/// starting, and a late subscriber gets the history only on the next send).
fn exchange(
    tx: &ipc::Publisher<PlantState>,
    rx: &ipc::Subscriber<TorqueCmd>,
    state: &PlantState,
    timeout: Duration,
) -> Option<TorqueCmd> {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        tx.publish(state).expect("publish state");
        if let Some(cmd) = rx
            .wait_for(Duration::from_millis(20), |t| t.state_seq == state.seq)
            .expect("wait torque")
        {
            return Some(cmd);
        }
    }
    None
}

#[test]
fn state_and_torque_cross_processes_and_nothing_is_left() {
    let domain = Domain::unique("xproc");
    let mut child;
    {
        let p = Participant::new(&domain, "test-plant").expect("join");
        let tx = p.publisher::<PlantState>().expect("state publisher");
        let rx = p
            .subscriber::<TorqueCmd>(WaitStrategy::Blocking)
            .expect("torque subscriber");
        child = spawn_controller(&domain);
        for seq in 0..200u64 {
            let mut state = PlantState {
                seq,
                t_sim: seq as f64 * 1e-3,
                ..Default::default()
            };
            state.q[3] = 0.001 * seq as f64;
            let cmd = exchange(&tx, &rx, &state, Duration::from_secs(10))
                .unwrap_or_else(|| panic!("no torque for state {seq}"));
            assert_eq!(cmd.controller_id, child.id());
            assert_eq!(cmd.tau[3], state.q[3], "payload crossed intact");
            assert_eq!(cmd.validate(), Ok(()));
            assert!(cmd.stamp_publish_ns >= cmd.stamp_state_received_ns);
            assert!(cmd.stamp_state_received_ns > 0);
        }
        let bye = PlantState {
            seq: 200,
            flags: state_flags::SHUTDOWN,
            ..Default::default()
        };
        tx.publish(&bye).expect("shutdown");
        assert!(
            reap(&mut child, Duration::from_secs(10)),
            "child exits cleanly"
        );
        assert!(
            !domain_files(&domain).is_empty(),
            "the plant's services still exist"
        );
    }
    assert_eq!(domain_files(&domain), Vec::<std::path::PathBuf>::new());
}

#[test]
fn a_killed_peer_is_cleaned_up_by_the_next_participant() {
    let domain = Domain::unique("xkill");
    let mut child = spawn_controller(&domain);
    {
        let p = Participant::new(&domain, "test-plant").expect("join");
        let tx = p.publisher::<PlantState>().expect("state publisher");
        let rx = p
            .subscriber::<TorqueCmd>(WaitStrategy::Blocking)
            .expect("torque subscriber");
        let state = PlantState::default();
        exchange(&tx, &rx, &state, Duration::from_secs(10)).expect("controller answers");
        child.kill().expect("SIGKILL the controller by pid");
        child.wait().expect("reap");
        // The next process to join finds the dead node and removes its resources.
        let next = Participant::new(&domain, "test-controller-2").expect("join again");
        assert!(next.dead_nodes_cleaned() >= 1, "dead controller cleaned");
        // And a replacement controller can publish on the same service at once.
        let _replacement = next
            .publisher::<TorqueCmd>()
            .expect("replacement publisher");
    }
    assert_eq!(domain_files(&domain), Vec::<std::path::PathBuf>::new());
}
