//! Forward dynamics: q̈ = M(q)⁻¹ (τ − h(q, q̇) − g(q) − D q̇), Eq. (5) solved for q̈.
//!
//! M comes from [`crate::crba`], the bias from the Newton–Euler passes with q̈ = 0, and M is
//! factored as Lᵀ D L exploiting the tree's sparsity (RBDA §6.5): fill-in stays on the branches,
//! so a branch's joints never touch another branch's.

use crate::crba::crba_from_poses;
use crate::kinematics::{check, relative_poses, world_poses};
use crate::rnea::rnea_passes;
use crate::{Data, DynamicsError, Model};

/// Accelerations for torques `tau` (N·m); result in `data.qdd`, M(q) in `data.mass_matrix`,
/// h + g + D q̇ in `data.bias`.
pub fn forward_dynamics(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
) -> Result<(), DynamicsError> {
    let n = model.nq();
    check("q", q, n)?;
    check("qd", qd, n)?;
    check("tau", tau, n)?;
    relative_poses(model, data, q);
    world_poses(model, data);
    crba_from_poses(model, data);
    let zeros = std::mem::take(&mut data.zeros);
    rnea_passes(model, data, qd, &zeros);
    data.zeros = zeros;
    for i in 0..n {
        data.bias[i] = data.tau[i] + model.joints[i].damping * qd[i];
        data.qdd[i] = tau[i] - data.bias[i];
    }
    data.factor.copy_from(&data.mass_matrix);
    ltdl_on_paths(data)?;
    solve_on_paths(data);
    Ok(())
}

/// [`ltdl`] of `data.factor`, walking each joint's ancestors from `data.path` (the same
/// operations in the same order).
fn ltdl_on_paths(data: &mut Data) -> Result<(), DynamicsError> {
    let n = data.parent.len();
    let h = data.factor.as_mut_slice();
    for k in (0..n).rev() {
        let d = h[k + k * n];
        if d.is_nan() || d <= 0.0 || d.is_infinite() {
            return Err(DynamicsError::NotPositiveDefinite { joint: k, pivot: d });
        }
        // k's ancestors; an ancestor's own are the rest of k's path.
        let up = &data.path[data.path_start[k] + 1..data.path_start[k + 1]];
        for (at, &ii) in up.iter().enumerate() {
            let a = h[k + ii * n] / d;
            for &jj in &up[at..] {
                h[ii + jj * n] -= a * h[k + jj * n];
            }
            h[k + ii * n] = a;
        }
    }
    Ok(())
}

/// [`ltdl_solve`] of `data.qdd` with `data.factor`, on `data.path`.
fn solve_on_paths(data: &mut Data) {
    let n = data.parent.len();
    let h = data.factor.as_slice();
    let b = &mut data.qdd;
    for i in (0..n).rev() {
        let bi = b[i];
        for &jj in &data.path[data.path_start[i] + 1..data.path_start[i + 1]] {
            b[jj] -= h[i + jj * n] * bi;
        }
    }
    for (i, bi) in b.iter_mut().enumerate() {
        *bi /= h[i + i * n];
    }
    for i in 0..n {
        let mut acc = b[i];
        for &jj in &data.path[data.path_start[i] + 1..data.path_start[i + 1]] {
            acc -= h[i + jj * n] * b[jj];
        }
        b[i] = acc;
    }
}

/// In-place sparse factorisation H = Lᵀ D L (RBDA Table 6.3): afterwards `h[(k, k)]` holds
/// D_k and `h[(k, i)]` for ancestors i of k holds L_ki. Only the lower triangle is used.
pub fn ltdl(model: &Model, h: &mut nalgebra::DMatrix<f64>) -> Result<(), DynamicsError> {
    let n = model.nq();
    let h = h.as_mut_slice(); // column-major: (r, c) at r + c n
    for k in (0..n).rev() {
        let d = h[k + k * n];
        if d.is_nan() || d <= 0.0 || d.is_infinite() {
            return Err(DynamicsError::NotPositiveDefinite { joint: k, pivot: d });
        }
        let mut i = model.joints[k].parent;
        while let Some(ii) = i {
            let a = h[k + ii * n] / d;
            let mut j = Some(ii);
            while let Some(jj) = j {
                h[ii + jj * n] -= a * h[k + jj * n];
                j = model.joints[jj].parent;
            }
            h[k + ii * n] = a;
            i = model.joints[ii].parent;
        }
    }
    Ok(())
}

/// Solve (Lᵀ D L) x = b in place with a factor from [`ltdl`].
pub fn ltdl_solve(model: &Model, h: &nalgebra::DMatrix<f64>, b: &mut [f64]) {
    let n = model.nq();
    let h = h.as_slice();
    for i in (0..n).rev() {
        let bi = b[i];
        let mut j = model.joints[i].parent;
        while let Some(jj) = j {
            b[jj] -= h[i + jj * n] * bi;
            j = model.joints[jj].parent;
        }
    }
    for (i, bi) in b.iter_mut().enumerate() {
        *bi /= h[i + i * n];
    }
    for i in 0..n {
        let mut j = model.joints[i].parent;
        let mut acc = b[i];
        while let Some(jj) = j {
            acc -= h[i + jj * n] * b[jj];
            j = model.joints[jj].parent;
        }
        b[i] = acc;
    }
}
