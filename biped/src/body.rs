//! Variations of the body that the paper does not give (segment inertias, foot geometry), as
//! edits of the model file: `biped identify` sweeps them. Table 1's lengths and masses are
//! never changed; the edited text is parsed by the same loader as `model/humanoid.urdf`.

use std::ops::Range;

use anyhow::{bail, Context, Result};
use model::Humanoid;
use serde::Serialize;

/// One unknown of the body and the plausible range of its value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Param {
    /// The upper body's (link 10) inertia about its long axis (yaw, the twist), kg·m².
    TrunkYaw,
    /// Scale of the upper body's inertias about its transverse axes (pitch, roll).
    TrunkTransverse,
    /// Scale of the inertias of upper arm, lower arm and hand (all axes).
    Arms,
    /// Distance of each arm segment's (upper arm, lower arm, hand) centre of mass from its
    /// proximal joint, × the shipped mid-length (its inertia about that centre kept).
    ArmCom,
    /// Scale of the inertias of thighs and shanks (all axes).
    Legs,
    /// Scale of the head's inertias (all axes).
    Head,
    /// Foot length, heel to toe, m (the ankle stays `heel` ahead of the heel).
    FootLength,
    /// Heel: how far the heel is behind the ankle, m.
    Heel,
}

/// Every parameter, in the order of the tables.
pub const PARAMS: [Param; 8] = [
    Param::TrunkYaw,
    Param::TrunkTransverse,
    Param::Arms,
    Param::ArmCom,
    Param::Legs,
    Param::Head,
    Param::FootLength,
    Param::Heel,
];

impl Param {
    /// Its name on the command line and in tables.
    pub fn name(self) -> &'static str {
        match self {
            Param::TrunkYaw => "trunk_yaw",
            Param::TrunkTransverse => "trunk_transverse",
            Param::Arms => "arms",
            Param::ArmCom => "arm_com",
            Param::Legs => "legs",
            Param::Head => "head",
            Param::FootLength => "foot_length",
            Param::Heel => "heel",
        }
    }

    /// The parameter called `name`.
    pub fn from_name(name: &str) -> Result<Self> {
        PARAMS
            .iter()
            .copied()
            .find(|p| p.name() == name)
            .with_context(|| {
                let names: Vec<&str> = PARAMS.iter().map(|p| p.name()).collect();
                format!("no body parameter `{name}` (one of {})", names.join(", "))
            })
    }

    /// Unit of the value.
    pub fn unit(self) -> &'static str {
        match self {
            Param::TrunkYaw => "kg·m²",
            Param::FootLength | Param::Heel => "m",
            Param::ArmCom => "× mid-length",
            _ => "× box",
        }
    }

    /// The plausible range (low, high) and why. Inertias: the radii of gyration of de Leva
    /// (1996, adjusted Zatsiorsky–Seluyanov, female to male) on our segment lengths and
    /// masses, widened to include the uniform box we started from; feet: adult foot lengths
    /// for a 1.70 m body (about 0.15 of the height) and heel-to-ankle offsets.
    pub fn range(self) -> (f64, f64, &'static str) {
        match self {
            // Trunk r_long 0.147–0.169 of a 0.61 m trunk on 21.5 kg: 0.17–0.23; box 0.30.
            // Below 0.17 a rigid body with the box's transverse inertias cannot exist (izz ≥ ixx − iyy).
            Param::TrunkYaw => (
                0.17,
                0.35,
                "de Leva r_long 0.147–0.169 × trunk 0.61 m: 0.17–0.23; box 0.30",
            ),
            // Trunk r_sag, r_trans 0.292–0.328 of 0.61 m about the trunk's own COM are larger
            // than the 0.41 m box gives; the box is the low end.
            Param::TrunkTransverse => (0.8, 1.5, "box 0.53 / 0.37 kg·m² is de Leva's low end"),
            // Upper arm r 0.260–0.285 × 0.31 m: 0.015–0.018 (box 0.020); forearm
            // 0.257–0.276 × 0.24 m: 0.0053–0.0061 (box 0.0073).
            Param::Arms => (0.7, 1.1, "de Leva upper arm, forearm 0.75–0.9 of the box"),
            // Centre of mass from the proximal joint, fraction of the length: upper arm 0.436
            // (Winter) to 0.577 (de Leva), forearm 0.430 to 0.457; the hand's nearer still.
            Param::ArmCom => (
                0.85,
                1.15,
                "upper arm 0.87 (Winter) to 1.15 (de Leva) of mid-length, forearm 0.86–0.91",
            ),
            // Thigh r 0.329–0.369 × 0.38 m: 0.114–0.144 (box 0.100); shank 0.246–0.267 ×
            // 0.40 m: 0.033–0.039 (box 0.048).
            Param::Legs => (
                0.7,
                1.45,
                "de Leva thigh 1.14–1.44, shank 0.68–0.80 of the box",
            ),
            // Head r 0.261–0.315 × 0.24 m: 0.018–0.027 (box 0.031–0.034).
            Param::Head => (0.55, 1.0, "de Leva 0.6–0.85 of the box"),
            Param::FootLength => (0.20, 0.27, "adult feet 0.22–0.27 m for 1.70 m"),
            Param::Heel => (0.03, 0.07, "ankle 0.03–0.07 m ahead of the heel"),
        }
    }

    /// The shipped model's value.
    pub fn nominal(self) -> f64 {
        match self {
            Param::TrunkYaw => 0.3038666667,
            Param::FootLength => 0.22,
            Param::Heel => 0.05,
            _ => 1.0,
        }
    }
}

