//! 0-based link indices of the tree rooted at the supporting foot, as [`crate::Humanoid`]
//! builds it: link `i` is moved by joint `i` (the joint map of `common::joints`), so its
//! frame's origin (`Data::world_pos[i]`) is that joint. The numbering is by role: when the
//! support changes, the legs swap indices.

/// The supporting foot (moved by joint 1, its pitch about the contact edge).
pub const SUPPORT_FOOT: usize = 0;
/// The support leg's shank (its origin: the support ankle).
pub const SUPPORT_SHANK: usize = 1;
/// The support leg's thigh (its origin: the support knee).
pub const SUPPORT_THIGH: usize = 2;
/// The waist (pelvis; its origin: the support hip).
pub const WAIST: usize = 3;
/// The free leg's thigh (its origin: the free hip).
pub const FREE_THIGH: usize = 4;
/// The free leg's shank (its origin: the free knee).
pub const FREE_SHANK: usize = 5;
/// The free foot (its origin: the free ankle).
pub const FREE_FOOT: usize = 6;
/// The upper body (trunk, after the twist and the lateral bend; its origin: the trunk pitch).
pub const UPPER_BODY: usize = 9;
/// The six arm links, right then left.
pub const ARMS: std::ops::Range<usize> = 10..16;
/// The head (its origin: the neck).
pub const HEAD: usize = 16;

/// The planar floating model ([`crate::Humanoid::floating`]) has this many base links (the
/// slides along the floor) before the supporting foot: link `i` of the tree is link
/// `i + BASE_LINKS` there.
pub const BASE_LINKS: usize = 2;
