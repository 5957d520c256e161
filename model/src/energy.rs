//! Mechanical energy, summed link by link (independent of M(q), so it cross-checks it).

use crate::kinematics::{forward_kinematics, world_velocities};
use crate::{Data, DynamicsError, Model};

/// Kinetic and potential energy (J) at (q, q̇): Σ ½ m |v_c|² + ½ ωᵀ I ω and Σ −m g·c, with
/// the potential zero at the root origin. Fills the kinematics of `data`.
pub fn energy(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
) -> Result<(f64, f64), DynamicsError> {
    forward_kinematics(model, data, q)?;
    world_velocities(model, data, qd)?;
    let (mut kin, mut pot) = (0.0, 0.0);
    for (i, l) in model.links.iter().enumerate() {
        let r = data.world_rot[i];
        let c_off = r * l.com;
        let w = data.omega[i];
        let vc = data.vel[i] + w.cross(&c_off);
        let ic = r * l.inertia * r.transpose();
        kin += 0.5 * l.mass * vc.dot(&vc) + 0.5 * w.dot(&(ic * w));
        pot -= l.mass * model.gravity.dot(&(data.world_pos[i] + c_off));
    }
    Ok((kin, pot))
}
