//! Sub-pixel polish of a searched pose: the centroids of the spheres' colours in the image,
//! and PnP on them.

use super::fitness::{ChromaImage, Fitness, Hue};
use super::geometry::{pnp, Pose};
use camera::pinhole::Camera;

/// Largest RMS reprojection error of the sphere centroids for a polished pose, pixels.
const POLISH_MAX_RMS_PX: f32 = 0.6;

/// Sub-pixel polish of `pose`: the centroid of each `active` sphere's colour in a window
/// around where `pose` projects it (pixels matching its colour, each counted once, so
/// shading does not pull the centroid), for spheres wholly in the image and mostly found;
/// then Gauss–Newton on the reprojection of their centres. `None` with fewer than four such
/// spheres or a poor reprojection.
pub(crate) fn polish(
    fitness: &Fitness,
    camera: &Camera,
    active: &[usize],
    pose: &Pose,
    frame: &ChromaImage,
) -> Option<Pose> {
    let (fx, fy, cx, cy) = (
        camera.fx as f32,
        camera.fy as f32,
        camera.cx as f32,
        camera.cy as f32,
    );
    let rot = pose.q.to_rotation_matrix().into_inner();
    let mut model = Vec::new();
    let mut seen = Vec::new();
    for &k in active {
        let s = &fitness.spheres[k];
        let c = rot * s.centre + pose.t;
        if c.z <= 2.0 * s.radius {
            continue;
        }
        let (u0, v0, r) = (
            fx * c.x / c.z + cx,
            fy * c.y / c.z + cy,
            fx * s.radius / c.z,
        );
        if r < 2.0 {
            continue;
        }
        let Some((u, v)) = colour_centroid(frame, &s.hue, (u0, v0), r) else {
            continue;
        };
        model.push(s.centre);
        seen.push((u, v));
    }
    if model.len() < 4 {
        return None;
    }
    let p = pnp(*pose, &model, &seen, camera);
    let rot = p.q.to_rotation_matrix().into_inner();
    let mut sum = 0.0;
    for (m, &(u, v)) in model.iter().zip(&seen) {
        let c = rot * m + p.t;
        sum += (fx * c.x / c.z + cx - u).powi(2) + (fy * c.y / c.z + cy - v).powi(2);
    }
    (sum / model.len() as f32 <= POLISH_MAX_RMS_PX * POLISH_MAX_RMS_PX).then_some(p)
}

/// The centroid (pixels) of the pixels matching `hue` (match > 0.2, each counted once, so
/// shading does not pull it) in a window of 1.3 radii + 1 pixel around `at`, for a sphere
/// expected there with radius `r` pixels; `None` if the window leaves the image, the count is
/// not that of a whole disk of radius `r` (partly hidden, or another blob of the colour in
/// the window) or the centroid is more than half a radius from `at`.
pub(crate) fn colour_centroid(
    frame: &ChromaImage,
    hue: &Hue,
    at: (f32, f32),
    r: f32,
) -> Option<(f32, f32)> {
    let (w, h) = (frame.width() as i32, frame.height() as i32);
    let (u0, v0) = at;
    let half = (1.3 * r + 1.0).ceil() as i32;
    let (i0, j0) = (u0.round() as i32 - half, v0.round() as i32 - half);
    if i0 < 0 || j0 < 0 || i0 + 2 * half >= w || j0 + 2 * half >= h {
        return None;
    }
    let (mut n, mut su, mut sv) = (0.0f32, 0.0f32, 0.0f32);
    for j in j0..=j0 + 2 * half {
        for i in i0..=i0 + 2 * half {
            if hue.matching(frame.at(i as usize, j as usize)) > 0.2 {
                n += 1.0;
                su += i as f32;
                sv += j as f32;
            }
        }
    }
    let area = std::f32::consts::PI * r * r;
    if !(0.7 * area..1.3 * area + 4.0).contains(&n) {
        return None;
    }
    let (u, v) = (su / n, sv / n);
    ((u - u0).hypot(v - v0) <= 0.5 * r).then_some((u, v))
}
