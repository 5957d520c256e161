//! The paper's humanoid on top of the generic tree: the model rooted at either foot, the
//! planar floating base of the contact simulation, and re-rooting of a state at a support
//! switch.
//!
//! The model file is rooted at one foot (the right one in `model/humanoid.urdf`). The tree
//! rooted at the other foot is derived from it by [`Model::reroot`]: the path between the feet
//! (joints 2–7) is reversed, so joint k becomes joint 9 − k with its angle's sign flipped, and
//! joint 1 moves to the other foot's sole frame. The trunk, arms and head keep their numbers.

use common::{Side, N_JOINTS};
use nalgebra::{Matrix3, Vector3};

use crate::kinematics::{forward_kinematics, world_velocities};
use crate::tree::{Frame, Joint, JointKind, Link};
use crate::{urdf, Data, DynamicsError, Model, ModelError};

/// The model file shipped with the project (`model/humanoid.urdf`), compiled in.
pub const DEFAULT_URDF: &str = include_str!("../humanoid.urdf");

/// Number of degrees of freedom of the floating-base model: base x, base z, then q1..q17.
pub const NQ_BASE: usize = N_JOINTS + 2;

/// The humanoid rooted at each foot, fixed-base (17 joints) and planar-floating-base (19).
#[derive(Debug, Clone)]
pub struct Humanoid {
    fixed: [Model; 2],
    floating: [Model; 2],
    /// For the model rooted at side s (index 0 right, 1 left): new joint k ← (old joint, sign)
    /// of the model rooted at the other side.
    from_other: [crate::tree::JointMap; 2],
    head: [(usize, Vector3<f64>); 2],
    /// For the model rooted at side s: index of the frame where joint 1 goes when the free
    /// foot becomes the supporting foot (the other foot's sole frame).
    next_pivot: [usize; 2],
}

fn prefix(side: Side) -> &'static str {
    match side {
        Side::Right => "r",
        Side::Left => "l",
    }
}

/// Checks that a parsed model is the paper's humanoid rooted at a foot; returns that foot.
fn check_humanoid(m: &Model) -> Result<Side, ModelError> {
    let bad = |s: String| Err(ModelError::NotTheHumanoid(s));
    if m.nq() != N_JOINTS {
        return bad(format!(
            "it has {} movable joints, the paper's model has {N_JOINTS}",
            m.nq()
        ));
    }
    for (i, j) in m.joints.iter().enumerate() {
        let want = common::joints::joint_name(i);
        if j.name != want {
            let found = m.joint_index(&want).map_or("is missing".to_string(), |k| {
                format!("is number {} in tree order", k + 1)
            });
            return bad(format!(
                "joint {} in tree order is `{}`, expected `{want}` (`{want}` {found})",
                i + 1,
                j.name
            ));
        }
    }
    let support = match m.links[0].name.as_str() {
        "r_foot" => Side::Right,
        "l_foot" => Side::Left,
        other => {
            return bad(format!(
                "link 1 (the supporting foot) is `{other}`, expected `r_foot` or `l_foot`"
            ))
        }
    };
    let free_foot = format!("{}_foot", prefix(support.other()));
    if m.links[6].name != free_foot {
        return bad(format!(
            "link 7 (the free foot) is `{}`, expected `{free_foot}`",
            m.links[6].name
        ));
    }
    let sole = format!("{}_sole", prefix(support.other()));
    match m.frame_index(&sole) {
        Some(f) if m.frames[f].link == 6 => {}
        _ => {
            return bad(format!(
                "frame `{sole}` (the free foot's ground pivot) is missing or not on link 7"
            ))
        }
    }
    match m.frame_index("head_point") {
        Some(f) if m.frames[f].link == 16 => {}
        _ => return bad("frame `head_point` is missing or not on link 17 (the head)".into()),
    }
    for (k, want) in [
        (0usize, None),
        (3, Some(2usize)),
        (4, Some(3)),
        (7, Some(3)),
        (10, Some(9)),
        (13, Some(9)),
        (16, Some(9)),
    ] {
        if m.joints[k].parent != want && !(k == 0 && m.joints[0].parent.is_none()) {
            return bad(format!(
                "joint {} is not attached where Fig. 1 attaches it",
                k + 1
            ));
        }
    }
    for foot in [0usize, 6] {
        if m.links[foot].collision.is_empty() {
            return bad(format!(
                "foot `{}` has no collision box (its sole)",
                m.links[foot].name
            ));
        }
    }
    Ok(support)
}

/// Role renaming at a support switch: joint k ↔ joint 9 − k for k in 2..=7.
fn swap_name(name: &str, reversed: bool) -> String {
    match name
        .strip_prefix("joint")
        .and_then(|k| k.parse::<usize>().ok())
    {
        Some(k) if reversed && (2..=7).contains(&k) => format!("joint{}", 9 - k),
        _ => name.to_string(),
    }
}

