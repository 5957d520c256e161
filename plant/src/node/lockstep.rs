//! Lockstep: the plant waits for the torque answering each state.
//!
//! Before the first answer it waits as long as it takes, re-publishing its first state so that
//! a late joiner sees it. Afterwards a controller silent for `plant.lockstep_patience` of wall
//! time hands the robot to the fallback; while the fallback holds it, the plant paces itself
//! by `plant.fallback_pace` (the wall clock, or as fast as it can). A controller that answers
//! a state published since is taken back with its answer to the state the plant has just
//! published (waited for up to the patience): the first torque it applies answers the state it
//! is applied at, as every torque in lockstep does, and the plant waits again from then on.
//! (Taking the first answer that arrived instead applied a torque computed for a state up to
//! 0.1 s of free-paced simulation older, and the controller's next answer then stepped by as
//! much as its law had moved on in between.)

use std::time::Duration;

use anyhow::Result;
use common::msg::{torque_flags, PlantState, TorqueCmd};
use ipc::monotonic_ns;
use ipc::node::Node;
use ipc::service::Topic;

use super::realtime::Schedule;
use super::Session;
use crate::record::Recorder;
use sim::FallbackPace;

/// The first torque of the run, answering `state` (re-published while waiting); `None` on
/// SIGINT/SIGTERM.
pub(super) fn first_answer(
    s: &mut Session,
    state: &PlantState,
    log: &Recorder,
) -> Result<Option<TorqueCmd>> {
    let run_id = s.run_id;
    loop {
        let got = s.ports.torque.wait_for(Duration::from_millis(500), |c| {
            c.run_id == run_id && c.state_seq == state.seq
        })?;
        if let Some(c) = got {
            s.record_answer(&c, state);
            return Ok(s.accept(c, state, log));
        }
        if s.node.stop_requested() {
            return Ok(None);
        }
        s.ports.state.publish(state)?;
        s.node.refresh_outputs()?;
        let service = s.node.domain().service_name(Topic::Torque);
        s.node.note_waiting(&service, Topic::Torque);
    }
}

/// The torque for `state` in lockstep, or `None` (the fallback applies).
pub(super) fn answer(
    s: &mut Session,
    state: &PlantState,
    pace: &mut Schedule,
    log: &Recorder,
) -> Result<Option<TorqueCmd>> {
    let run_id = s.run_id;
    if s.cut_now(state.seq) {
        // The link is cut: whatever arrives is not taken, and nothing is waited for.
        while s.ports.torque.try_receive()?.is_some() {}
        return Ok(None);
    }
    if s.fallback.holds() && !s.rejoin {
        if s.cfg.fallback_pace == FallbackPace::Realtime {
            pace.wait(|| Ok(()))?;
        }
        let since = s.fallback.since_seq;
        let mut answering = false;
        while let Some(c) = s.ports.torque.try_receive()? {
            if c.run_id == run_id && c.state_seq >= since {
                if c.state_seq == state.seq {
                    s.record_answer(&c, state);
                    return Ok(s.accept(c, state, log));
                }
                answering = true;
            }
        }
        if !answering {
            return Ok(None);
        }
        // A controller answers again: take it back with its answer to this state, waited
        // for as any answer is below.
    }
    let got = s.ports.torque.wait_for(s.silence, |c| {
        c.run_id == run_id && (c.state_seq == state.seq || c.flags & torque_flags::SHUTDOWN != 0)
    })?;
    match got {
        Some(c) => {
            s.record_answer(&c, state);
            Ok(s.accept(c, state, log))
        }
        None => {
            // Silence (or a returning controller silent again): the fallback takes this
            // period; pace it from now.
            pace.anchor(std::time::Instant::now());
            s.rejoin = false;
            Ok(None)
        }
    }
}

impl Session {
    /// The hops of an answer that arrived in time for its state.
    pub(super) fn record_answer(&mut self, c: &TorqueCmd, state: &PlantState) {
        record_answer(&mut self.node, c, state);
    }
}

/// The hops of `c`, a valid answer to `state`, as the plant receives it (now): one sample of
/// each per answered period, in either mode. Anything else (an answer to another state, an
/// invalid one) records nothing.
pub(super) fn record_answer(n: &mut Node, c: &TorqueCmd, state: &PlantState) {
    if c.state_seq != state.seq || c.validate().is_err() {
        return;
    }
    let now = monotonic_ns();
    n.hop(
        "state_to_controller",
        state.stamp_publish_ns,
        c.stamp_state_received_ns,
    );
    n.hop("round_trip", state.stamp_publish_ns, now);
    n.record("controller_compute", c.compute_ns as i64);
    n.hop("torque_to_plant", c.stamp_publish_ns, now);
}
