//! The joint-space mass matrix M(q) of Eq. (5) by the composite-rigid-body algorithm
//! (Featherstone, RBDA §6.2), in the root frame as Pinocchio does: each subtree's inertia is
//! summed about the root origin, so no transforms are needed on the way up, and
//! M[j][i] = S_jᵀ (I_c,i S_i) for every j on the path from i to the root.

use nalgebra::{Matrix3, Vector3};

use crate::kinematics::{check, relative_poses, world_poses};
use crate::model::JointKind;
use crate::{Data, DynamicsError, Model};

/// Fill `data.mass_matrix` with M(q) (kg·m², symmetric, n×n).
pub fn crba(model: &Model, data: &mut Data, q: &[f64]) -> Result<(), DynamicsError> {
    check("q", q, model.nq())?;
    relative_poses(model, data, q);
    world_poses(model, data);
    crba_from_poses(model, data);
    Ok(())
}

/// M(q) with `data.world_rot`, `data.world_pos`, `data.world_axis` already set.
pub(crate) fn crba_from_poses(model: &Model, data: &mut Data) {
    let n = model.nq();
    // Each link's spatial inertia about the root origin: mass, first moment m c, and the
    // rotational inertia about the origin I_c + m (|c|² 1 − c cᵀ).
    for (i, l) in model.links.iter().enumerate() {
        let r = data.world_rot[i];
        let c = data.world_pos[i] + r * l.com;
        let ic = r * l.inertia * r.transpose();
        data.comp_mass[i] = l.mass;
        data.comp_first[i] = c * l.mass;
        data.comp_inertia[i] = ic + (Matrix3::identity() * c.dot(&c) - c * c.transpose()) * l.mass;
    }
    for i in (0..n).rev() {
        if let Some(p) = model.joints[i].parent {
            data.comp_mass[p] += data.comp_mass[i];
            data.comp_first[p] = data.comp_first[p] + data.comp_first[i];
            data.comp_inertia[p] = data.comp_inertia[p] + data.comp_inertia[i];
        }
    }
    let mm = &mut data.mass_matrix;
    // Entries between joints on different branches stay 0.
    mm.fill(0.0);
    for i in 0..n {
        let (m, h, ib) = (data.comp_mass[i], data.comp_first[i], data.comp_inertia[i]);
        let z = data.world_axis[i];
        // Motion subspace of joint i about the root origin: (ω, v₀).
        let (w, v0) = match model.joints[i].kind {
            JointKind::Revolute => (z, data.world_pos[i].cross(&z)),
            JointKind::Prismatic => (Vector3::zeros(), z),
        };
        // Momentum of the composite body moving with S_i: angular L about the origin, linear p.
        let lin = v0 * m + w.cross(&h);
        let ang = ib * w + h.cross(&v0);
        let mut k = Some(i);
        while let Some(j) = k {
            let zj = data.world_axis[j];
            let value = match model.joints[j].kind {
                JointKind::Revolute => zj.dot(&ang) + data.world_pos[j].cross(&zj).dot(&lin),
                JointKind::Prismatic => zj.dot(&lin),
            };
            mm[(i, j)] = value;
            mm[(j, i)] = value;
            k = model.joints[j].parent;
        }
    }
}
