//! Preallocated scratch for the algorithms (Pinocchio's `Data`): made once per model by
//! [`Data::new`], reused by every call so that a dynamics step allocates nothing.

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::Model;

/// Per-link and per-joint working storage. Unless noted, vectors are in the link's own frame.
#[derive(Debug, Clone)]
pub struct Data {
    /// Rotation of link i's frame in its parent's frame, at the current q.
    pub rot: Vec<Matrix3<f64>>,
    /// Origin of link i's frame in its parent's frame, m.
    pub pos: Vec<Vector3<f64>>,
    /// Rotation of link i's frame in the root frame.
    pub world_rot: Vec<Matrix3<f64>>,
    /// Origin of link i's frame in the root frame, m.
    pub world_pos: Vec<Vector3<f64>>,
    /// Angular velocity of link i, rad/s.
    pub omega: Vec<Vector3<f64>>,
    /// Linear velocity of link i's frame origin, m/s.
    pub vel: Vec<Vector3<f64>>,
    /// Angular acceleration of link i, rad/s².
    pub omega_dot: Vec<Vector3<f64>>,
    /// Linear acceleration of link i's origin (gravity included as a base acceleration), m/s².
    pub acc: Vec<Vector3<f64>>,
    /// Force on link i from its parent (Eq. (1)), N.
    pub force: Vec<Vector3<f64>>,
    /// Moment on link i from its parent about its origin (Eq. (2)), N·m.
    pub moment: Vec<Vector3<f64>>,
    /// Composite inertia of the subtree at i, about the root origin, root frame: mass.
    pub(crate) comp_mass: Vec<f64>,
    /// Composite first moment m·c, root frame, kg·m.
    pub(crate) comp_first: Vec<Vector3<f64>>,
    /// Joint axes in the root frame.
    pub(crate) world_axis: Vec<Vector3<f64>>,
    /// Motion subspace of each joint about the root origin, root frame: (ω, v₀).
    pub(crate) motion: Vec<[f64; 6]>,
    /// Composite rotational inertia's six entries (xx, yy, zz, xy, xz, yz), kg·m², beside
    /// `comp_first` and `comp_mass` (the mass matrix sums these).
    pub(crate) comp_sym: Vec<[f64; 6]>,
    /// For each joint i, `path[path_start[i]..path_start[i + 1]]` is i and its ancestors, i
    /// first, the root joint last.
    pub(crate) path: Vec<usize>,
    pub(crate) path_start: Vec<usize>,
    /// For a revolute joint about a coordinate axis of its own frame, placed without
    /// rotation: the axis's index (0, 1, 2) and sign; its rotation is then set from
    /// `cos_sin` by the kinematics without a general 3×3 product.
    pub(crate) coordinate_axis: Vec<Option<(usize, f64)>>,
    /// cos and sign·sin of each such joint's angle (filled by the relative poses).
    pub(crate) cos_sin: Vec<[f64; 2]>,
    /// Joint-space mass matrix M(q) (filled by [`crate::crba`]), n×n.
    pub mass_matrix: DMatrix<f64>,
    /// Its sparse L^T D L factor (filled by [`crate::forward_dynamics`]), n×n.
    pub factor: DMatrix<f64>,
    /// Joint torques or forces from the last inverse dynamics call.
    pub tau: Vec<f64>,
    /// Bias h(q, q̇) + g(q) + D q̇ from the last forward dynamics call.
    pub bias: Vec<f64>,
    /// Joint accelerations from the last forward dynamics call.
    pub qdd: Vec<f64>,
    pub(crate) zeros: Vec<f64>,
    /// The model's parent of each joint, copied here so the hot loops walk a compact array.
    pub(crate) parent: Vec<Option<usize>>,
    /// Whether each joint's placement rotation is the identity (then it is not multiplied in).
    pub(crate) placement_identity: Vec<bool>,
}

impl Data {
    /// Scratch sized for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.nq();
        let v3 = vec![Vector3::zeros(); n];
        let m3 = vec![Matrix3::identity(); n];
        Self {
            rot: m3.clone(),
            pos: v3.clone(),
            world_rot: m3,
            world_pos: v3.clone(),
            omega: v3.clone(),
            vel: v3.clone(),
            omega_dot: v3.clone(),
            acc: v3.clone(),
            force: v3.clone(),
            moment: v3.clone(),
            comp_mass: vec![0.0; n],
            comp_first: v3.clone(),
            world_axis: v3,
            motion: vec![[0.0; 6]; n],
            comp_sym: vec![[0.0; 6]; n],
            path: (0..n)
                .flat_map(|i| {
                    std::iter::successors(Some(i), |&j| model.joints[j].parent).collect::<Vec<_>>()
                })
                .collect(),
            path_start: std::iter::once(0)
                .chain((0..n).scan(0, |acc, i| {
                    *acc += std::iter::successors(Some(i), |&j| model.joints[j].parent).count();
                    Some(*acc)
                }))
                .collect(),
            coordinate_axis: model
                .joints
                .iter()
                .map(|j| {
                    let unit = (0..3).find(|&k| j.axis[k].abs() == 1.0)?;
                    let others_zero = (0..3).all(|k| k == unit || j.axis[k] == 0.0);
                    (j.kind == crate::tree::JointKind::Revolute
                        && others_zero
                        && j.placement_rot == Matrix3::identity())
                    .then(|| (unit, j.axis[unit]))
                })
                .collect(),
            cos_sin: vec![[1.0, 0.0]; n],
            mass_matrix: DMatrix::zeros(n, n),
            factor: DMatrix::zeros(n, n),
            tau: vec![0.0; n],
            bias: vec![0.0; n],
            qdd: vec![0.0; n],
            zeros: vec![0.0; n],
            parent: model.joints.iter().map(|j| j.parent).collect(),
            placement_identity: model
                .joints
                .iter()
                .map(|j| j.placement_rot == Matrix3::identity())
                .collect(),
        }
    }
}
