//! The immutable kinematic tree (Pinocchio's `Model`): joints, links, inertias, frames.
//!
//! Joint `i` connects link `i` to its parent link `parent[i] < i` (or to the root frame when
//! `parent[i]` is `None`). Link `i`'s frame sits at joint `i` and, at q = 0, has the rotation
//! `placement_rot[i]` relative to the parent's frame. All quantities are SI: m, kg, kg·m², rad.

use nalgebra::{Matrix3, Vector3};

/// How a joint moves its child link relative to its parent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation by q (rad) about `axis`.
    Revolute,
    /// Translation by q (m) along `axis`.
    Prismatic,
}

/// One movable joint and the link it carries.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Joint name (`joint1`..`joint17` for the humanoid).
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Parent link index, `None` for a joint on the root frame.
    pub parent: Option<usize>,
    /// Unit axis in the child (joint) frame.
    pub axis: Vector3<f64>,
    /// Rotation of the joint frame in the parent link frame at q = 0.
    pub placement_rot: Matrix3<f64>,
    /// Origin of the joint frame in the parent link frame, m.
    pub placement_pos: Vector3<f64>,
    /// Lower position limit, rad or m.
    pub lower: f64,
    /// Upper position limit, rad or m.
    pub upper: f64,
    /// Torque (N·m) or force (N) limit; 0 for an unactuated joint.
    pub effort: f64,
    /// Viscous friction d_i, N·m·s/rad (or N·s/m).
    pub damping: f64,
}

/// A solid box attached to a link, for drawing and for contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxShape {
    /// Centre in the link frame, m.
    pub pos: Vector3<f64>,
    /// Orientation in the link frame.
    pub rot: Matrix3<f64>,
    /// Edge lengths along the box's own x, y, z, m.
    pub size: Vector3<f64>,
}

/// A rigid link's inertial and geometric data.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    /// Link name (e.g. `r_foot`).
    pub name: String,
    /// Mass, kg (0 only for massless frames of a planar base).
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, in the link frame, kg·m².
    pub inertia: Matrix3<f64>,
    /// Visual boxes.
    pub visual: Vec<BoxShape>,
    /// Collision boxes (the feet's soles).
    pub collision: Vec<BoxShape>,
}

/// A named point with orientation fixed to a link (URDF fixed joints become frames).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Frame name (e.g. `head_point`).
    pub name: String,
    /// Link it is fixed to.
    pub link: usize,
    /// Origin in the link frame, m.
    pub pos: Vector3<f64>,
    /// Orientation in the link frame.
    pub rot: Matrix3<f64>,
}

/// The kinematic tree. `joints[i]` carries `links[i]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// Robot name.
    pub name: String,
    /// Name of the root (world) link.
    pub root_name: String,
    /// Movable joints in tree order (`parent < child`).
    pub joints: Vec<Joint>,
    /// Links, `links[i]` moved by `joints[i]`.
    pub links: Vec<Link>,
    /// Fixed frames.
    pub frames: Vec<Frame>,
    /// Gravity in the root frame, m/s².
    pub gravity: Vector3<f64>,
}

impl Model {
    /// Number of joints (degrees of freedom).
    pub fn nq(&self) -> usize {
        self.joints.len()
    }

    /// Total mass, kg.
    pub fn total_mass(&self) -> f64 {
        self.links.iter().map(|l| l.mass).sum()
    }

    /// Index of the joint called `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Index of the link called `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Index of the frame called `name`.
    pub fn frame_index(&self, name: &str) -> Option<usize> {
        self.frames.iter().position(|f| f.name == name)
    }

    /// Link frames' rotations and origins in the root frame at q = 0.
    pub fn zero_pose(&self) -> Vec<(Matrix3<f64>, Vector3<f64>)> {
        let mut out: Vec<(Matrix3<f64>, Vector3<f64>)> = Vec::with_capacity(self.nq());
        for j in &self.joints {
            let (pr, pp) = match j.parent {
                Some(p) => out[p],
                None => (Matrix3::identity(), Vector3::zeros()),
            };
            out.push((pr * j.placement_rot, pp + pr * j.placement_pos));
        }
        out
    }

