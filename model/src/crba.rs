//! The joint-space mass matrix M(q) of Eq. (5) by the composite-rigid-body algorithm
//! (Featherstone, RBDA §6.2), in the root frame as Pinocchio does: each subtree's inertia is
//! summed about the root origin, so no transforms are needed on the way up, and
//! M[j][i] = S_jᵀ (I_c,i S_i) for every j on the path from i to the root.

use nalgebra::Vector3;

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
    // rotational inertia about the origin I_c + m (|c|² 1 − c cᵀ), kept as its six
    // entries (xx, yy, zz, xy, xz, yz).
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
        let mut e = if diagonal {
            let d = l.inertia.diagonal();
            let mut e = [0.0; 6];
            for k in 0..3 {
                let col = r.column(k);
                let (x, y, z) = (col[0], col[1], col[2]);
                let dk = d[k];
                let (dx, dy) = (dk * x, dk * y);
                e[0] += dx * x;
                e[1] += dy * y;
                e[2] += dk * z * z;
                e[3] += dx * y;
                e[4] += dx * z;
                e[5] += dy * z;
            }
            e
        } else {
            let w = r * l.inertia * r.transpose();
            [
                w[(0, 0)],
                w[(1, 1)],
                w[(2, 2)],
                w[(0, 1)],
                w[(0, 2)],
                w[(1, 2)],
            ]
        };
        let m = l.mass;
        let (mx, my, mz) = (m * c.x, m * c.y, m * c.z);
        let (xx, yy, zz) = (mx * c.x, my * c.y, mz * c.z);
        e[0] += yy + zz;
        e[1] += xx + zz;
        e[2] += xx + yy;
        e[3] -= mx * c.y;
        e[4] -= mx * c.z;
        e[5] -= my * c.z;
        data.comp_mass[i] = m;
        data.comp_first[i] = Vector3::new(mx, my, mz);
        data.comp_sym[i] = e;
    }
    for i in (0..n).rev() {
        if let Some(p) = data.parent[i] {
            data.comp_mass[p] += data.comp_mass[i];
            data.comp_first[p] = data.comp_first[p] + data.comp_first[i];
            let (a, b) = (data.comp_sym[i], &mut data.comp_sym[p]);
            for k in 0..6 {
                b[k] += a[k];
            }
        }
    }
    // Motion subspace of every joint about the root origin, (ω, v₀), computed once.
    for i in 0..n {
        let z = data.world_axis[i];
        data.motion[i] = match model.joints[i].kind {
            JointKind::Revolute => {
                let v = data.world_pos[i].cross(&z);
                [z.x, z.y, z.z, v.x, v.y, v.z]
            }
            JointKind::Prismatic => [0.0, 0.0, 0.0, z.x, z.y, z.z],
        };
    }
    let mm = data.mass_matrix.as_mut_slice(); // column-major, n × n
                                              // Entries between joints on different branches stay 0.
    mm.fill(0.0);
    for i in 0..n {
        let (m, h, e) = (data.comp_mass[i], data.comp_first[i], data.comp_sym[i]);
        let s = data.motion[i];
        let (w, v0) = (
            Vector3::new(s[0], s[1], s[2]),
            Vector3::new(s[3], s[4], s[5]),
        );
        // Momentum of the composite body moving with S_i: angular L about the origin, linear p.
        let lin = v0 * m + w.cross(&h);
        let hv = h.cross(&v0);
        let ang = [
            e[0] * w.x + e[3] * w.y + e[4] * w.z + hv.x,
            e[3] * w.x + e[1] * w.y + e[5] * w.z + hv.y,
            e[4] * w.x + e[5] * w.y + e[2] * w.z + hv.z,
        ];
        let f = [ang[0], ang[1], ang[2], lin.x, lin.y, lin.z];
        for &j in &data.path[data.path_start[i]..data.path_start[i + 1]] {
            let sj = &data.motion[j];
            let value = sj[0] * f[0]
                + sj[1] * f[1]
                + sj[2] * f[2]
                + sj[3] * f[3]
                + sj[4] * f[4]
                + sj[5] * f[5];
            mm[i + j * n] = value;
            mm[j + i * n] = value;
        }
    }
}
