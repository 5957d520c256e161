//! Forward kinematics (Sec. 3.1): link poses from the root outward, frame positions and the
//! point Jacobians used by Eq. (7).

use nalgebra::{Matrix3, Vector3};

use crate::tree::{axis_angle, JointKind};
use crate::{Data, DynamicsError, Model};

pub(crate) fn check(what: &'static str, v: &[f64], n: usize) -> Result<(), DynamicsError> {
    if v.len() != n {
        return Err(DynamicsError::SizeMismatch {
            what,
            expected: n,
            got: v.len(),
        });
    }
    if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(DynamicsError::NotFinite { what, index, value });
    }
    Ok(())
}

/// Relative poses only: `data.rot[i]`, `data.pos[i]` of link i in its parent's frame.
pub fn relative_poses(model: &Model, data: &mut Data, q: &[f64]) {
    for (i, j) in model.joints.iter().enumerate() {
        match j.kind {
            JointKind::Revolute if data.coordinate_axis[i].is_some() => {
                // axis_angle's short way, its cos and sin kept for world_poses.
                let (k, sign) = data.coordinate_axis[i].unwrap_or((0, 1.0));
                let (s, c) = q[i].sin_cos();
                let s = s * sign;
                data.cos_sin[i] = [c, s];
                data.rot[i] = match k {
                    0 => Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c),
                    1 => Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
                    _ => Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
                };
                data.pos[i] = j.placement_pos;
            }
            JointKind::Revolute => {
                let r = axis_angle(&j.axis, q[i]);
                data.rot[i] = if data.placement_identity[i] {
                    r
                } else {
                    j.placement_rot * r
                };
                data.pos[i] = j.placement_pos;
            }
            JointKind::Prismatic => {
                data.rot[i] = j.placement_rot;
                data.pos[i] = j.placement_pos + j.placement_rot * (j.axis * q[i]);
            }
        }
    }
}

/// Poses of every link in the root frame: fills `data.rot`, `data.pos`, `data.world_rot`,
/// `data.world_pos` and the world joint axes.
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) -> Result<(), DynamicsError> {
    check("q", q, model.nq())?;
    relative_poses(model, data, q);
    world_poses(model, data);
    Ok(())
}

/// World poses `data.world_rot[i]`, `data.world_pos[i]` (and the joints' world axes) from the
/// relative poses [`relative_poses`] set.
pub fn world_poses(model: &Model, data: &mut Data) {
    for (i, j) in model.joints.iter().enumerate() {
        let (r, p) = match j.parent {
            Some(p) => (data.world_rot[p], data.world_pos[p]),
            None => (Matrix3::identity(), Vector3::zeros()),
        };
        data.world_rot[i] = match data.coordinate_axis[i] {
            // R times a rotation about its own axis k: column k kept, the other two mixed
            // (the products with the rotation's zeros left out).
            Some((k, sign)) => {
                let [c, s] = data.cos_sin[i];
                let (a, b) = ((k + 1) % 3, (k + 2) % 3);
                let (ra, rb) = (r.column(a).into_owned(), r.column(b).into_owned());
                let mut w = r;
                w.set_column(a, &(ra * c + rb * s));
                w.set_column(b, &(rb * c - ra * s));
                data.world_axis[i] = r.column(k) * sign;
                w
            }
            None => {
                let w = r * data.rot[i];
                data.world_axis[i] = w * j.axis;
                w
            }
        };
        data.world_pos[i] = p + r * data.pos[i];
    }
}

/// Position in the root frame (m) of `point`, given in link `link`'s frame. Needs
/// [`forward_kinematics`] first.
pub fn point_position(data: &Data, link: usize, point: &Vector3<f64>) -> Vector3<f64> {
    data.world_pos[link] + data.world_rot[link] * point
}

/// Linear-velocity Jacobian (3×n, root frame, m/rad or m/m) of a point fixed to link `link`
/// at `world_point` (root frame): column k is ∂ṗ/∂q̇_k. Written column-major into `out`
/// (`out[3k..3k+3]` is column k). Needs [`forward_kinematics`] first.
pub fn point_jacobian(
    model: &Model,
    data: &Data,
    link: usize,
    world_point: &Vector3<f64>,
    out: &mut [f64],
) {
    out.iter_mut().for_each(|x| *x = 0.0);
    let mut k = Some(link);
    while let Some(i) = k {
        let z = data.world_axis[i];
        let col = match model.joints[i].kind {
            JointKind::Revolute => z.cross(&(world_point - data.world_pos[i])),
            JointKind::Prismatic => z,
        };
        out[3 * i..3 * i + 3].copy_from_slice(col.as_slice());
        k = model.joints[i].parent;
    }
}

/// Linear and angular velocity (root frame) of every link, from q̇: fills `data.omega` and
/// `data.vel` (here in the root frame, of each link's origin). Needs [`forward_kinematics`].
pub fn world_velocities(model: &Model, data: &mut Data, qd: &[f64]) -> Result<(), DynamicsError> {
    check("qd", qd, model.nq())?;
    for (i, j) in model.joints.iter().enumerate() {
        let (w, v, o) = match j.parent {
            Some(p) => (data.omega[p], data.vel[p], data.world_pos[p]),
            None => (Vector3::zeros(), Vector3::zeros(), Vector3::zeros()),
        };
        let z = data.world_axis[i];
        let r = data.world_pos[i] - o;
        let (wi, vi) = match j.kind {
            JointKind::Revolute => (w + z * qd[i], v + w.cross(&r)),
            JointKind::Prismatic => (w, v + w.cross(&r) + z * qd[i]),
        };
        data.omega[i] = wi;
        data.vel[i] = vi;
    }
    Ok(())
}
