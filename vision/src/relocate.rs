//! Finding markers in an image from scratch, by their colours alone: the global step that
//! re-acquires a course after the tracker lost it.
//!
//! 1. Every pixel is classified to the nearest of the six marker colours (the same colour
//!    match as the estimator's fitness; too little chroma or no clear winner: none).
//! 2. Connected regions of one colour (4-neighbours) are blobs: area, centroid, and the
//!    radius of a disk of that area.
//! 3. Blobs are grouped into marker candidates: from the largest, the nearest blob of each
//!    other colour within eight radii and of a similar size joins (a marker shows each colour
//!    once).
//! 4. A candidate with at least four blobs is tried under each of the six colour codes (the
//!    code fixes which sphere each colour is): a pose from the blob centres lifted to 3-D by
//!    their sizes (absolute orientation), polished by Gauss–Newton on the reprojection error
//!    of the sphere centres. The code with the smallest error wins if that error is small.
//!
//! Which marker of the course it is (k ≡ code mod 6) is for the caller to decide, from its
//! prediction: codes repeat every six markers, so the nearest of those is taken.

use nalgebra::{Isometry3, Vector3};

use crate::camera::Camera;
use crate::estimate::{colour_match, hue_of, kabsch, pnp};
use crate::image::Image;
use crate::scene::Target;

/// A marker found in an image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sighting {
    /// Colour code (index into the codes given to [`find_markers`]).
    pub code: usize,
    /// Pose of the marker frame in the camera (translation in m).
    pub marker_in_camera: Isometry3<f64>,
    /// Blobs (spheres) it rests on.
    pub blobs: usize,
    /// Root-mean-square reprojection error of the sphere centres, pixels.
    pub rms_px: f64,
}

#[derive(Debug, Clone, Copy)]
struct Blob {
    colour: usize,
    n: f32,
    u: f32,
    v: f32,
    r: f32,
}

/// Smallest blob, pixels (a sphere of about 1.6 px radius).
const MIN_AREA: f32 = 8.0;

/// Markers in `image` seen by `camera`; `codes[c]` is the marker model of colour code `c`
/// (the colours of all codes are the same six, at different spheres). Colour thresholds as
/// in [`crate::EstimatorConfig`] (grey levels). Best first (more blobs, then smaller error).
pub fn find_markers(
    image: &Image,
    camera: &Camera,
    codes: &[Target],
    chroma_threshold: f64,
    chroma_ramp: f64,
) -> Vec<Sighting> {
    let Some(first) = codes.first() else {
        return Vec::new();
    };
    let palette: Vec<[f64; 3]> = first.spheres.iter().map(|s| s.colour).collect();
    let hues: Vec<Vector3<f32>> = palette.iter().map(|&c| hue_of(c)).collect();
    let blobs = blobs(image, &hues, chroma_threshold as f32, chroma_ramp as f32);
    let mut out = Vec::new();
    let mut used = vec![false; blobs.len()];
    for i in 0..blobs.len() {
        if used[i] {
            continue;
        }
        let b = blobs[i];
        let mut group = vec![i];
        for colour in (0..palette.len()).filter(|&c| c != b.colour) {
            let near = (0..blobs.len())
                .filter(|&j| !used[j] && blobs[j].colour == colour)
                .filter(|&j| {
                    let o = blobs[j];
                    let ratio = o.n / b.n;
                    (0.2..5.0).contains(&ratio) && (o.u - b.u).hypot(o.v - b.v) < 8.0 * b.r.max(o.r)
                })
                .min_by(|&j, &k| {
                    let d = |o: Blob| (o.u - b.u).hypot(o.v - b.v);
                    d(blobs[j]).total_cmp(&d(blobs[k]))
                });
            group.extend(near);
        }
        if group.len() < 4 {
            continue;
        }
        if let Some(s) = identify(
            &group.iter().map(|&j| blobs[j]).collect::<Vec<_>>(),
            camera,
            codes,
            &palette,
        ) {
            for &j in &group {
                used[j] = true;
            }
            out.push(s);
        }
    }
    out.sort_by(|a, b| b.blobs.cmp(&a.blobs).then(a.rms_px.total_cmp(&b.rms_px)));
    out
}

