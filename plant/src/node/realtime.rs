//! Real time: the plant paces itself to the wall clock on an absolute schedule.
//!
//! Period k (counted from the first controller answer) is due at t0 + k·dt. The plant sleeps
//! until `--spin-us` before the deadline (freeing the core for the controller and vision on
//! a machine with few cores), then spins, collecting torques, and steps at the deadline with the
//! newest torque received.
//!
//! **Stalls.** A period that starts more than one period late is a deadline miss. The
//! schedule is not moved: the following periods are due at once, so the plant runs a burst
//! of back-to-back steps (physics costs ~15 µs a step) until it is back on time, and the
//! simulation keeps the wall clock. A stall longer than `plant.max_catch_up` is an overrun
//! instead: the plant says so, counts it, and re-anchors the schedule at now, so that the
//! time lost is not replayed in a burst; its length then shows in `drift_s` (wall time minus
//! simulated time, from the first period). The simulation never drifts silently.

use std::time::{Duration, Instant};

use anyhow::Result;
use common::msg::{PlantState, TorqueCmd};

use super::lockstep::record_answer;
use super::{RunArgs, Session};
use crate::record::Recorder;

/// An absolute schedule of periods of `dt`.
#[derive(Debug)]
pub(super) struct Schedule {
    dt: Duration,
    spin: Duration,
    max_catch_up: Duration,
    /// When the first period was due (the anchor), and when the current one is due.
    start: Option<Instant>,
    next: Option<Instant>,
    /// Wall time given up at overruns, s.
    lost: f64,
    /// Periods that started more than one period late.
    pub misses: u64,
    /// Stalls beyond `max_catch_up`, after which the schedule was re-anchored.
    pub overruns: u64,
}

impl Schedule {
    pub(super) fn new(dt: f64, args: &RunArgs, max_catch_up: f64) -> Self {
        Self {
            dt: Duration::from_secs_f64(dt),
            spin: Duration::from_micros(args.spin_us),
            max_catch_up: Duration::from_secs_f64(max_catch_up),
            start: None,
            next: None,
            lost: 0.0,
            misses: 0,
            overruns: 0,
        }
    }

    /// Starts the schedule (again) at `now`: the next period is due one period later.
    pub(super) fn anchor(&mut self, now: Instant) {
        self.start.get_or_insert(now);
        self.next = Some(now + self.dt);
    }

    /// Waits for the current period's deadline, calling `poll` while it waits (and at least
    /// once), then moves to the next period. Returns how late the deadline was met.
    pub(super) fn wait(&mut self, mut poll: impl FnMut() -> Result<()>) -> Result<Duration> {
        let Some(due) = self.next else {
            self.anchor(Instant::now());
            poll()?;
            return Ok(Duration::ZERO);
        };
        let now = Instant::now();
        if let Some(sleep_until) = due.checked_sub(self.spin) {
            if now < sleep_until {
                std::thread::sleep(sleep_until - now);
            }
        }
        loop {
            poll()?;
            if Instant::now() >= due {
                break;
            }
            core::hint::spin_loop();
        }
        let now = Instant::now();
        let late = now.duration_since(due);
        if late > self.dt {
            self.misses += 1;
        }
        if late > self.max_catch_up {
            self.overruns += 1;
            self.lost += late.as_secs_f64();
            eprintln!(
                "plant: overrun: {:.1} ms behind the schedule (more than plant.max_catch_up = \
                 {:.0} ms): re-anchored, the time is not made up",
                late.as_secs_f64() * 1e3,
                self.max_catch_up.as_secs_f64() * 1e3
            );
            self.next = Some(now + self.dt);
        } else {
            self.next = Some(due + self.dt);
        }
        Ok(late)
    }

    /// Wall time since the first period minus `sim_elapsed` (s of simulated time since it).
    pub(super) fn drift(&self, sim_elapsed: f64) -> f64 {
        self.start
            .map_or(0.0, |s| s.elapsed().as_secs_f64() - sim_elapsed)
    }

    /// Wall time given up at overruns, s.
    pub(super) fn lost(&self) -> f64 {
        self.lost
    }
}

/// The newest torque received by the deadline of `state`'s period, or `None`.
pub(super) fn answer(
    s: &mut Session,
    state: &PlantState,
    pace: &mut Schedule,
    log: &Recorder,
) -> Result<Option<TorqueCmd>> {
    let mut newest: Option<TorqueCmd> = None;
    let (run_id, k) = (s.run_id, state.seq);
    let torque = &s.ports.torque;
    let node = &mut s.node;
    let late = pace.wait(|| {
        while let Some(c) = torque.try_receive()? {
            if c.run_id != run_id {
                continue;
            }
            if c.state_seq == k {
                // The answer to this period's state: its hops, as in lockstep (one sample per
                // answered period), and when it was published. The plant sleeps until just
                // before the deadline, so it sees the torque late by design (`round_trip` and
                // `torque_to_plant` include that sleep): the control latency is the
                // controller's publish stamp minus the state's.
                record_answer(node, &c, state);
                node.hop(
                    "state_to_torque_published",
                    state.stamp_publish_ns,
                    c.stamp_publish_ns,
                );
            }
            if newest.is_none_or(|o| c.state_seq >= o.state_seq) {
                newest = Some(c);
            }
        }
        Ok(())
    })?;
    s.node.record("period_error", late.as_nanos() as i64);
    if let Some(c) = newest.filter(|c| c.state_seq == k) {
        s.node
            .hop_to_now("torque_age_at_deadline", c.stamp_publish_ns);
    }
    Ok(match newest {
        Some(c) => s.accept(c, state, log),
        None => None,
    })
}