    /// The same body as a tree rooted at link `new_root`, its root joint at frame `pivot`
    /// (a frame fixed to `new_root`). The old root joint is replaced by a new one of the same
    /// kind, axis (in the root frame), limits and damping; joints on the path between the two
    /// roots are reversed (same axis, angle sign flipped, limits negated and swapped); the old
    /// root joint's location becomes a frame on the old root link named `old_pivot_name`.
    /// `rename` gives each joint its name in the new tree from its old name and whether it was
    /// reversed. Link frames keep their orientation and move to their new proximal joint.
    ///
    /// Returns the new model and, for each new joint, `(old joint index, sign)` with
    /// q_new = sign · q_old, or `None` for the new root joint.
    pub fn reroot(
        &self,
        new_root: usize,
        pivot: usize,
        old_pivot_name: &str,
        rename: impl Fn(&str, bool) -> String,
    ) -> Result<(Model, JointMap), crate::ModelError> {
        use crate::ModelError::NotATree;
        let n = self.nq();
        let roots: Vec<usize> = (0..n)
            .filter(|&i| self.joints[i].parent.is_none())
            .collect();
        if roots.len() != 1 {
            return Err(NotATree(format!(
                "re-rooting needs one root joint, found {}",
                roots.len()
            )));
        }
        let old_root = roots[0];
        if self.frames[pivot].link != new_root {
            return Err(NotATree(format!(
                "pivot frame `{}` is not on link `{}`",
                self.frames[pivot].name, self.links[new_root].name
            )));
        }
        let zero = self.zero_pose();
        // World (zero-pose) data of every joint point, axis and link.
        let joint_point = |i: usize| zero[i].1;
        let joint_axis_w = |i: usize| zero[i].0 * self.joints[i].axis;
        let pivot_w = zero[new_root].1 + zero[new_root].0 * self.frames[pivot].pos;

        // Undirected adjacency: edge = old joint index k between parent(k) and k.
        let mut adj: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n];
        for k in 0..n {
            if let Some(p) = self.joints[k].parent {
                adj[p].push((k, k));
                adj[k].push((p, k));
            }
        }
        for a in adj.iter_mut() {
            a.sort_by_key(|&(_, edge)| edge);
        }
        // DFS from the new root in the order of the old joint indices.
        let mut order: Vec<(usize, Option<usize>, Option<usize>)> = Vec::with_capacity(n); // (old link, new parent (old link), edge)
        let mut visited = vec![false; n];
        let mut stack = vec![(new_root, None::<usize>, None::<usize>)];
        while let Some((link, parent, edge)) = stack.pop() {
            if visited[link] {
                continue;
            }
            visited[link] = true;
            order.push((link, parent, edge));
            for &(nb, e) in adj[link].iter().rev() {
                if !visited[nb] {
                    stack.push((nb, Some(link), Some(e)));
                }
            }
        }
        if order.len() != n {
            return Err(NotATree(
                "not every link is reachable from the new root".into(),
            ));
        }
        let mut new_index = vec![usize::MAX; n];
        for (ni, &(old, _, _)) in order.iter().enumerate() {
            new_index[old] = ni;
        }
        // New link origins (world, zero pose): at the new proximal joint.
        let origin_w: Vec<Vector3<f64>> = order
            .iter()
            .map(|&(_, _, edge)| match edge {
                None => pivot_w,
                Some(e) => joint_point(e),
            })
            .collect();

