//! Reading and writing the URDF subset the humanoid uses: links with inertial, visual and
//! collision boxes; revolute, continuous, prismatic and fixed joints with origin, axis, limit
//! and dynamics. Fixed joints are merged: the child's inertia joins its movable ancestor and the
//! child becomes a [`Frame`]. Joint order is depth-first from the root in document order, as
//! Pinocchio's URDF parser orders them.

use std::collections::HashMap;
use std::fmt::Write as _;

use nalgebra::{Matrix3, Vector3};
use roxmltree::Node;

use crate::tree::{combine_inertia, rpy, to_rpy, BoxShape, Frame, Joint, JointKind, Link, Model};
use crate::ModelError;

struct RawLink {
    name: String,
    mass: f64,
    com: Vector3<f64>,
    inertia: Matrix3<f64>,
    visual: Vec<BoxShape>,
    collision: Vec<BoxShape>,
}

struct RawJoint {
    name: String,
    kind: Option<JointKind>, // None: fixed
    parent: String,
    child: String,
    rot: Matrix3<f64>,
    pos: Vector3<f64>,
    axis: Vector3<f64>,
    lower: f64,
    upper: f64,
    effort: f64,
    damping: f64,
}

fn attr<'a>(node: Node<'a, 'a>, name: &str, context: &str) -> Result<&'a str, ModelError> {
    node.attribute(name)
        .ok_or_else(|| ModelError::MissingAttribute {
            element: node.tag_name().name().to_string(),
            context: context.to_string(),
            attribute: name.to_string(),
        })
}

fn numbers<const N: usize>(
    node: Node,
    name: &str,
    context: &str,
    default: Option<[f64; N]>,
) -> Result<[f64; N], ModelError> {
    let text = match (node.attribute(name), default) {
        (Some(t), _) => t,
        (None, Some(d)) => return Ok(d),
        (None, None) => attr(node, name, context)?,
    };
    let bad = || ModelError::BadAttribute {
        element: node.tag_name().name().to_string(),
        context: context.to_string(),
        attribute: name.to_string(),
        value: text.to_string(),
        expected: if N == 1 {
            "a finite number".to_string()
        } else {
            format!("{N} finite numbers")
        },
    };
    let parts: Vec<&str> = text.split_whitespace().collect();
    if parts.len() != N {
        return Err(bad());
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = p.parse::<f64>().map_err(|_| bad())?;
        if !o.is_finite() {
            return Err(bad());
        }
    }
    Ok(out)
}

fn number(node: Node, name: &str, context: &str, default: Option<f64>) -> Result<f64, ModelError> {
    Ok(numbers::<1>(node, name, context, default.map(|d| [d]))?[0])
}

fn child<'a>(node: Node<'a, 'a>, tag: &str) -> Option<Node<'a, 'a>> {
    node.children().find(|c| c.has_tag_name(tag))
}

fn origin(node: Node, context: &str) -> Result<(Matrix3<f64>, Vector3<f64>), ModelError> {
    match child(node, "origin") {
        None => Ok((Matrix3::identity(), Vector3::zeros())),
        Some(o) => {
            let xyz = numbers::<3>(o, "xyz", context, Some([0.0; 3]))?;
            let r = numbers::<3>(o, "rpy", context, Some([0.0; 3]))?;
            Ok((rpy(r[0], r[1], r[2]), Vector3::from(xyz)))
        }
    }
}

fn boxes(link: Node, tag: &str, name: &str) -> Result<Vec<BoxShape>, ModelError> {
    let mut out = Vec::new();
    for g in link.children().filter(|c| c.has_tag_name(tag)) {
        let context = format!("of link `{name}`");
        let (rot, pos) = origin(g, &context)?;
        if let Some(b) = child(g, "geometry").and_then(|geo| child(geo, "box")) {
            let size = Vector3::from(numbers::<3>(b, "size", &context, None)?);
            out.push(BoxShape { pos, rot, size });
        }
    }
    Ok(out)
}

