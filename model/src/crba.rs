//! The joint-space mass matrix M(q) of Eq. (5) by the composite-rigid-body algorithm
//! (Featherstone, RBDA §6.2), in the root frame as Pinocchio does: each subtree's inertia is
//! summed about the root origin, so no transforms are needed on the way up, and
//! M[j][i] = S_jᵀ (I_c,i S_i) for every j on the path from i to the root.

use nalgebra::{Matrix3, Vector3};

use crate::kinematics::{check, relative_poses, world_poses};
use crate::tree::JointKind;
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
pub fn crba_from_poses(model: &Model, data: &mut Data) {
    let n = model.nq();
    // Each link's spatial inertia about the root origin: mass, first moment m c, and the
    // rotational inertia about the origin I_c + m (|c|² 1 − c cᵀ).
    for (i, l) in model.links.iter().enumerate() {
        let r = data.world_rot[i];
        let c = data.world_pos[i] + r * l.com;
        // R I Rᵀ; for the usual diagonal I it is Σ I_kk r_k r_kᵀ over R's columns.
        let li = &l.inertia;
        let diagonal = li[(0, 1)] == 0.0
            && li[(0, 2)] == 0.0
            && li[(1, 2)] == 0.0
            && li[(1, 0)] == 0.0
            && li[(2, 0)] == 0.0
            && li[(2, 1)] == 0.0;
        let ic = if diagonal {
            let d = l.inertia.diagonal();
            let (c0, c1, c2) = (r.column(0), r.column(1), r.column(2));
            c0 * c0.transpose() * d.x + c1 * c1.transpose() * d.y + c2 * c2.transpose() * d.z
        } else {
            r * l.inertia * r.transpose()
        };
        data.comp_mass[i] = l.mass;
        data.comp_first[i] = c * l.mass;
        data.comp_inertia[i] = ic + (Matrix3::identity() * c.dot(&c) - c * c.transpose()) * l.mass;
    }
    for i in (0..n).rev() {
        if let Some(p) = data.parent[i] {
            data.comp_mass[p] += data.comp_mass[i];
            data.comp_first[p] = data.comp_first[p] + data.comp_first[i];
            data.comp_inertia[p] = data.comp_inertia[p] + data.comp_inertia[i];
        }
    }
    // Motion subspace of every joint about the root origin, (ω, v₀), computed once.
    for i in 0..n {
        let z = data.world_axis[i];
        (data.motion_w[i], data.motion_v[i]) = match model.joints[i].kind {
            JointKind::Revolute => (z, data.world_pos[i].cross(&z)),
            JointKind::Prismatic => (Vector3::zeros(), z),
        };
    }
    let mm = data.mass_matrix.as_mut_slice(); // column-major, n × n
                                              // Entries between joints on different branches stay 0.
    mm.fill(0.0);
    for i in 0..n {
        let (m, h, ib) = (data.comp_mass[i], data.comp_first[i], data.comp_inertia[i]);
        let (w, v0) = (data.motion_w[i], data.motion_v[i]);
        // Momentum of the composite body moving with S_i: angular L about the origin, linear p.
        let lin = v0 * m + w.cross(&h);
        let ang = ib * w + h.cross(&v0);
        let mut k = Some(i);
        while let Some(j) = k {
            let value = data.motion_w[j].dot(&ang) + data.motion_v[j].dot(&lin);
            mm[i + j * n] = value;
            mm[j + i * n] = value;
            k = data.parent[j];
        }
    }
}