/// The blobs of the palette colours in `image`, largest first.
fn blobs(image: &Image, hues: &[Vector3<f32>], threshold: f32, ramp: f32) -> Vec<Blob> {
    let (w, h) = (image.width as usize, image.height as usize);
    let mut label = vec![u8::MAX; w * h];
    for (k, l) in label.iter_mut().enumerate() {
        let rgb = [0, 1, 2].map(|c| f32::from(image.data[3 * k + c]));
        let (mut best, mut which) = (0.5f32, u8::MAX);
        for (n, hue) in hues.iter().enumerate() {
            let m = colour_match(&rgb, hue, threshold, ramp);
            if m > best {
                (best, which) = (m, n as u8);
            }
        }
        *l = which;
    }
    // Union–find over pixels of one colour, 4-neighbours.
    let mut parent: Vec<u32> = (0..(w * h) as u32).collect();
    fn root(parent: &mut [u32], mut k: u32) -> u32 {
        while parent[k as usize] != k {
            parent[k as usize] = parent[parent[k as usize] as usize];
            k = parent[k as usize];
        }
        k
    }
    for j in 0..h {
        for i in 0..w {
            let k = j * w + i;
            if label[k] == u8::MAX {
                continue;
            }
            for n in [(i > 0).then(|| k - 1), (j > 0).then(|| k - w)]
                .into_iter()
                .flatten()
            {
                if label[n] == label[k] {
                    let (a, b) = (root(&mut parent, k as u32), root(&mut parent, n as u32));
                    if a != b {
                        parent[a.max(b) as usize] = a.min(b);
                    }
                }
            }
        }
    }
    let mut stats: std::collections::BTreeMap<u32, (usize, f32, f32, f32)> = Default::default();
    for (k, &l) in label.iter().enumerate() {
        if l == u8::MAX {
            continue;
        }
        let r = root(&mut parent, k as u32);
        let e = stats.entry(r).or_insert((usize::from(l), 0.0, 0.0, 0.0));
        e.1 += 1.0;
        e.2 += (k % w) as f32;
        e.3 += (k / w) as f32;
    }
    let mut out: Vec<Blob> = stats
        .into_values()
        .filter(|s| s.1 >= MIN_AREA)
        .map(|(colour, n, su, sv)| Blob {
            colour,
            n,
            u: su / n,
            v: sv / n,
            r: (n / std::f32::consts::PI).sqrt(),
        })
        .collect();
    out.sort_by(|a, b| b.n.total_cmp(&a.n));
    out
}

/// The code and pose that explain a group of blobs best, if well enough.
fn identify(
    group: &[Blob],
    camera: &Camera,
    codes: &[Target],
    palette: &[[f64; 3]],
) -> Option<Sighting> {
    let (fx, fy, cx, cy) = (
        camera.fx as f32,
        camera.fy as f32,
        camera.cx as f32,
        camera.cy as f32,
    );
    let mut best: Option<Sighting> = None;
    for (code, target) in codes.iter().enumerate() {
        let mut model = Vec::new();
        let mut lifted = Vec::new();
        let mut seen = Vec::new();
        for b in group {
            let Some(s) = target
                .spheres
                .iter()
                .find(|s| s.colour == palette[b.colour])
            else {
                continue;
            };
            let ray = Vector3::new((b.u - cx) / fx, (b.v - cy) / fy, 1.0).normalize();
            model.push(s.centre.coords.cast::<f32>());
            lifted.push(ray * (s.radius as f32 * fx / b.r));
            seen.push((b.u, b.v));
        }
        let Some(start) = kabsch(&model, &lifted) else {
            continue;
        };
        let pose = pnp(start, &model, &seen, camera).to_iso();
        if pose.translation.z < 0.3 {
            continue;
        }
        let mut sum = 0.0;
        for (m, &(u, v)) in model.iter().zip(&seen) {
            let p = pose * nalgebra::Point3::from(m.cast::<f64>());
            let Some((pu, pv)) = camera.project(&p) else {
                sum = f64::INFINITY;
                break;
            };
            sum += (pu - f64::from(u)).powi(2) + (pv - f64::from(v)).powi(2);
        }
        let rms = (sum / model.len() as f64).sqrt();
        if best.is_none_or(|b| rms < b.rms_px) {
            best = Some(Sighting {
                code,
                marker_in_camera: pose,
                blobs: model.len(),
                rms_px: rms,
            });
        }
    }
    // Blob centres of whole spheres are good to a fraction of a pixel; a wrong code leaves
    // pixels of error.
    let size = group.iter().map(|b| b.r).sum::<f32>() / group.len() as f32;
    best.filter(|s| s.rms_px < (0.25 * f64::from(size)).max(1.0))
}

#[cfg(test)]
mod tests {
    use nalgebra::{Translation3, UnitQuaternion};

    use super::*;
    use crate::estimate::{position_error, rotation_error};
    use crate::{Mount, Noise, Renderer, Scene};

    #[test]
    fn a_coded_marker_is_found_with_its_code_and_pose() {
        let camera = Camera::with_hfov(320, 240, 60.0);
        let codes: Vec<Target> = (0..6).map(|k| Target::coded(2.0, k)).collect();
        for code in [0usize, 3, 5] {
            // The marker 2 m ahead, a little left, turned 20°.
            let marker = nalgebra::Isometry3::from_parts(
                Translation3::new(2.0, 0.2, 1.55),
                UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), 0.35),
            );
            let mut scene = Scene::standard(marker);
            scene.target = codes[code].clone();
            let head = nalgebra::Isometry3::translation(0.0, 0.0, 1.55);
            let cam = Mount::default().camera_in_world(&head);
            let mut image = Image::new(320, 240);
            Renderer::new(camera).render(
                &scene,
                &cam,
                Some(Noise {
                    sigma: 3.0,
                    seed: 1,
                }),
                &mut image,
            );
            let found = find_markers(&image, &camera, &codes, 20.0, 50.0);
            let s = found
                .first()
                .unwrap_or_else(|| panic!("code {code}: nothing found"));
            assert_eq!(s.code, code);
            let truth = cam.inverse() * marker;
            let (pe, re) = (
                position_error(&s.marker_in_camera, &truth),
                rotation_error(&s.marker_in_camera.rotation, &truth.rotation),
            );
            // A seed for the tracker: centimetres and a few degrees.
            assert!(
                pe < 0.05 && re.to_degrees() < 5.0,
                "code {code}: {pe} m, {re} rad"
            );
        }
    }
}