fn parse_link(node: Node) -> Result<RawLink, ModelError> {
    let name = attr(node, "name", "")?.to_string();
    let context = format!("`{name}`");
    let (mut mass, mut com, mut inertia) = (0.0, Vector3::zeros(), Matrix3::zeros());
    if let Some(inl) = child(node, "inertial") {
        let (rot, pos) = origin(inl, &context)?;
        let m = child(inl, "mass").ok_or_else(|| ModelError::MissingAttribute {
            element: "inertial".into(),
            context: context.clone(),
            attribute: "mass".into(),
        })?;
        mass = number(m, "value", &context, None)?;
        if mass.is_nan() || mass <= 0.0 {
            return Err(ModelError::BadMass { link: name, mass });
        }
        let i = child(inl, "inertia").ok_or_else(|| ModelError::MissingAttribute {
            element: "inertial".into(),
            context: context.clone(),
            attribute: "inertia".into(),
        })?;
        let g = |k: &str| number(i, k, &context, Some(0.0));
        let (ixx, iyy, izz) = (
            number(i, "ixx", &context, None)?,
            number(i, "iyy", &context, None)?,
            number(i, "izz", &context, None)?,
        );
        let (ixy, ixz, iyz) = (g("ixy")?, g("ixz")?, g("iyz")?);
        let local = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
        check_inertia(&name, &local)?;
        inertia = rot * local * rot.transpose();
        com = pos;
    }
    Ok(RawLink {
        visual: boxes(node, "visual", &name)?,
        collision: boxes(node, "collision", &name)?,
        name,
        mass,
        com,
        inertia,
    })
}

/// A physical inertia tensor is symmetric positive semi-definite and its principal moments
/// obey the triangle inequality.
fn check_inertia(link: &str, i: &Matrix3<f64>) -> Result<(), ModelError> {
    let bad = |reason: String| ModelError::BadInertia {
        link: link.to_string(),
        reason,
    };
    let eig = i.symmetric_eigen().eigenvalues;
    let scale = eig.amax().max(1e-12);
    if eig.iter().any(|&e| e < -1e-9 * scale) {
        return Err(bad(format!(
            "principal moments {:?} include a negative one",
            eig.as_slice()
        )));
    }
    let (a, b, c) = (eig[0], eig[1], eig[2]);
    let tol = 1e-9 * scale;
    if a + b < c - tol || a + c < b - tol || b + c < a - tol {
        return Err(bad(format!(
            "principal moments {:?} violate the triangle inequality",
            eig.as_slice()
        )));
    }
    Ok(())
}

fn parse_joint(node: Node) -> Result<RawJoint, ModelError> {
    let name = attr(node, "name", "")?.to_string();
    let context = format!("`{name}`");
    let kind_text = attr(node, "type", &context)?;
    let kind = match kind_text {
        "revolute" | "continuous" => Some(JointKind::Revolute),
        "prismatic" => Some(JointKind::Prismatic),
        "fixed" => None,
        other => {
            return Err(ModelError::UnsupportedJoint {
                joint: name,
                kind: other.to_string(),
            })
        }
    };
    let link_of = |tag: &str| -> Result<String, ModelError> {
        let n = child(node, tag).ok_or_else(|| ModelError::MissingAttribute {
            element: "joint".into(),
            context: context.clone(),
            attribute: tag.into(),
        })?;
        Ok(attr(n, "link", &context)?.to_string())
    };
    let (parent, childl) = (link_of("parent")?, link_of("child")?);
    let (rot, pos) = origin(node, &context)?;
    let axis = match child(node, "axis") {
        Some(a) => Vector3::from(numbers::<3>(a, "xyz", &context, Some([1.0, 0.0, 0.0]))?),
        None => Vector3::x(),
    };
    if kind.is_some() && axis.norm() < 1e-12 {
        return Err(ModelError::BadAttribute {
            element: "axis".into(),
            context,
            attribute: "xyz".into(),
            value: format!("{} {} {}", axis.x, axis.y, axis.z),
            expected: "a non-zero direction".into(),
        });
    }
    let (mut lower, mut upper, mut effort) = (f64::NEG_INFINITY, f64::INFINITY, f64::INFINITY);
    if let Some(l) = child(node, "limit") {
        if kind_text != "continuous" {
            lower = number(l, "lower", &context, Some(0.0))?;
            upper = number(l, "upper", &context, Some(0.0))?;
        }
        effort = number(l, "effort", &context, Some(f64::INFINITY))?;
    }
    let damping = match child(node, "dynamics") {
        Some(d) => number(d, "damping", &context, Some(0.0))?,
        None => 0.0,
    };
    Ok(RawJoint {
        name,
        kind,
        parent,
        child: childl,
        rot,
        pos,
        axis: axis.normalize(),
        lower,
        upper,
        effort,
        damping,
    })
}