        let mut joints = Vec::with_capacity(n);
        let mut links = Vec::with_capacity(n);
        let mut map = Vec::with_capacity(n);
        for (ni, &(old, parent, edge)) in order.iter().enumerate() {
            let r_child = zero[old].0;
            let (r_parent, o_parent) = match parent {
                Some(p) => (zero[p].0, origin_w[new_index[p]]),
                None => (Matrix3::identity(), Vector3::zeros()),
            };
            let (src, reversed, point) = match edge {
                None => (old_root, false, pivot_w),
                Some(e) => (e, self.joints[e].parent == Some(old), joint_point(e)),
            };
            let j = &self.joints[src];
            let axis_w = if edge.is_none() {
                // Root joint: keep its axis direction in the root frame.
                zero[old_root].0 * self.joints[old_root].axis
            } else {
                joint_axis_w(src)
            };
            let (lower, upper) = if reversed {
                (-j.upper, -j.lower)
            } else {
                (j.lower, j.upper)
            };
            joints.push(crate::tree::Joint {
                name: if edge.is_none() {
                    j.name.clone()
                } else {
                    rename(&j.name, reversed)
                },
                kind: j.kind,
                parent: parent.map(|p| new_index[p]),
                axis: r_child.transpose() * axis_w,
                placement_rot: r_parent.transpose() * r_child,
                placement_pos: r_parent.transpose() * (point - o_parent),
                lower,
                upper,
                effort: j.effort,
                damping: j.damping,
            });
            map.push(edge.map(|e| (e, if reversed { -1.0 } else { 1.0 })));
            let l = &self.links[old];
            let shift = r_child.transpose() * (zero[old].1 - origin_w[ni]);
            let moved = |b: &BoxShape| BoxShape {
                pos: b.pos + shift,
                ..*b
            };
            links.push(Link {
                name: l.name.clone(),
                mass: l.mass,
                com: l.com + shift,
                inertia: l.inertia,
                visual: l.visual.iter().map(moved).collect(),
                collision: l.collision.iter().map(moved).collect(),
            });
        }
        let mut frames: Vec<Frame> = self
            .frames
            .iter()
            .map(|f| {
                let nl = new_index[f.link];
                let shift = zero[f.link].0.transpose() * (zero[f.link].1 - origin_w[nl]);
                Frame {
                    name: f.name.clone(),
                    link: nl,
                    pos: f.pos + shift,
                    rot: f.rot,
                }
            })
            .collect();
        // The old root joint's location, as a frame on the old root link.
        let nl = new_index[old_root];
        let old_pivot_w = zero[old_root].1;
        frames.push(Frame {
            name: old_pivot_name.to_string(),
            link: nl,
            pos: zero[old_root].0.transpose() * (old_pivot_w - origin_w[nl]),
            rot: Matrix3::identity(),
        });
        frames.retain(|f| f.name != self.frames[pivot].name);
        Ok((
            Model {
                name: self.name.clone(),
                root_name: self.root_name.clone(),
                joints,
                links,
                frames,
                gravity: self.gravity,
            },
            map,
        ))
    }
}

/// For each joint of a re-rooted model: `Some((old joint index, sign))` with
/// q_new = sign · q_old, or `None` for the new root joint.
pub type JointMap = Vec<Option<(usize, f64)>>;

/// Skew-symmetric matrix of `v`: `skew(v) * w == v × w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rotation by `angle` (rad) about the unit `axis` (Rodrigues; a coordinate axis, as every
/// joint of the humanoid has, takes the short way).
pub fn axis_angle(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let (x, y, z) = (axis.x, axis.y, axis.z);
    if y == 0.0 && z == 0.0 && x.abs() == 1.0 {
        let s = s * x;
        return Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c);
    }
    if x == 0.0 && z == 0.0 && y.abs() == 1.0 {
        let s = s * y;
        return Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c);
    }
    if x == 0.0 && y == 0.0 && z.abs() == 1.0 {
        let s = s * z;
        return Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    }
    let k = skew(axis);
    Matrix3::identity() + k * s + k * k * (1.0 - c)
}

/// Rotation from URDF roll-pitch-yaw (fixed axes x, then y, then z): Rz(y) Ry(p) Rx(r).
pub fn rpy(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    axis_angle(&Vector3::z(), yaw)
        * axis_angle(&Vector3::y(), pitch)
        * axis_angle(&Vector3::x(), roll)
}

/// URDF roll-pitch-yaw of a rotation matrix (inverse of [`rpy`]).
pub fn to_rpy(r: &Matrix3<f64>) -> (f64, f64, f64) {
    let pitch = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
    let roll = r[(2, 1)].atan2(r[(2, 2)]);
    let yaw = r[(1, 0)].atan2(r[(0, 0)]);
    (roll, pitch, yaw)
}

/// Sum of two rigid bodies given as (mass, centre of mass, inertia about that centre) in one
/// frame: the combined mass, centre and inertia about the combined centre.
pub fn combine_inertia(
    a: (f64, Vector3<f64>, Matrix3<f64>),
    b: (f64, Vector3<f64>, Matrix3<f64>),
) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let m = a.0 + b.0;
    if m <= 0.0 {
        return (0.0, Vector3::zeros(), Matrix3::zeros());
    }
    let c = (a.1 * a.0 + b.1 * b.0) / m;
    let shift =
        |mass: f64, d: Vector3<f64>| (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * mass;
    (m, c, a.2 + shift(a.0, a.1 - c) + b.2 + shift(b.0, b.1 - c))
}
