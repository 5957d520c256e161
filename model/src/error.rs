//! Errors of model loading and of the dynamics algorithms.

use thiserror::Error;

/// Why a model file could not be turned into a [`crate::Model`].
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    /// The file is not well-formed XML.
    #[error("model file is not valid XML: {0}")]
    Xml(String),
    /// The document's root element is not `<robot>`.
    #[error("model file has no <robot> root element (found <{0}>)")]
    NotARobot(String),
    /// An element lacks a required attribute.
    #[error("<{element}> {context}: missing attribute `{attribute}`")]
    MissingAttribute {
        /// Element name, e.g. `joint`.
        element: String,
        /// Which element (its name, if it has one).
        context: String,
        /// The missing attribute.
        attribute: String,
    },
    /// An attribute could not be parsed.
    #[error("<{element}> {context}: attribute `{attribute}` = {value:?} is not {expected}")]
    BadAttribute {
        /// Element name.
        element: String,
        /// Which element.
        context: String,
        /// Attribute name.
        attribute: String,
        /// Its text.
        value: String,
        /// What was expected, e.g. "three finite numbers".
        expected: String,
    },
    /// Two links share a name.
    #[error("duplicate link `{0}`")]
    DuplicateLink(String),
    /// Two joints share a name.
    #[error("duplicate joint `{0}`")]
    DuplicateJoint(String),
    /// A joint names a link that the file does not define.
    #[error("joint `{joint}` refers to link `{link}`, which is not defined")]
    UnknownLink {
        /// The joint.
        joint: String,
        /// The missing link.
        link: String,
    },
    /// A mass is zero, negative or not finite.
    #[error("link `{link}` has mass {mass}: masses must be positive and finite")]
    BadMass {
        /// The link.
        link: String,
        /// The offending value, kg.
        mass: f64,
    },
    /// An inertia tensor is not symmetric positive semi-definite or violates the triangle inequality.
    #[error("link `{link}` has an inertia tensor that no rigid body can have: {reason}")]
    BadInertia {
        /// The link.
        link: String,
        /// What is wrong.
        reason: String,
    },
    /// The joints do not form a tree (a link with two parents, a cycle, several roots, ...).
    #[error("the joints do not form a tree: {0}")]
    NotATree(String),
    /// A joint type we do not simulate.
    #[error(
        "joint `{joint}` has type `{kind}`; supported: revolute, continuous, prismatic, fixed"
    )]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its type.
        kind: String,
    },
    /// The humanoid lacks a joint, link or frame the paper's model needs.
    #[error("not the paper's humanoid: {0}")]
    NotTheHumanoid(String),
}

/// Why a dynamics call could not be carried out.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DynamicsError {
    /// A slice has the wrong length.
    #[error("{what} has {got} entries, the model has {expected} joints")]
    SizeMismatch {
        /// Which argument.
        what: &'static str,
        /// Number of joints of the model.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// An input is NaN or infinite.
    #[error("{what}[{index}] is not finite ({value})")]
    NotFinite {
        /// Which argument.
        what: &'static str,
        /// 0-based index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// The mass matrix is not positive definite (a massless chain end, or a diverged state).
    #[error("the mass matrix is not positive definite at joint {joint} (pivot {pivot})")]
    NotPositiveDefinite {
        /// 0-based joint index where the factorisation failed.
        joint: usize,
        /// The pivot found.
        pivot: f64,
    },
}