/// Parse a URDF document into a [`Model`] with gravity (0, 0, −9.81) m/s² in the root frame.
pub fn parse(text: &str) -> Result<Model, ModelError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| ModelError::Xml(e.to_string()))?;
    let robot = doc.root_element();
    if !robot.has_tag_name("robot") {
        return Err(ModelError::NotARobot(robot.tag_name().name().to_string()));
    }
    let robot_name = robot.attribute("name").unwrap_or("robot").to_string();
    let mut links: Vec<RawLink> = Vec::new();
    let mut by_name: HashMap<String, usize> = HashMap::new();
    for n in robot.children().filter(|c| c.has_tag_name("link")) {
        let l = parse_link(n)?;
        if by_name.insert(l.name.clone(), links.len()).is_some() {
            return Err(ModelError::DuplicateLink(l.name));
        }
        links.push(l);
    }
    let mut joints: Vec<RawJoint> = Vec::new();
    let mut joint_names: HashMap<String, ()> = HashMap::new();
    let mut parent_of: Vec<Option<usize>> = vec![None; links.len()];
    for n in robot.children().filter(|c| c.has_tag_name("joint")) {
        let j = parse_joint(n)?;
        if joint_names.insert(j.name.clone(), ()).is_some() {
            return Err(ModelError::DuplicateJoint(j.name));
        }
        for l in [&j.parent, &j.child] {
            if !by_name.contains_key(l) {
                return Err(ModelError::UnknownLink {
                    joint: j.name.clone(),
                    link: l.clone(),
                });
            }
        }
        let c = by_name[&j.child];
        if let Some(prev) = parent_of[c] {
            return Err(ModelError::NotATree(format!(
                "link `{}` is the child of both `{}` and `{}`",
                j.child, joints[prev].name, j.name
            )));
        }
        if j.parent == j.child {
            return Err(ModelError::NotATree(format!(
                "joint `{}` connects link `{}` to itself",
                j.name, j.child
            )));
        }
        parent_of[c] = Some(joints.len());
        joints.push(j);
    }
    let roots: Vec<usize> = (0..links.len())
        .filter(|&i| parent_of[i].is_none())
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err(ModelError::NotATree(
                "every link has a parent: the joints form a cycle".into(),
            ))
        }
        many => {
            let names: Vec<&str> = many.iter().map(|&i| links[i].name.as_str()).collect();
            return Err(ModelError::NotATree(format!(
                "several root links (no parent): {}",
                names.join(", ")
            )));
        }
    };

    let mut model = Model {
        name: robot_name,
        root_name: links[root].name.clone(),
        joints: Vec::new(),
        links: Vec::new(),
        frames: Vec::new(),
        gravity: Vector3::new(0.0, 0.0, -9.81),
    };
    build(&links, &joints, &by_name, root, &mut model)?;
    Ok(model)
}

/// Depth-first construction of the movable tree with fixed joints merged.
struct Builder<'a> {
    links: &'a [RawLink],
    joints: &'a [RawJoint],
    by_name: &'a HashMap<String, usize>,
    children: Vec<Vec<usize>>,
    reached: usize,
}

impl Builder<'_> {
    /// Visit URDF link `li`, whose frame is (`rot`, `pos`) in the frame of movable link `owner`.
    fn visit(
        &mut self,
        model: &mut Model,
        li: usize,
        owner: Option<usize>,
        rot: Matrix3<f64>,
        pos: Vector3<f64>,
    ) {
        self.reached += 1;
        for k in self.children[li].clone() {
            let j = &self.joints[k];
            let ci = self.by_name[&j.child];
            let c = &self.links[ci];
            let (jrot, jpos) = (rot * j.rot, pos + rot * j.pos);
            match j.kind {
                None => {
                    if let Some(o) = owner {
                        let ol = &mut model.links[o];
                        let (m, com, inertia) = combine_inertia(
                            (ol.mass, ol.com, ol.inertia),
                            (
                                c.mass,
                                jpos + jrot * c.com,
                                jrot * c.inertia * jrot.transpose(),
                            ),
                        );
                        (ol.mass, ol.com, ol.inertia) = (m, com, inertia);
                        let place = |b: &BoxShape| BoxShape {
                            pos: jpos + jrot * b.pos,
                            rot: jrot * b.rot,
                            size: b.size,
                        };
                        ol.visual.extend(c.visual.iter().map(place));
                        ol.collision.extend(c.collision.iter().map(place));
                        model.frames.push(Frame {
                            name: c.name.clone(),
                            link: o,
                            pos: jpos,
                            rot: jrot,
                        });
                    }
                    self.visit(model, ci, owner, jrot, jpos);
                }
                Some(kind) => {
                    let index = model.joints.len();
                    model.joints.push(Joint {
                        name: j.name.clone(),
                        kind,
                        parent: owner,
                        axis: j.axis,
                        placement_rot: jrot,
                        placement_pos: jpos,
                        lower: j.lower,
                        upper: j.upper,
                        effort: j.effort,
                        damping: j.damping,
                    });
                    model.links.push(Link {
                        name: c.name.clone(),
                        mass: c.mass,
                        com: c.com,
                        inertia: c.inertia,
                        visual: c.visual.clone(),
                        collision: c.collision.clone(),
                    });
                    self.visit(
                        model,
                        ci,
                        Some(index),
                        Matrix3::identity(),
                        Vector3::zeros(),
                    );
                }
            }
        }
    }
}

