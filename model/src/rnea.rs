//! Inverse dynamics by the recursive Newton–Euler method, Eqs. (1)–(4) of the paper.
//!
//! Forward pass (Sec. 3.1): angular velocity and acceleration and the linear acceleration of
//! every link from the root outward; a branch point (link 4 feeding 5 and 8, link 10 feeding
//! 11, 14 and 17) simply hands its motion to every child. Backward pass (Sec. 3.2): the force
//! and moment each link receives from its parent, summing over all children as Eqs. (3)–(4)
//! do for the branches. Gravity enters as an upward acceleration of the root. Everything is in
//! the links' own frames, as the paper writes it.

use nalgebra::Vector3;

use crate::kinematics::{check, relative_poses};
use crate::tree::JointKind;
use crate::{Data, DynamicsError, Model};

/// τ = M(q) q̈ + h(q, q̇) + g(q): the joint torques (N·m) or forces (N) that produce `qdd`.
/// Viscous friction is *not* included (see [`inverse_dynamics_with_friction`]). Result in
/// `data.tau`; link forces and moments in `data.force`, `data.moment`.
pub fn rnea(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
) -> Result<(), DynamicsError> {
    let n = model.nq();
    check("q", q, n)?;
    check("qd", qd, n)?;
    check("qdd", qdd, n)?;
    relative_poses(model, data, q);
    rnea_passes(model, data, qd, qdd);
    Ok(())
}

/// Eq. (5) with friction: τ = M q̈ + h + g + D q̇, result in `data.tau`.
pub fn inverse_dynamics_with_friction(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
) -> Result<(), DynamicsError> {
    rnea(model, data, q, qd, qdd)?;
    for (t, (j, v)) in data.tau.iter_mut().zip(model.joints.iter().zip(qd)) {
        *t += j.damping * v;
    }
    Ok(())
}

/// The bias forces h(q, q̇) + g(q) into `data.tau`: both passes with q̈ = 0, with
/// `data.rot`/`data.pos` already set for q (what a time stepper needs besides M).
pub fn bias_passes(model: &Model, data: &mut Data, qd: &[f64]) {
    let zeros = std::mem::take(&mut data.zeros);
    rnea_passes(model, data, qd, &zeros);
    data.zeros = zeros;
}

/// Both passes, with `data.rot`/`data.pos` already set for q.
pub fn rnea_passes(model: &Model, data: &mut Data, qd: &[f64], qdd: &[f64]) {
    let g = model.gravity;
    for (i, j) in model.joints.iter().enumerate() {
        let rt = data.rot[i].transpose();
        let (w_p, wd_p, a_p) = match j.parent {
            Some(p) => (data.omega[p], data.omega_dot[p], data.acc[p]),
            None => (Vector3::zeros(), Vector3::zeros(), -g),
        };
        let r = data.pos[i];
        let w_in = rt * w_p;
        let a_origin = rt * (a_p + wd_p.cross(&r) + w_p.cross(&w_p.cross(&r)));
        let z = j.axis;
        let (w, wd, a) = match j.kind {
            JointKind::Revolute => {
                let w = w_in + z * qd[i];
                (
                    w,
                    rt * wd_p + w_in.cross(&(z * qd[i])) + z * qdd[i],
                    a_origin,
                )
            }
            JointKind::Prismatic => (
                w_in,
                rt * wd_p,
                a_origin + w_in.cross(&(z * qd[i])) * 2.0 + z * qdd[i],
            ),
        };
        data.omega[i] = w;
        data.omega_dot[i] = wd;
        data.acc[i] = a;
        // Inertial force and moment of link i (the m s̈ and I ω̇ + ω × I ω terms of Eqs. (1)–(2)).
        let l = &model.links[i];
        let a_com = a + wd.cross(&l.com) + w.cross(&w.cross(&l.com));
        let f = a_com * l.mass;
        data.force[i] = f;
        data.moment[i] = l.inertia * wd + w.cross(&(l.inertia * w)) + l.com.cross(&f);
    }
    for i in (0..model.nq()).rev() {
        let j = &model.joints[i];
        data.tau[i] = match j.kind {
            JointKind::Revolute => data.moment[i].dot(&j.axis),
            JointKind::Prismatic => data.force[i].dot(&j.axis),
        };
        if let Some(p) = j.parent {
            // Eqs. (3)–(4): a parent collects the force and moment of every child.
            let f = data.rot[i] * data.force[i];
            let m = data.rot[i] * data.moment[i] + data.pos[i].cross(&f);
            data.force[p] += f;
            data.moment[p] += m;
        }
    }
}

/// Gravity torques g(q) (N·m), in `data.tau`.
pub fn gravity_torques(model: &Model, data: &mut Data, q: &[f64]) -> Result<(), DynamicsError> {
    let n = model.nq();
    check("q", q, n)?;
    relative_poses(model, data, q);
    let zeros = std::mem::take(&mut data.zeros);
    rnea_passes(model, data, &zeros, &zeros);
    data.zeros = zeros;
    Ok(())
}
