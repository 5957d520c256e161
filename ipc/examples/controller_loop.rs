//! The smallest whole controller on the node runtime, filling every field of the contract:
//! hold the posture of each run's first state with a PD law. `cargo run --release -p ipc
//! --example controller_loop -- DOMAIN`; the `ipc::node` documentation shows this file, and a
//! test runs it against a real-time plant.
use common::msg::{state_flags, torque_flags, PlantState, TorqueCmd};
use common::N_JOINTS;
use ipc::monotonic_ns;
use ipc::node::{Next, Node};
use ipc::service::Domain;

/// PD gains, N·m/rad and N·m·s/rad.
const KP: f64 = 150.0;
const KD: f64 = 8.0;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let domain = match std::env::args().nth(1) {
        Some(d) => Domain::new(&d)?,
        None => Domain::unique("doc"),
    };
    let mut node = Node::join(&domain, "controller")?;
    let states = node.input::<PlantState>()?;
    let torques = node.output::<TorqueCmd>()?;
    let controller_id = std::process::id();
    let mut seq = 0; // our own, from 0, one per command sent
    let mut hold: Option<PlantState> = None; // the posture held: the run's first state
    let mut last: Option<PlantState> = None; // the last state answered
    while let Next::Input(state) = node.next(&states)? {
        let received = monotonic_ns();
        if state.flags & state_flags::SHUTDOWN != 0 {
            break; // the run's last state: never answered
        }
        if state.validate().is_err() {
            continue; // out of contract: use nothing of it
        }
        let q0 = match hold {
            Some(h) if h.run_id == state.run_id => h.q,
            _ => {
                hold = Some(state); // a new run (its seqs start again at 0)
                state.q
            }
        };
        let mut tau = [0.0; N_JOINTS]; // tau[0] stays exactly 0: joint 1 is passive
        for j in 1..N_JOINTS {
            tau[j] = KP * (q0[j] - state.q[j]) - KD * state.qd[j];
        }
        let mut cmd = TorqueCmd {
            run_id: state.run_id,
            seq,
            state_seq: state.seq,
            stamp_state_received_ns: received,
            compute_ns: monotonic_ns() - received,
            tau,
            controller_id,
            flags: 0,
            stamp_publish_ns: 0, // filled by publish_stamped, just before sending
        };
        // Sends, then notifies {domain}/controller/torque/notify (a lockstep plant sleeps on it).
        torques.publish_stamped(&mut cmd)?;
        seq += 1;
        last = Some(state);
    }
    // The goodbye: the plant's fallback takes over at once, not after the silence.
    if let Some(s) = last {
        torques.publish(&TorqueCmd {
            run_id: s.run_id,
            seq,
            state_seq: s.seq,
            controller_id,
            flags: torque_flags::SHUTDOWN,
            ..TorqueCmd::default()
        })?;
    }
    eprintln!("controller_loop: answered {seq} states");
    Ok(())
}
