//! Acquisition: finding the target in an image from its colours alone, without a pose to
//! start from.
//!
//! - **One marker** ([`Estimator`](super::Estimator) with `acquire`): the image is scanned
//!   for pixels of the target colours; with at least three colours present, hypotheses built
//!   from their blobs (absolute orientation of the model centres to the blob centres lifted to
//!   3-D by their apparent size, and the last good orientation placed at the blobs' centroid,
//!   both polished by PnP on the blob centres) are injected into the population.
//! - **A course** ([`find_markers`]): the global step that re-acquires a course after the
//!   tracker lost it.
//!   1. Every pixel is classified to the nearest of the six marker colours (the same colour
//!      match as the fitness; too little chroma or no clear winner: none).
//!   2. Connected regions of one colour (4-neighbours) are blobs: area, centroid, and the
//!      radius of a disk of that area.
//!   3. Blobs are grouped into marker candidates: from the largest, the nearest blob of each
//!      other colour within eight radii and of a similar size joins (a marker shows each
//!      colour once).
//!   4. A candidate with at least four blobs is tried under each of the six colour codes (the
//!      code fixes which sphere each colour is): a pose from the blob centres lifted to 3-D
//!      by their sizes (absolute orientation), polished by Gauss–Newton on the reprojection
//!      error of the sphere centres. The code with the smallest error wins if that error is
//!      small.
//!
//!   Which marker of the course it is (k ≡ code mod 6) is for the caller to decide, from its
//!   prediction: codes repeat every six markers, so the nearest of those is taken.

use nalgebra::{Isometry3, Vector3};

use super::fitness::{chroma2, ChromaImage, Fitness, Hue};
use super::geometry::{kabsch, pnp, Pose};
use camera::image::ImageView;
use camera::pinhole::Camera;
use camera::scene::Target;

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

/// A connected region of one colour.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Blob {
    /// Index of its colour in the hues it was found with.
    pub(crate) colour: usize,
    /// Area, pixels.
    pub(crate) n: f32,
    /// Centroid, pixels (column, row).
    pub(crate) u: f32,
    /// See `u`.
    pub(crate) v: f32,
    /// Radius of a disk of its area, pixels.
    pub(crate) r: f32,
}

/// Smallest blob, pixels (a sphere of about 1.6 px radius).
const MIN_AREA: f32 = 8.0;

