//! Handing the joints from one law to another without a jump in torque (bumpless transfer):
//! at the handover the incoming law's torque is offset by its difference from the torque
//! applied last, and the offset decays linearly to zero over a ramp of `T` seconds,
//! τ(t) = τ_in(t) + (1 − s)(τ_last − τ_in(t0)), s = (t − t0) / T. The applied torque is
//! continuous at t0, and from the first period on the incoming law acts with its full
//! feedback: only its offset is faded, never its corrections (a blend of the two laws'
//! torques instead makes them fight for the ramp: a fresh walk blended over 0.1 s with the
//! balance law that held the robot missed its first steps).
//!
//! The plant's controller swap uses it twice: when its fallback takes over from a silent
//! controller, and when a new controller answers. A handover that starts during another one
//! starts from the torque applied last, so the applied torque stays continuous however often
//! laws change. Torques are role-numbered (q2..q7 mean support ankle .. free ankle), so the
//! offset follows a support switch during the ramp ([`common::joints::swap_leg_roles`]).

use common::{Side, N_JOINTS};

use common::config::BadValue;

fn check(ramp: f64) -> Result<(), BadValue> {
    if ramp.is_finite() && ramp >= 0.0 {
        Ok(())
    } else {
        Err(BadValue {
            key: "handover.ramp".into(),
            value: ramp.to_string(),
            expected: "must be a finite duration >= 0 s".into(),
        })
    }
}

/// A bumpless torque handover between two laws.
#[derive(Debug, Clone)]
pub struct Handover {
    ramp: f64,
    /// A handover begun: its start time (s).
    begun: Option<f64>,
    /// The ramp under way: start time (s), the offset (N·m), the support it is numbered for
    /// and its duration (s).
    offset: Option<(f64, [f64; N_JOINTS], Side, f64)>,
    /// The torque returned last, N·m, and the support it was for.
    last: Option<([f64; N_JOINTS], Side)>,
}

impl Handover {
    /// Ramps of `ramp` seconds (0: switch at once). Refuses a ramp that is negative or not
    /// finite.
    pub fn new(ramp: f64) -> Result<Self, BadValue> {
        check(ramp)?;
        Ok(Self {
            ramp,
            begun: None,
            offset: None,
            last: None,
        })
    }

    /// The ramp of the handovers begun from now on, s (a ramp under way keeps its own).
    pub fn set_ramp(&mut self, ramp: f64) -> Result<(), BadValue> {
        check(ramp)?;
        self.ramp = ramp;
        Ok(())
    }

    /// The ramp's duration, s.
    pub fn ramp(&self) -> f64 {
        self.ramp
    }

    /// Hand over at time `t` (s): the next [`Self::torque`] is the incoming law's first, and it
    /// starts from the torque applied last (if any was).
    pub fn begin(&mut self, t: f64) {
        self.begun = Some(t);
    }

    /// Whether a ramp is under way (or about to start) at time `t`.
    pub fn active(&self, t: f64) -> bool {
        self.begun.is_some() || self.offset.is_some_and(|(t0, _, _, r)| t < t0 + r)
    }

    /// The torque to apply at time `t` (s) with `support` supporting, given the law in charge's
    /// torque `incoming` (N·m, role-numbered).
    pub fn torque(&mut self, t: f64, support: Side, incoming: &[f64; N_JOINTS]) -> [f64; N_JOINTS] {
        if let Some(t0) = self.begun.take() {
            self.offset = self.last.map(|(mut last, side)| {
                if side != support {
                    common::joints::swap_leg_roles(&mut last);
                }
                let mut off = [0.0; N_JOINTS];
                for (o, (l, i)) in off.iter_mut().zip(last.iter().zip(incoming)) {
                    *o = l - i;
                }
                (t0, off, support, self.ramp)
            });
        }
        let mut out = *incoming;
        match &mut self.offset {
            Some((t0, off, side, ramp)) if t < *t0 + *ramp => {
                if *side != support {
                    common::joints::swap_leg_roles(off);
                    *side = support;
                }
                let fade = 1.0 - ((t - *t0) / *ramp).clamp(0.0, 1.0);
                for (o, d) in out.iter_mut().zip(off.iter()) {
                    *o += fade * d;
                }
            }
            _ => self.offset = None,
        }
        self.last = Some((out, support));
        out
    }
}
