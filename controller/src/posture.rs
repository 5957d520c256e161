//! The alternative controller: hold the posture the robot had at the first observation with
//! a joint-space PD (no vision, no walking). A safe, simple law to swap in for the VLA.

use common::N_JOINTS;

use crate::{ControlLaw, Observation};

/// PD posture hold with [`plant::sim::posture_hold`]'s gains.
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
            common::joints::swap_leg_roles(target);
        }
        self.support = Some(obs.support);
        plant::sim::posture_hold(&obs.q, &obs.qd, target, 1.0)
    }
}
