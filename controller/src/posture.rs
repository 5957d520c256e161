//! The alternative controller: hold the posture the robot had at the first observation with
//! a joint-space PD (no vision, no walking). A safe, simple law to swap in for the VLA.

use common::N_JOINTS;

use crate::{ControlLaw, Observation};

/// PD posture hold. Gains per joint: legs, trunk and neck 400 N·m/rad and 20 N·m·s/rad; the
/// light arm links 10 N·m/rad and 0.3 N·m·s/rad (stiffer would be unstable at a 1 ms period).
#[derive(Debug, Clone, Default)]
pub struct PostureHold {
    target: Option<[f64; N_JOINTS]>,
    support: Option<common::Side>,
}

impl PostureHold {
    /// A posture holder that takes its target from the first observation.
    pub fn new() -> Self {
        Self::default()
    }
}

impl ControlLaw for PostureHold {
    fn torque(&mut self, obs: &Observation) -> [f64; N_JOINTS] {
        let target = self.target.get_or_insert(obs.q);
        if self.support.is_some_and(|s| s != obs.support) {
            // The legs swapped roles at a support switch: so does the held posture.
            let old = *target;
            for (from, to) in common::joints::LEG_SWAP {
                target[to] = -old[from];
            }
        }
        self.support = Some(obs.support);
        let mut tau = [0.0; N_JOINTS];
        for k in 1..N_JOINTS {
            let (kp, kd) = if (10..16).contains(&k) {
                (10.0, 0.3)
            } else {
                (400.0, 20.0)
            };
            tau[k] = kp * (target[k] - obs.q[k]) - kd * obs.qd[k];
        }
        tau
    }
}