/// A body: the shipped model with some parameters set.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Body {
    /// (parameter, value) pairs, applied in order.
    pub set: Vec<(Param, f64)>,
}

/// The byte range of attribute `attr` of the first descendant `<tag>` of `node`.
fn attr_range(node: roxmltree::Node, tag: &str, attr: &str) -> Result<Range<usize>> {
    let n = node
        .descendants()
        .find(|n| n.has_tag_name(tag))
        .with_context(|| format!("no <{tag}> in <{}>", node.tag_name().name()))?;
    let a = n
        .attributes()
        .find(|a| a.name() == attr)
        .with_context(|| format!("<{tag}> has no `{attr}`"))?;
    Ok(a.range_value())
}

fn numbers(s: &str) -> Result<Vec<f64>> {
    s.split_whitespace()
        .map(|x| {
            x.parse::<f64>()
                .with_context(|| format!("`{x}` is not a number"))
        })
        .collect()
}

fn join(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.10}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Edits of the model text: (byte range, new text).
type Edits = Vec<(Range<usize>, String)>;

fn link<'a, 'i>(doc: &'a roxmltree::Document<'i>, name: &str) -> Result<roxmltree::Node<'a, 'i>> {
    doc.descendants()
        .find(|n| n.has_tag_name("link") && n.attribute("name") == Some(name))
        .with_context(|| format!("no link `{name}` in the model"))
}

fn scale_inertia(
    doc: &roxmltree::Document,
    text: &str,
    name: &str,
    scale: [f64; 3],
    edits: &mut Edits,
) -> Result<()> {
    let l = link(doc, name)?;
    for (attr, s) in ["ixx", "iyy", "izz"].iter().zip(scale) {
        let r = attr_range(l, "inertia", attr)?;
        let v: f64 = text[r.clone()].trim().parse()?;
        edits.push((r, format!("{:.10}", v * s)));
    }
    Ok(())
}

/// A foot of `length` with the heel `heel` behind the ankle: its box (inertial, visual,
/// collision origins and sizes) and its uniform-box inertia about the centre; the mass and the
/// 0.07 m ankle height stay.
fn foot(
    doc: &roxmltree::Document,
    text: &str,
    name: &str,
    length: f64,
    heel: f64,
    edits: &mut Edits,
) -> Result<()> {
    let l = link(doc, name)?;
    let mass: f64 = l
        .descendants()
        .find(|n| n.has_tag_name("mass"))
        .and_then(|n| n.attribute("value"))
        .context("foot without mass")?
        .parse()?;
    let mut size = None;
    for part in ["inertial", "visual", "collision"] {
        let p = l
            .children()
            .find(|n| n.has_tag_name(part))
            .with_context(|| format!("foot `{name}` has no <{part}>"))?;
        let r = attr_range(p, "origin", "xyz")?;
        let mut xyz = numbers(&text[r.clone()])?;
        xyz[0] = length / 2.0 - heel;
        edits.push((r, join(&xyz)));
        if part != "inertial" {
            let r = attr_range(p, "box", "size")?;
            let mut s = numbers(&text[r.clone()])?;
            s[0] = length;
            size = Some(s.clone());
            edits.push((r, join(&s)));
        }
    }
    let s = size.context("foot without a box")?;
    let i = [
        mass * (s[1] * s[1] + s[2] * s[2]) / 12.0,
        mass * (s[0] * s[0] + s[2] * s[2]) / 12.0,
        mass * (s[0] * s[0] + s[1] * s[1]) / 12.0,
    ];
    for (attr, v) in ["ixx", "iyy", "izz"].iter().zip(i) {
        edits.push((attr_range(l, "inertia", attr)?, format!("{v:.10}")));
    }
    Ok(())
}

