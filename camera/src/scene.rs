//! What the camera sees: the target marker, the floor, a wall, optional occluders.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// A sphere: centre (m) in the frame of whatever holds it, radius (m), albedo (linear RGB,
/// each in [0, 1]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// Centre, m, in the owner's frame (the target frame Σ_R for target spheres, the world
    /// for occluders).
    pub centre: Point3<f64>,
    /// Radius, m.
    pub radius: f64,
    /// Albedo, linear RGB in [0, 1].
    pub colour: [f64; 3],
}

/// The known static target: a rigid 3-D marker of coloured spheres (the frame holding them
/// is thin and is not rendered). Sphere centres are given in the target frame Σ_R.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// The spheres, each of a distinct, saturated hue, centres in Σ_R.
    pub spheres: Vec<Sphere>,
}

impl Target {
    /// The standard marker: six spheres (red, green, blue, yellow, magenta, cyan) of radius
    /// 2.5–3.5 cm, spanning about 30 cm across and 20 cm in depth, not coplanar.
    ///
    /// Σ_R axes, when the marker faces the robot: x away from the robot (depth), y left,
    /// z up; the origin is near the centroid of the sphere centres. Seen from about 1 m along
    /// +x_R no sphere hides another.
    pub fn standard() -> Self {
        let s = |x, y, z, radius, colour| Sphere {
            centre: Point3::new(x, y, z),
            radius,
            colour,
        };
        Self {
            spheres: vec![
                s(0.00, 0.12, 0.08, 0.030, [0.85, 0.12, 0.10]),  // red
                s(0.00, -0.12, 0.08, 0.030, [0.10, 0.75, 0.15]), // green
                s(0.00, 0.00, -0.12, 0.035, [0.12, 0.20, 0.85]), // blue
                s(-0.10, 0.00, 0.02, 0.025, [0.85, 0.80, 0.10]), // yellow, nearest
                s(0.10, 0.07, -0.05, 0.030, [0.80, 0.12, 0.75]), // magenta, behind
                s(0.10, -0.07, -0.05, 0.030, [0.10, 0.75, 0.80]), // cyan, behind
            ],
        }
    }
}

impl Target {
    /// The standard marker scaled by `s` (sphere centres and radii), its colours shifted by
    /// `code` places along the list (a distinct colour code for each `code` mod 6: markers
    /// with neighbouring codes have a different colour at every sphere position).
    pub fn coded(s: f64, code: usize) -> Self {
        let mut t = Self::standard();
        let colours: Vec<[f64; 3]> = t.spheres.iter().map(|sp| sp.colour).collect();
        let n = colours.len();
        for (i, sp) in t.spheres.iter_mut().enumerate() {
            sp.centre.coords *= s;
            sp.radius *= s;
            sp.colour = colours[(i + code) % n];
        }
        t
    }
}

/// A checkered floor in the plane z = 0 of the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Floor {
    /// Edge of a checker square, m.
    pub square: f64,
    /// Albedo of the two kinds of squares, linear RGB.
    pub colours: [[f64; 3]; 2],
}

/// A vertical wall, the plane x = `x` of the world, painted in vertical stripes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wall {
    /// Position along world x, m.
    pub x: f64,
    /// Stripe width along world y, m.
    pub stripe: f64,
    /// Albedo of the two kinds of stripes, linear RGB.
    pub colours: [[f64; 3]; 2],
}

/// A thin vertical post (a cylinder) from the floor up to the target origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Post {
    /// Radius, m.
    pub radius: f64,
    /// Albedo, linear RGB.
    pub colour: [f64; 3],
}

/// Everything the camera renders (its stage; not `common::Scene`, which only says where the
/// reference frame Σ_R stands): the targets at their poses, floor, wall, posts, extra
/// occluding spheres, and the light.
#[derive(Debug, Clone, PartialEq)]
pub struct Stage {
    /// The marker.
    pub target: Target,
    /// Pose of the marker's frame in the world.
    pub target_in_world: Isometry3<f64>,
    /// Further markers (each its model and the pose of its frame in the world), e.g. the
    /// markers of a course along the walking path ([`crate::course`]). Each has its post.
    pub more_targets: Vec<(Isometry3<f64>, Target)>,
    /// The floor (z = 0).
    pub floor: Floor,
    /// The wall behind the target.
    pub wall: Wall,
    /// The post holding the target, if any.
    pub post: Option<Post>,
    /// Extra spheres, centres in the world, e.g. to hide the target in tests.
    pub occluders: Vec<Sphere>,
    /// Unit direction towards the (distant) light, world frame.
    pub light: Vector3<f64>,
    /// Ambient fraction of the light, in [0, 1]; the directional part is 1 − ambient.
    pub ambient: f64,
}

impl Stage {
    /// The standard marker at `target_in_world`, a grey checkered floor of 25 cm squares, a
    /// pale striped wall 3 m beyond the target, a dark post, light from above-front-left.
    pub fn standard(target_in_world: Isometry3<f64>) -> Self {
        Self {
            target: Target::standard(),
            target_in_world,
            more_targets: Vec::new(),
            floor: Floor {
                square: 0.25,
                colours: [[0.62, 0.62, 0.60], [0.30, 0.30, 0.32]],
            },
            wall: Wall {
                x: target_in_world.translation.x + 3.0,
                stripe: 0.4,
                colours: [[0.80, 0.77, 0.71], [0.66, 0.68, 0.72]],
            },
            post: Some(Post {
                radius: 0.012,
                colour: [0.22, 0.22, 0.22],
            }),
            occluders: Vec::new(),
            light: Vector3::new(-0.5, 0.4, 1.0).normalize(),
            ambient: 0.35,
        }
    }

    /// Every marker with its pose in the world: `target`, then `more_targets`.
    pub fn placements(&self) -> impl Iterator<Item = (&Isometry3<f64>, &Target)> {
        std::iter::once((&self.target_in_world, &self.target))
            .chain(self.more_targets.iter().map(|(p, t)| (p, t)))
    }

    /// The standard scene with the marker facing the robot, its origin `distance` m ahead of
    /// the world origin along x at height `height` m.
    pub fn ahead(distance: f64, height: f64) -> Self {
        Self::standard(Isometry3::from_parts(
            Translation3::new(distance, 0.0, height),
            UnitQuaternion::identity(),
        ))
    }
}