/// The 19-DOF model with a planar floating base: prismatic x and z joints (massless links)
/// carry joint 1, whose placement offset moves onto the x joint. q_base = (x, z) of joint 1's
/// origin minus its placement in the file.
pub fn with_planar_base(m: &Model) -> Model {
    let j1 = &m.joints[0];
    let massless = |name: &str| Link {
        name: name.to_string(),
        mass: 0.0,
        com: Vector3::zeros(),
        inertia: Matrix3::zeros(),
        visual: vec![],
        collision: vec![],
    };
    let slide = |name: &str, axis: Vector3<f64>, parent: Option<usize>, pos: Vector3<f64>| Joint {
        name: name.to_string(),
        kind: JointKind::Prismatic,
        parent,
        axis,
        placement_rot: Matrix3::identity(),
        placement_pos: pos,
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        effort: 0.0,
        damping: 0.0,
    };
    let mut joints = vec![
        slide("base_x", Vector3::x(), None, j1.placement_pos),
        slide("base_z", Vector3::z(), Some(0), Vector3::zeros()),
    ];
    let mut links = vec![massless("base_x_link"), massless("base_z_link")];
    for (i, j) in m.joints.iter().enumerate() {
        let mut j = j.clone();
        j.parent = Some(j.parent.map_or(1, |p| p + 2));
        if i == 0 {
            j.placement_pos = Vector3::zeros();
        }
        joints.push(j);
        links.push(m.links[i].clone());
    }
    Model {
        joints,
        links,
        frames: m
            .frames
            .iter()
            .map(|f| Frame {
                link: f.link + 2,
                ..f.clone()
            })
            .collect(),
        ..m.clone()
    }
}

impl Humanoid {
    /// The shipped model.
    pub fn default_model() -> Result<Self, ModelError> {
        Self::from_urdf(DEFAULT_URDF)
    }

    /// Parse a URDF rooted at either foot, check it is the paper's humanoid, and derive the
    /// tree rooted at the other foot.
    pub fn from_urdf(text: &str) -> Result<Self, ModelError> {
        let m = urdf::parse(text)?;
        let side = check_humanoid(&m)?;
        let other = side.other();
        let pivot = m
            .frame_index(&format!("{}_sole", prefix(other)))
            .unwrap_or(0);
        let (o, map_to_other) = m.reroot(6, pivot, &format!("{}_sole", prefix(side)), swap_name)?;
        check_humanoid(&o)?;
        let pivot_back = o
            .frame_index(&format!("{}_sole", prefix(side)))
            .unwrap_or(0);
        let (_, map_back) =
            o.reroot(6, pivot_back, &format!("{}_sole", prefix(other)), swap_name)?;
        let head_of = |mm: &Model| {
            let f = &mm.frames[mm.frame_index("head_point").unwrap_or(0)];
            (f.link, f.pos)
        };
        let (mut fixed, mut maps) = ([m.clone(), m.clone()], [Vec::new(), Vec::new()]);
        fixed[other.index()] = o;
        maps[other.index()] = map_to_other;
        maps[side.index()] = map_back;
        let floating = [with_planar_base(&fixed[0]), with_planar_base(&fixed[1])];
        let head = [head_of(&fixed[0]), head_of(&fixed[1])];
        let next_pivot = [Side::Right, Side::Left].map(|s| {
            let m = &fixed[s.index()];
            m.frame_index(&format!("{}_sole", prefix(s.other())))
                .unwrap_or(0)
        });
        Ok(Self {
            fixed,
            floating,
            from_other: maps,
            head,
            next_pivot,
        })
    }

    /// The same humanoid with link `name`'s mass and inertia multiplied by `scale` (its centre of
    /// mass stays), for robustness experiments.
    pub fn with_link_mass_scaled(&self, name: &str, scale: f64) -> Result<Self, ModelError> {
        let mut out = self.clone();
        for m in out.fixed.iter_mut().chain(out.floating.iter_mut()) {
            let i = m
                .link_index(name)
                .ok_or_else(|| ModelError::NotTheHumanoid(format!("no link `{name}` to scale")))?;
            m.links[i].mass *= scale;
            m.links[i].inertia *= scale;
        }
        Ok(out)
    }

    /// The 17-joint model rooted at the `support` foot (joint 1 fixed to the root frame).
    pub fn fixed(&self, support: Side) -> &Model {
        &self.fixed[support.index()]
    }

