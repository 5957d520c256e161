//! The controller host's decisions, with no I/O: which law answers a state, and with what
//! torque. The controller process ([`crate::node::serve`]) wraps it in the domain's I/O (ψ
//! intake, the wire contract, logs, timing); the in-process runner and the experiments drive
//! it directly. So a law runs through the same code in its own process and in-process: a
//! fresh law for every plant run and after every period the plant's fallback drove, the
//! standby's balance law while ψ is lost ([`crate::standby`]), the count of what went wrong.

use anyhow::Result;
use common::msg::{state_flags, HeadPose, PlantState, StateError};
use common::N_JOINTS;
use laws::{ControlLaw, Observation};
use model::Humanoid;
use serde::Serialize;

use crate::standby::Standby;

/// What a host counted over its runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Counts {
    /// Plant runs served (states of a new `run_id`).
    pub runs: u64,
    /// States out of contract (non-finite values, bad codes): not answered.
    pub bad_states: u64,
    /// Torques the law computed with a non-finite entry (answered as they are, so that the
    /// plant rejects and counts them and applies its fallback).
    pub non_finite_torques: u64,
    /// Times a fresh law took over because the plant's fallback had driven the robot in the
    /// period before a state (its `FALLBACK_ACTIVE` flag): the law's torques had not been
    /// applied, so its clock restarts where they are.
    pub fresh_after_fallback: u64,
}

/// What a state means to the host, before it is answered.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Admitted {
    /// The state starts a plant run after an earlier one: a fresh law took over.
    pub new_run: bool,
    /// The plant ended its run (`SHUTDOWN`): nothing to answer.
    pub shutdown: bool,
    /// The plant's fallback drove the period before: a fresh law took over.
    pub after_fallback: bool,
}

/// The host's decisions for one law. `M` makes a fresh law.
pub struct Host<M: Fn() -> Result<Box<dyn ControlLaw>>> {
    make: M,
    law: Box<dyn ControlLaw>,
    standby: Standby,
    run: Option<u64>,
    /// The law in charge has answered a state since it was made.
    law_used: bool,
    counts: Counts,
}

impl<M: Fn() -> Result<Box<dyn ControlLaw>>> Host<M> {
    /// The host of the laws `make` makes, on the robot `humanoid` (the standby's balance law
    /// stands it): it stands while the newest valid ψ is older than `stand_after` s of
    /// simulated time (0: never; at least a control period) and walks again after
    /// `walk_after` s of ψ no older than `psi_max_age` s.
    pub fn new(
        make: M,
        humanoid: &Humanoid,
        stand_after: f64,
        walk_after: f64,
        psi_max_age: f64,
    ) -> Result<Self> {
        let law = make()?;
        let standby = Standby::new(
            humanoid.clone(),
            stand_after,
            walk_after,
            psi_max_age,
            crate::standby::RAMP,
        )?;
        Ok(Self {
            make,
            law,
            standby,
            run: None,
            law_used: false,
            counts: Counts::default(),
        })
    }

    /// Takes in `state` before it is answered: a new `run_id` starts the run again (a fresh
    /// law after the first run; the standby forgets the run and takes the control period
    /// from the state); a state flagged `FALLBACK_ACTIVE` after the law has answered makes a
    /// fresh law; `SHUTDOWN` is not to be answered.
    pub fn admit(&mut self, state: &PlantState) -> Result<Admitted> {
        let mut out = Admitted::default();
        if self.run != Some(state.run_id) {
            if self.run.is_some() {
                self.law = (self.make)()?;
                out.new_run = true;
            }
            self.standby.reset();
            self.standby.at_least(state.dt);
            self.run = Some(state.run_id);
            self.counts.runs += 1;
            self.law_used = false;
        }
        if state.flags & state_flags::SHUTDOWN != 0 {
            out.shutdown = true;
            return Ok(out);
        }
        if state.flags & state_flags::FALLBACK_ACTIVE != 0 && self.law_used {
            self.law = (self.make)()?;
            self.standby.reset();
            self.law_used = false;
            self.counts.fresh_after_fallback += 1;
            out.after_fallback = true;
        }
        Ok(out)
    }