impl Body {
    /// The shipped model text with this body's parameters applied.
    pub fn urdf(&self) -> Result<String> {
        let mut text = model::humanoid::DEFAULT_URDF.to_string();
        let (mut length, mut heel) = (Param::FootLength.nominal(), Param::Heel.nominal());
        let mut feet = false;
        for &(p, v) in &self.set {
            let (lo, hi, _) = p.range();
            if !(v.is_finite() && v > 0.0) {
                bail!(
                    "body parameter {} = {v}: must be > 0 (plausible {lo}–{hi})",
                    p.name()
                );
            }
            let doc = roxmltree::Document::parse(&text)?;
            let mut edits = Edits::new();
            let links: &[&str] = match p {
                Param::TrunkYaw | Param::TrunkTransverse => &["upper_body"],
                Param::Arms | Param::ArmCom => &[
                    "r_upper_arm",
                    "r_lower_arm",
                    "r_hand",
                    "l_upper_arm",
                    "l_lower_arm",
                    "l_hand",
                ],
                Param::Legs => &["r_upper_leg", "r_lower_leg", "l_upper_leg", "l_lower_leg"],
                Param::Head => &["head"],
                Param::FootLength | Param::Heel => &[],
            };
            match p {
                Param::TrunkYaw => {
                    let r = attr_range(link(&doc, "upper_body")?, "inertia", "izz")?;
                    edits.push((r, format!("{v:.10}")));
                }
                Param::TrunkTransverse => {
                    scale_inertia(&doc, &text, links[0], [v, v, 1.0], &mut edits)?
                }
                Param::Arms | Param::Legs | Param::Head => {
                    for l in links {
                        scale_inertia(&doc, &text, l, [v; 3], &mut edits)?;
                    }
                }
                Param::ArmCom => {
                    for l in links {
                        let inertial = link(&doc, l)?
                            .children()
                            .find(|n| n.has_tag_name("inertial"))
                            .with_context(|| format!("link `{l}` has no <inertial>"))?;
                        let r = attr_range(inertial, "origin", "xyz")?;
                        let mut xyz = numbers(&text[r.clone()])?;
                        xyz[2] *= v;
                        edits.push((r, join(&xyz)));
                    }
                }
                Param::FootLength => {
                    length = v;
                    feet = true;
                }
                Param::Heel => {
                    heel = v;
                    feet = true;
                }
            }
            text = apply(&text, edits);
        }
        if feet {
            if heel >= length {
                bail!("heel {heel} m is not inside a foot {length} m long");
            }
            let doc = roxmltree::Document::parse(&text)?;
            let mut edits = Edits::new();
            for name in ["r_foot", "l_foot"] {
                foot(&doc, &text, name, length, heel, &mut edits)?;
            }
            text = apply(&text, edits);
        }
        Ok(text)
    }

    /// The humanoid of [`Self::urdf`].
    pub fn humanoid(&self) -> Result<Humanoid> {
        Humanoid::from_urdf(&self.urdf()?).context("edited model")
    }

    /// `name=value, …` of the parameters set (or `shipped`).
    pub fn label(&self) -> String {
        if self.set.is_empty() {
            return "shipped".into();
        }
        self.set
            .iter()
            .map(|(p, v)| format!("{}={v}", p.name()))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

fn apply(text: &str, mut edits: Edits) -> String {
    edits.sort_by_key(|(r, _)| std::cmp::Reverse(r.start));
    let mut out = text.to_string();
    for (r, new) in edits {
        out.replace_range(r, &new);
    }
    out
}

/// `name=value` body parameters.
pub fn parse_body(items: &[String]) -> Result<Body> {
    let mut b = Body::default();
    for kv in items {
        let (k, v) = kv
            .split_once('=')
            .with_context(|| format!("--body `{kv}`: expected NAME=VALUE"))?;
        let v: f64 = v
            .trim()
            .parse()
            .with_context(|| format!("--body `{kv}`: not a number"))?;
        b.set.push((Param::from_name(k.trim())?, v));
    }
    b.humanoid()?;
    Ok(b)
}