/// Markers in `image` seen by `camera`; `codes[c]` is the marker model of colour code `c`
/// (the colours of all codes are the same six, at different spheres). Colour thresholds as
/// in [`crate::EstimatorConfig`] (grey levels). Best first (more blobs, then smaller error).
pub fn find_markers(
    image: &ImageView,
    camera: &Camera,
    codes: &[Target],
    chroma_threshold: f64,
    chroma_ramp: f64,
) -> Vec<Sighting> {
    let Some(first) = codes.first() else {
        return Vec::new();
    };
    let palette: Vec<[f64; 3]> = first.spheres.iter().map(|s| s.colour).collect();
    let hues: Vec<Hue> = palette
        .iter()
        .map(|&c| Hue::of(c, chroma_threshold as f32, chroma_ramp as f32))
        .collect();
    let blobs = blobs(&ChromaImage::of(image), &hues);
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

/// The blobs of the palette colours in `image` (at least 8 pixels each), largest first.
pub(crate) fn blobs(frame: &ChromaImage, hues: &[Hue]) -> Vec<Blob> {
    let (w, h) = (frame.width(), frame.height());
    let mut label = vec![u8::MAX; w * h];
    for (k, l) in label.iter_mut().enumerate() {
        let ab = frame.at(k % w, k / w);
        let (mut best, mut which) = (0.5f32, u8::MAX);
        for (n, hue) in hues.iter().enumerate() {
            let m = hue.matching(ab);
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

/// Blob statistics of one colour from an acquisition scan: pixel count, sums of u and v.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ColourSums {
    n: f32,
    su: f32,
    sv: f32,
}

/// Pixels (counted at full resolution) a colour needs in a scan to count as present.
const MIN_SCAN_PIXELS: f32 = 12.0;

/// Scan `frame` for pixels of the model's colours (every other pixel and row); fill `sums`
/// (one per model sphere) and return how many sphere colours were seen.
pub(crate) fn scan(fitness: &Fitness, frame: &ChromaImage, sums: &mut [ColourSums]) -> usize {
    let (w, h) = (frame.width(), frame.height());
    let c0 = fitness.threshold;
    sums.fill(ColourSums::default());
    for j in (0..h).step_by(2) {
        for i in (0..w).step_by(2) {
            let ab = frame.at(i, j);
            if chroma2(ab) < c0 * c0 {
                continue;
            }
            let (mut best, mut which) = (0.5f32, usize::MAX);
            for (n, s) in fitness.spheres.iter().enumerate() {
                let m = fitness.matching(ab, &s.hue);
                if m > best {
                    (best, which) = (m, n);
                }
            }
            if let Some(b) = sums.get_mut(which) {
                b.n += 4.0; // each scanned pixel stands for a 2×2 block
                b.su += 4.0 * i as f32;
                b.sv += 4.0 * j as f32;
            }
        }
    }
    sums.iter().filter(|b| b.n >= MIN_SCAN_PIXELS).count()
}

/// Two hypotheses from the colour sums of the last [`scan`]: the absolute orientation of the
/// model centres to the blob centres lifted to 3-D by their sizes, and `orientation` (the
/// last good one) placed so that the model centroid lands on the blobs'; both polished by PnP
/// on the blob centres (good to a fraction of a pixel, unlike their sizes).
pub(crate) fn seeds_from_scan(
    fitness: &Fitness,
    sums: &[ColourSums],
    camera: &Camera,
    orientation: nalgebra::UnitQuaternion<f32>,
) -> [Option<Pose>; 2] {
    let (fx, fy, cx, cy) = (
        camera.fx as f32,
        camera.fy as f32,
        camera.cx as f32,
        camera.cy as f32,
    );
    let mut model = Vec::new();
    let mut seen = Vec::new();
    let mut centres = Vec::new();
    for (s, b) in fitness.spheres.iter().zip(sums) {
        if b.n < MIN_SCAN_PIXELS {
            continue;
        }
        let (u, v) = (b.su / b.n, b.sv / b.n);
        let rho = (b.n / std::f32::consts::PI).sqrt();
        let ray = Vector3::new((u - cx) / fx, (v - cy) / fy, 1.0).normalize();
        model.push(s.centre);
        seen.push(ray * (s.radius * fx / rho));
        centres.push((u, v));
    }
    let mut seeds = [kabsch(&model, &seen), None];
    if !model.is_empty() {
        let mc = model.iter().sum::<Vector3<f32>>() / model.len() as f32;
        let sc = seen.iter().sum::<Vector3<f32>>() / seen.len() as f32;
        seeds[1] = Some(Pose {
            t: sc - orientation * mc,
            q: orientation,
        });
    }
    for seed in seeds.iter_mut().flatten() {
        *seed = pnp(*seed, &model, &centres, camera);
    }
    seeds
}

#[cfg(test)]
mod tests {
    use nalgebra::{Translation3, UnitQuaternion};

    use super::*;
    use crate::estimate::{position_error, rotation_error};
    use crate::{Mount, Noise, Renderer, Stage};
    use camera::image::Image;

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
            let mut scene = Stage::standard(marker);
            scene.target = codes[code].clone();
            let head = nalgebra::Isometry3::translation(0.0, 0.0, 1.55);
            let cam = Mount::default().camera_in_world(&head);
            let mut image = Image::new(320, 240);
            Renderer::new(camera)
                .render(
                    &scene,
                    &cam,
                    Some(Noise {
                        sigma: 3.0,
                        seed: 1,
                    }),
                    &mut image.view_mut(),
                )
                .expect("image of the camera's size");
            let found = find_markers(&image.view(), &camera, &codes, 20.0, 50.0);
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