    /// The wire's joint map of this robot (the contract's): for each supporting foot, which
    /// physical joint (the two links it joins) each index of `q`/`tau` is, its angle limits in
    /// that support's numbering and the torque limit the plant clamps to (the URDF's effort).
    pub fn joint_map(&self) -> common::contract::JointMap {
        let table = |side: Side| {
            let m = self.fixed(side);
            m.joints
                .iter()
                .take(N_JOINTS)
                .enumerate()
                .map(|(i, j)| common::contract::JointSpec {
                    index: i,
                    name: common::joints::joint_name(i),
                    role: common::joints::ROLES[i],
                    parent_link: j
                        .parent
                        .map_or_else(|| "ground".to_owned(), |p| m.links[p].name.clone()),
                    child_link: m.links[i].name.clone(),
                    lower: j.lower,
                    upper: j.upper,
                    torque_limit: j.effort,
                })
                .collect()
        };
        common::contract::JointMap {
            doc: "Joint arrays follow the support chain: index i (paper joint i + 1) is the \
                  joint of `role`, so which physical joint (parent_link -> child_link) it is \
                  depends on the supporting foot (`PlantState::support`). At a support switch \
                  the legs swap numbers (`leg_swap`: the value at the old index moves to the \
                  new one with its sign flipped); every other joint keeps its index and sign. \
                  Angles in rad, torques in N*m; the plant clamps each commanded torque to \
                  +-torque_limit (and flags TORQUE_CLAMPED); joint 1 is unactuated.",
            leg_swap: common::joints::LEG_SWAP
                .iter()
                .map(|&(a, b)| [a, b])
                .collect(),
            right_support: table(Side::Right),
            left_support: table(Side::Left),
        }
    }

    /// The 19-DOF planar-floating-base model rooted at the `support` foot.
    pub fn floating(&self, support: Side) -> &Model {
        &self.floating[support.index()]
    }

    /// The sole's heel and toe points (m, in the foot link's frame, on the sole's bottom face,
    /// in the sagittal plane of the ankle) of the supporting foot (link 1) and of the free foot
    /// (link 7) of the model rooted at `support`: `[[support heel, toe], [free heel, toe]]`. The
    /// plant's contact points, and where a controller's support polygon ends.
    pub fn sole_edges(&self, support: Side) -> [[Vector3<f64>; 2]; 2] {
        let m = self.fixed(support);
        [crate::links::SUPPORT_FOOT, crate::links::FREE_FOOT].map(|l| {
            let b = &m.links[l].collision[0];
            let half = b.rot * b.size * 0.5;
            let bottom = b.pos.z - half.z.abs();
            [
                Vector3::new(b.pos.x - half.x.abs(), 0.0, bottom),
                Vector3::new(b.pos.x + half.x.abs(), 0.0, bottom),
            ]
        })
    }

    /// Head reference point of the fixed model: (link index, position in that link's frame, m).
    /// Add 2 to the link index for the floating model.
    pub fn head_point(&self, support: Side) -> (usize, Vector3<f64>) {
        self.head[support.index()]
    }

    /// Carry a floating-base state (q, q̇ of [`Self::floating`]`(from)`) over to the model rooted
    /// at the other foot: every link keeps its world pose and velocity. Uses `data_from`
    /// (scratch of the `from` model) for kinematics. Writes `q_out`, `qd_out`.
    pub fn reroot_state(
        &self,
        from: Side,
        data_from: &mut Data,
        q: &[f64],
        qd: &[f64],
        q_out: &mut [f64],
        qd_out: &mut [f64],
    ) -> Result<(), DynamicsError> {
        let old = self.floating(from);
        let new = self.floating(from.other());
        crate::kinematics::check("q_out", q_out, new.nq())?;
        crate::kinematics::check("qd_out", qd_out, new.nq())?;
        forward_kinematics(old, data_from, q)?;
        world_velocities(old, data_from, qd)?;
        let map = &self.from_other[from.other().index()];
        for (k, entry) in map.iter().enumerate() {
            if let Some((old_fixed, sign)) = entry {
                q_out[k + 2] = sign * q[old_fixed + 2];
                qd_out[k + 2] = sign * qd[old_fixed + 2];
            }
        }
        // The new root: link 7 of the old tree (index 6 + 2), pivot at the new model's joint 1.
        let foot = 8;
        let f = &old.frames[self.next_pivot[from.index()]];
        let r = data_from.world_rot[foot];
        let p = data_from.world_pos[foot] + r * f.pos;
        let w = data_from.omega[foot];
        let v = data_from.vel[foot] + w.cross(&(r * f.pos));
        let place = new.joints[0].placement_pos;
        q_out[0] = p.x - place.x;
        q_out[1] = p.z - place.z;
        qd_out[0] = v.x;
        qd_out[1] = v.z;
        // Angle of the foot about joint 1's axis: R_foot = R_place · Rot(a, θ).
        let j1 = &new.joints[2];
        let rel = j1.placement_rot.transpose() * r;
        let skew = rel - rel.transpose();
        let vee = Vector3::new(skew[(2, 1)], skew[(0, 2)], skew[(1, 0)]) * 0.5;
        q_out[2] = vee.dot(&j1.axis).atan2((rel.trace() - 1.0) * 0.5);
        qd_out[2] = w.dot(&(r * j1.axis));
        Ok(())
    }
}
