//! The `ours` cases: the `ipc` crate with the real `PlantState` → `TorqueCmd`; busy-poll,
//! blocking (event-woken) and hybrid (spin, then block).

use std::process::Child;
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use common::msg::{state_flags, PlantState, TorqueCmd};
use hdrhistogram::Histogram;
use ipc::service::Domain;
use ipc::{Participant, WaitStrategy};

use crate::process::finish_child;
use crate::{record, Case, CHILD_IDLE, STOP};

/// The wait strategy of an `ours` case, on both sides; `hybrid_spin` is the spin time of
/// `OursHybrid`. Any other case gets busy-poll.
pub fn strategy_of(case: Case, hybrid_spin: Duration) -> WaitStrategy {
    match case {
        Case::OursEvent => WaitStrategy::Blocking,
        Case::OursHybrid => WaitStrategy::Hybrid { spin: hybrid_spin },
        _ => WaitStrategy::BusyPoll,
    }
}

/// Parent side (the plant): opens a fresh domain, subscribes with `strategy`, starts the
/// child with `spawn(domain)`, measures `total` round trips into `hist` (ns; the first
/// `warmup` unrecorded) and stops the child with a `SHUTDOWN` state.
pub fn parent(
    strategy: WaitStrategy,
    spawn: impl FnOnce(&str) -> Result<Child>,
    total: u64,
    warmup: u64,
    hist: &mut Histogram<u64>,
) -> Result<()> {
    let domain = Domain::unique("bench-ours");
    let p = Participant::new(&domain, "bench-plant")?;
    let tx = p.publisher::<PlantState>()?;
    let rx = p.subscriber::<TorqueCmd>(strategy)?;
    let mut child = spawn(domain.as_str())?;
    let result = measure(&tx, &rx, total, warmup, hist);
    let stop = PlantState {
        seq: STOP,
        flags: state_flags::SHUTDOWN,
        ..Default::default()
    };
    tx.publish(&stop)?;
    finish_child(&mut child)?;
    result
}

fn measure(
    tx: &ipc::Publisher<PlantState>,
    rx: &ipc::Subscriber<TorqueCmd>,
    total: u64,
    warmup: u64,
    hist: &mut Histogram<u64>,
) -> Result<()> {
    let mut state = PlantState::default();
    for (i, q) in state.q.iter_mut().enumerate() {
        *q = 0.01 * i as f64;
    }
    let start = Instant::now();
    loop {
        state.seq = 0;
        tx.publish(&state)?;
        if rx
            .wait_for(Duration::from_millis(10), |t| t.state_seq == 0)?
            .is_some()
        {
            break;
        }
        if start.elapsed() > Duration::from_secs(10) {
            bail!("ours: controller child never answered");
        }
    }
    for i in 1..=total {
        let t0 = Instant::now();
        state.seq = i;
        tx.publish(&state)?;
        if rx
            .wait_for(Duration::from_secs(10), |t| t.state_seq == i)?
            .is_none()
        {
            bail!("ours: no torque answering state {i}");
        }
        record(hist, i, warmup, t0)?;
    }
    Ok(())
}

/// Child side (a stand-in controller): joins the parent's domain `peer`, waits with
/// `strategy` and answers every state with a torque until a `SHUTDOWN` state, or fails
/// after [`CHILD_IDLE`] without one.
pub fn child(peer: &str, strategy: WaitStrategy) -> Result<()> {
    let domain = Domain::new(peer)?;
    let p = Participant::new(&domain, "bench-controller")?;
    let rx = p.subscriber::<PlantState>(strategy)?;
    let tx = p.publisher::<TorqueCmd>()?;
    let mut cmd = TorqueCmd {
        controller_id: std::process::id(),
        ..Default::default()
    };
    let mut idle = Instant::now();
    loop {
        let Some(state) = rx.wait(Duration::from_millis(100))? else {
            if idle.elapsed() > CHILD_IDLE || p.termination_requested() {
                bail!("ours child: plant silent");
            }
            continue;
        };
        if state.flags & state_flags::SHUTDOWN != 0 {
            return Ok(());
        }
        let received = ipc::monotonic_ns();
        cmd.seq = cmd.seq.wrapping_add(1);
        cmd.state_seq = state.seq;
        cmd.stamp_state_received_ns = received;
        // A stand-in for the control law: touch the state like a controller would.
        for (t, q) in cmd.tau.iter_mut().zip(state.q.iter()).skip(1) {
            *t = -q;
        }
        cmd.compute_ns = ipc::monotonic_ns() - received;
        tx.publish(&cmd)?;
        idle = Instant::now();
    }
}