fn build(
    links: &[RawLink],
    joints: &[RawJoint],
    by_name: &HashMap<String, usize>,
    root: usize,
    model: &mut Model,
) -> Result<(), ModelError> {
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
    for (k, j) in joints.iter().enumerate() {
        children[by_name[&j.parent]].push(k);
    }
    let mut b = Builder {
        links,
        joints,
        by_name,
        children,
        reached: 0,
    };
    b.visit(model, root, None, Matrix3::identity(), Vector3::zeros());
    if b.reached != links.len() {
        return Err(ModelError::NotATree(format!(
            "{} of {} links are not reachable from the root `{}` (a cycle)",
            links.len() - b.reached,
            links.len(),
            links[root].name
        )));
    }
    Ok(())
}

fn xyz(v: &Vector3<f64>) -> String {
    format!("{} {} {}", v.x + 0.0, v.y + 0.0, v.z + 0.0)
}

fn origin_tag(rot: &Matrix3<f64>, pos: &Vector3<f64>) -> String {
    let (r, p, y) = to_rpy(rot);
    format!(
        "<origin xyz=\"{}\" rpy=\"{} {} {}\"/>",
        xyz(pos),
        r + 0.0,
        p + 0.0,
        y + 0.0
    )
}

/// Write a model as URDF: movable joints, their links with inertial, visual and collision
/// boxes, and every frame as a massless link on a fixed joint. Values are printed with full
/// precision, so parsing the output gives back the same model.
pub fn write(model: &Model) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<?xml version=\"1.0\"?>\n<robot name=\"{}\">",
        model.name
    );
    let _ = writeln!(s, "  <link name=\"{}\"/>", model.root_name);
    for l in &model.links {
        let _ = writeln!(s, "  <link name=\"{}\">", l.name);
        if l.mass > 0.0 {
            let i = &l.inertia;
            let _ = writeln!(
                s,
                "    <inertial>\n      {}\n      <mass value=\"{}\"/>\n      <inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" iyz=\"{}\" izz=\"{}\"/>\n    </inertial>",
                origin_tag(&Matrix3::identity(), &l.com),
                l.mass,
                i[(0, 0)],
                i[(0, 1)],
                i[(0, 2)],
                i[(1, 1)],
                i[(1, 2)],
                i[(2, 2)]
            );
        }
        for (tag, shapes) in [("visual", &l.visual), ("collision", &l.collision)] {
            for b in shapes.iter() {
                let _ = writeln!(
                    s,
                    "    <{tag}>\n      {}\n      <geometry><box size=\"{}\"/></geometry>\n    </{tag}>",
                    origin_tag(&b.rot, &b.pos),
                    xyz(&b.size)
                );
            }
        }
        let _ = writeln!(s, "  </link>");
    }
    for f in &model.frames {
        let _ = writeln!(s, "  <link name=\"{}\"/>", f.name);
    }
    for (j, link) in model.joints.iter().zip(&model.links) {
        let parent = j
            .parent
            .map_or(model.root_name.as_str(), |p| model.links[p].name.as_str());
        let child = &link.name;
        let kind = match j.kind {
            JointKind::Revolute if j.lower.is_finite() || j.upper.is_finite() => "revolute",
            JointKind::Revolute => "continuous",
            JointKind::Prismatic => "prismatic",
        };
        let _ = writeln!(s, "  <joint name=\"{}\" type=\"{kind}\">", j.name);
        let _ = writeln!(
            s,
            "    <parent link=\"{parent}\"/>\n    <child link=\"{child}\"/>"
        );
        let _ = writeln!(s, "    {}", origin_tag(&j.placement_rot, &j.placement_pos));
        let _ = writeln!(s, "    <axis xyz=\"{}\"/>", xyz(&j.axis));
        let effort = if j.effort.is_finite() { j.effort } else { 1e9 };
        if kind == "continuous" {
            let _ = writeln!(s, "    <limit effort=\"{effort}\" velocity=\"30\"/>");
        } else {
            let _ = writeln!(
                s,
                "    <limit lower=\"{}\" upper=\"{}\" effort=\"{effort}\" velocity=\"30\"/>",
                j.lower, j.upper
            );
        }
        let _ = writeln!(
            s,
            "    <dynamics damping=\"{}\" friction=\"0\"/>\n  </joint>",
            j.damping
        );
    }
    for f in &model.frames {
        let _ = writeln!(
            s,
            "  <joint name=\"{}_joint\" type=\"fixed\">\n    <parent link=\"{}\"/>\n    <child link=\"{}\"/>\n    {}\n  </joint>",
            f.name,
            model.links[f.link].name,
            f.name,
            origin_tag(&f.rot, &f.pos)
        );
    }
    s.push_str("</robot>\n");
    s
}