    /// The answer to an admitted `state` given the newest valid ψ `psi` (`None`: none valid):
    /// the observation and the torque (N·m, τ1 = 0 unless the law broke it), or why the state
    /// is out of contract (counted; not to be answered).
    pub fn answer(
        &mut self,
        state: &PlantState,
        psi: Option<&HeadPose>,
    ) -> Result<std::result::Result<(Observation, [f64; N_JOINTS]), StateError>> {
        let obs = match laws::wire::observation(state, psi) {
            Ok(o) => o,
            Err(e) => {
                self.counts.bad_states += 1;
                return Ok(Err(e));
            }
        };
        let tau = self.torque_for(&obs)?;
        Ok(Ok((obs, tau)))
    }

    /// The torque for `obs` (N·m): the law's, or the standby's balance law's while ψ is lost,
    /// through its handovers. A non-finite entry is counted, not mended.
    pub fn torque_for(&mut self, obs: &Observation) -> Result<[f64; N_JOINTS]> {
        let make = &self.make;
        let tau = self.standby.torque(obs, &mut self.law, make)?;
        self.law_used = true;
        if !tau.iter().all(|v| v.is_finite()) {
            self.counts.non_finite_torques += 1;
        }
        Ok(tau)
    }

    /// The law in charge (the walk, while the standby stands too).
    pub fn law(&self) -> &dyn ControlLaw {
        self.law.as_ref()
    }

    /// What the host counted so far.
    pub fn counts(&self) -> Counts {
        self.counts
    }

    /// Times the standby's balance law took over for want of ψ, and periods whose returning
    /// ψ it did not trust ([`Standby::entries`], [`Standby::untrusted`]).
    pub fn standby_counts(&self) -> (u64, u64) {
        (self.standby.entries, self.standby.untrusted)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;
    use std::rc::Rc;

    /// A law that answers with its own serial number at joint 2 (NaN from serial 3 on).
    struct Serial(f64);
    impl ControlLaw for Serial {
        fn torque(&mut self, _: &Observation) -> [f64; N_JOINTS] {
            let mut tau = [0.0; N_JOINTS];
            tau[1] = if self.0 >= 3.0 { f64::NAN } else { self.0 };
            tau
        }
    }

    fn state(run_id: u64, seq: u64, flags: u32) -> PlantState {
        PlantState {
            run_id,
            seq,
            dt: 0.001,
            t_sim: seq as f64 * 0.001,
            flags,
            ..PlantState::default()
        }
    }

    #[test]
    fn a_fresh_law_for_every_new_run_and_after_the_fallback_drove_but_not_before_the_law_did() {
        let made = Rc::new(Cell::new(0.0));
        let m = made.clone();
        let make = move || -> Result<Box<dyn ControlLaw>> {
            m.set(m.get() + 1.0);
            Ok(Box::new(Serial(m.get())))
        };
        let humanoid = Humanoid::default_model().expect("model");
        let mut host = Host::new(make, &humanoid, 0.0, 0.5, 0.1).expect("host");
        let tau = |host: &mut Host<_>, s: &PlantState| {
            assert!(!host.admit(s).expect("admit").shutdown);
            host.answer(s, None)
                .expect("answer")
                .expect("in contract")
                .1[1]
        };
        // A fallback flag before the law answered anything keeps the law.
        assert_eq!(
            tau(&mut host, &state(7, 0, state_flags::FALLBACK_ACTIVE)),
            1.0
        );
        assert_eq!(tau(&mut host, &state(7, 1, 0)), 1.0);
        // After it answered: a fresh one.
        let after = state(7, 2, state_flags::FALLBACK_ACTIVE);
        assert!(host.admit(&after).expect("admit").after_fallback);
        assert_eq!(
            host.answer(&after, None).expect("answer").expect("ok").1[1],
            2.0
        );
        // A new run: a fresh one (serial 3 answers NaN: counted, not mended).
        let next = state(8, 0, 0);
        assert!(host.admit(&next).expect("admit").new_run);
        assert!(host.answer(&next, None).expect("answer").expect("ok").1[1].is_nan());
        // SHUTDOWN is not answered.
        assert!(
            host.admit(&state(8, 1, state_flags::SHUTDOWN))
                .expect("admit")
                .shutdown
        );
        // A state out of contract is counted and not answered.
        let mut bad = state(8, 2, 0);
        bad.q[4] = f64::INFINITY;
        host.admit(&bad).expect("admit");
        assert!(host.answer(&bad, None).expect("answer").is_err());
        assert_eq!(
            host.counts(),
            Counts {
                runs: 2,
                bad_states: 1,
                non_finite_torques: 1,
                fresh_after_fallback: 1,
            }
        );
        assert_eq!(made.get(), 3.0);
    }
}
