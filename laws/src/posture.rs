//! The alternative controller: hold the posture the robot had at the first observation with
//! a joint-space PD (no vision, no walking). A safe, simple law to swap in for the VLA.

use common::N_JOINTS;

use crate::{ControlLaw, Observation};

/// PD posture hold with [`posture_hold`]'s gains.
#[derive(Debug, Clone)]
pub struct PostureHold {
    target: Option<[f64; N_JOINTS]>,
    support: Option<common::Side>,
    gain: f64,
}

impl Default for PostureHold {
    fn default() -> Self {
        Self::with_gain(1.0)
    }
}

impl PostureHold {
    /// A posture holder that takes its target from the first observation.
    pub fn new() -> Self {
        Self::default()
    }

    /// The same with [`posture_hold`]'s gains scaled by `gain`.
    pub fn with_gain(gain: f64) -> Self {
        Self {
            target: None,
            support: None,
            gain,
        }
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
        posture_hold(&obs.q, &obs.qd, target, self.gain)
    }
}

/// A PD holding the joint angles `target` (rad): 400 N·m/rad and 20 N·m·s/rad on legs, trunk and
/// neck, 10 N·m/rad and 0.3 N·m·s/rad on the light arm links (stiffer would be unstable at a
/// 1 ms period), all times `gain`; zero torque on joint 1. The plant's fallback and
/// [`PostureHold`] both use it.
pub fn posture_hold(
    q: &[f64; N_JOINTS],
    qd: &[f64; N_JOINTS],
    target: &[f64; N_JOINTS],
    gain: f64,
) -> [f64; N_JOINTS] {
    let mut tau = [0.0; N_JOINTS];
    for k in 1..N_JOINTS {
        let (kp, kd) = if (10..16).contains(&k) {
            (10.0, 0.3)
        } else {
            (400.0, 20.0)
        };
        tau[k] = gain * (kp * (target[k] - q[k]) - kd * qd[k]);
    }
    tau
}
