//! A small z-buffer renderer for the [`Scene`].
//!
//! The background (floor, wall, sky) is ray-cast per pixel; the post and the spheres are
//! rasterized over their projected bounding boxes with an exact ray–sphere (ray–cylinder)
//! test per pixel and a depth test against the z-buffer. Sphere silhouettes are
//! anti-aliased by their analytic pixel coverage (a real sensor integrates over the pixel
//! area; a hard-edged image would hide the sub-pixel information the estimator uses).
//! Shading is Lambert with an ambient term; colours are linear, scaled to 0–255 without
//! gamma. Arithmetic is f32: depths and positions are metres in the camera frame.

use common::SplitMix64;
use nalgebra::{Isometry3, Matrix3, Vector3};

use crate::camera::Camera;
use crate::image::Image;
use crate::scene::Scene;

/// Additive sensor noise: each channel of each pixel gets an independent zero-mean sample
/// of standard deviation `sigma` grey levels (of 255), then is rounded and clamped.
///
/// The samples come from a table of 4096 standard normal values indexed by random bits
/// (five channels per 64-bit draw), so noise stays cheap at 640×480.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Standard deviation, grey levels.
    pub sigma: f64,
    /// Seed; the same seed gives the same noise. Vary it per frame.
    pub seed: u64,
}

const SKY: [f64; 3] = [0.70, 0.80, 0.92];

/// Renders scenes with a reusable z-buffer, so that a frame allocates nothing.
#[derive(Debug, Clone)]
pub struct Renderer {
    camera: Camera,
    zbuf: Vec<f32>,
    /// (i − cx)/fx per column.
    cols: Vec<f32>,
    /// Standard normal samples, indexed by random bits to make noise cheap.
    gauss: Vec<f32>,
    /// `gauss` times the σ of the last noise, rounded to grey levels.
    steps: Vec<i16>,
    /// The σ `steps` was made for.
    steps_sigma: f64,
}

impl Renderer {
    /// A renderer for images of `camera`'s resolution.
    pub fn new(camera: Camera) -> Self {
        let cols = (0..camera.width)
            .map(|i| ((f64::from(i) - camera.cx) / camera.fx) as f32)
            .collect();
        Self {
            camera,
            zbuf: vec![f32::INFINITY; camera.pixels()],
            cols,
            gauss: gauss_table(),
            steps: Vec::new(),
            steps_sigma: f64::NAN,
        }
    }

    /// The camera this renderer draws for.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Render `scene` seen by the camera at pose `camera_in_world` (Σ_C in the world) into
    /// `image`, which is resized to the camera resolution if needed.
    pub fn render(
        &mut self,
        scene: &Scene,
        camera_in_world: &Isometry3<f64>,
        noise: Option<Noise>,
        image: &mut Image,
    ) {
        let cam = self.camera;
        let w = cam.width as usize;
        if image.width != cam.width || image.height != cam.height {
            *image = Image::new(cam.width, cam.height);
        }
        self.zbuf.fill(f32::INFINITY);
        let rot: Matrix3<f32> = camera_in_world
            .rotation
            .to_rotation_matrix()
            .matrix()
            .cast();
        let origin: Vector3<f32> = camera_in_world.translation.vector.cast();
        let light_w: Vector3<f32> = scene.light.cast();
        let light_c = rot.transpose() * light_w;
        let amb = scene.ambient as f32;
        let lambert = |n_dot_l: f32| amb + (1.0 - amb) * n_dot_l.max(0.0);
        let (fy, cy) = (cam.fy as f32, cam.cy as f32);

        // Background: floor z = 0, wall x = wall.x, sky. Ray d = R·(a, b, 1), so the ray
        // parameter t is the camera-frame depth.
        let floor = scene.floor;
        let wall = scene.wall;
        // Flat surfaces under a distant light have one shade each: quantise the five
        // background colours once.
        let quant = |c: [f64; 3], shade: f32| {
            let mut px = [0u8; 3];
            put(&mut px, c.map(|x| x as f32 * shade));
            px
        };
        let (shade_floor, shade_wall) = (lambert(light_w.z), lambert(-light_w.x));
        let fc = floor.colours.map(|c| quant(c, shade_floor));
        let wc = wall.colours.map(|c| quant(c, shade_wall));
        let sky = quant(SKY, 1.0);
        let (inv_sq, inv_stripe) = (1.0 / floor.square as f32, 1.0 / wall.stripe as f32);
        let (r0, r1, r2) = (
            rot.column(0).into_owned(),
            rot.column(1).into_owned(),
            rot.column(2),
        );
        let (wall_x, height) = (wall.x as f32 - origin.x, -origin.z);
        let rows = image
            .data
            .chunks_exact_mut(3 * w)
            .zip(self.zbuf.chunks_exact_mut(w));
        for (j, (row_px, row_z)) in rows.enumerate() {
            let b = (j as f32 - cy) / fy;
            let row = r2 + r1 * b;
            let pixels = row_px
                .chunks_exact_mut(3)
                .zip(row_z.iter_mut())
                .zip(&self.cols);
            for ((px, z), &a) in pixels {
                let d = row + r0 * a;
                let t_floor = if d.z < 0.0 {
                    height / d.z
                } else {
                    f32::INFINITY
                };
                let t_wall = if d.x > 0.0 {
                    wall_x / d.x
                } else {
                    f32::INFINITY
                };
                let (t, rgb) = if t_floor <= t_wall && t_floor < f32::INFINITY {
                    let (x, y) = (origin.x + d.x * t_floor, origin.y + d.y * t_floor);
                    (
                        t_floor,
                        &fc[((ifloor(x * inv_sq) + ifloor(y * inv_sq)) & 1) as usize],
                    )
                } else if t_wall < f32::INFINITY {
                    let y = origin.y + d.y * t_wall;
                    (t_wall, &wc[(ifloor(y * inv_stripe) & 1) as usize])
                } else {
                    (f32::INFINITY, &sky)
                };
                *z = t;
                px.copy_from_slice(rgb);
            }
        }

        let world_to_cam = camera_in_world.inverse();
        if let Some(post) = scene.post {
            for (placement, _) in scene.placements() {
                let top = placement.translation.vector;
                self.post(
                    &world_to_cam,
                    &top,
                    post.radius,
                    post.colour,
                    amb,
                    &light_w,
                    image,
                );
            }
        }
        let spheres = scene
            .placements()
            .flat_map(|(p, t)| t.spheres.iter().map(move |s| (p * s.centre, s)))
            .chain(scene.occluders.iter().map(|s| (s.centre, s)));
        for (centre_w, s) in spheres {
            let c: Vector3<f32> = (world_to_cam * centre_w).coords.cast();
            self.sphere(
                &c,
                s.radius as f32,
                s.colour.map(|x| x as f32),
                amb,
                &light_c,
                image,
            );
        }

        if let Some(n) = noise.filter(|n| n.sigma > 0.0) {
            if n.sigma != self.steps_sigma {
                self.steps = noise_steps(&self.gauss, n.sigma);
                self.steps_sigma = n.sigma;
            }
            add_noise(&mut image.data, n.seed, &self.steps);
        }
    }

    /// Rasterize one sphere (centre `c` in the camera frame, m) with coverage
    /// anti-aliasing and a depth test.
    fn sphere(
        &mut self,
        c: &Vector3<f32>,
        r: f32,
        albedo: [f32; 3],
        amb: f32,
        light_c: &Vector3<f32>,
        image: &mut Image,
    ) {
        let cam = self.camera;
        if c.z - r <= 1e-3 {
            return; // behind or around the camera: not drawn (the target is never that close)
        }
        let (fx, fy, cx, cy) = (cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
        let Some((i0, i1, j0, j1)) = bbox(c, r, &cam) else {
            return;
        };
        let (w, c2, r2) = (cam.width as usize, c.norm_squared(), r * r);
        for j in j0..=j1 {
            let b = (j as f32 - cy) / fy;
            for i in i0..=i1 {
                let a = (i as f32 - cx) / fx;
                let inv = 1.0 / (a * a + b * b + 1.0).sqrt();
                let dn = Vector3::new(a * inv, b * inv, inv);
                let along = dn.dot(c);
                let miss2 = (c2 - along * along).max(0.0);
                let miss = miss2.sqrt();
                // Signed distance of the pixel centre from the silhouette, in pixels.
                let edge = (miss - r) * fx / along;
                let cover = (0.5 - edge).clamp(0.0, 1.0);
                if cover <= 0.0 {
                    continue;
                }
                let t = if miss2 < r2 {
                    along - (r2 - miss2).sqrt()
                } else {
                    along
                };
                let depth = t * dn.z;
                let k = j * w + i;
                if depth >= self.zbuf[k] {
                    continue;
                }
                let n = (dn * t - c) / r;
                let shade = amb + (1.0 - amb) * n.dot(light_c).max(0.0);
                let px = &mut image.data[3 * k..3 * k + 3];
                let old = [px[0], px[1], px[2]].map(|x| f32::from(x) / 255.0);
                let mut rgb = [0.0; 3];
                for ch in 0..3 {
                    rgb[ch] = cover * albedo[ch] * shade + (1.0 - cover) * old[ch];
                }
                put(px, rgb);
                if cover >= 0.5 {
                    self.zbuf[k] = depth;
                }
            }
        }
    }

    /// Rasterize the vertical post from the floor to `top` (world, m) over its projected
    /// bounding box, with an exact ray–cylinder test.
    #[allow(clippy::too_many_arguments)]
    fn post(
        &mut self,
        world_to_cam: &Isometry3<f64>,
        top: &Vector3<f64>,
        radius: f64,
        colour: [f64; 3],
        amb: f32,
        light_w: &Vector3<f32>,
        image: &mut Image,
    ) {
        let cam = self.camera;
        // Bounding box from the eight corners of the post's bounding prism.
        let (mut umin, mut umax, mut vmin, mut vmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &dx in &[-radius, radius] {
            for &dy in &[-radius, radius] {
                for &z in &[0.0, top.z] {
                    let p = world_to_cam * nalgebra::Point3::new(top.x + dx, top.y + dy, z);
                    let Some((u, v)) = cam.project(&p) else {
                        return;
                    };
                    (umin, umax, vmin, vmax) = (umin.min(u), umax.max(u), vmin.min(v), vmax.max(v));
                }
            }
        }
        let clampu = |x: f64| x.clamp(0.0, f64::from(cam.width) - 1.0) as usize;
        let clampv = |x: f64| x.clamp(0.0, f64::from(cam.height) - 1.0) as usize;
        if umax < 0.0 || vmax < 0.0 || umin > f64::from(cam.width) || vmin > f64::from(cam.height) {
            return;
        }
        let (i0, i1, j0, j1) = (
            clampu(umin.floor()),
            clampu(umax.ceil()),
            clampv(vmin.floor()),
            clampv(vmax.ceil()),
        );
        let cam_in_world = world_to_cam.inverse();
        let rot: Matrix3<f32> = cam_in_world.rotation.to_rotation_matrix().matrix().cast();
        let o: Vector3<f32> = cam_in_world.translation.vector.cast();
        let (px, py, ztop, r) = (top.x as f32, top.y as f32, top.z as f32, radius as f32);
        let (fx, fy, cx, cy) = (cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
        let albedo = colour.map(|x| x as f32);
        let w = cam.width as usize;
        for j in j0..=j1 {
            let b = (j as f32 - cy) / fy;
            for i in i0..=i1 {
                let a = (i as f32 - cx) / fx;
                let d = rot * Vector3::new(a, b, 1.0);
                // |(o + t d)_xy − p|² = r²
                let (ox, oy) = (o.x - px, o.y - py);
                let qa = d.x * d.x + d.y * d.y;
                let qb = ox * d.x + oy * d.y;
                let qc = ox * ox + oy * oy - r * r;
                let disc = qb * qb - qa * qc;
                if qa <= 0.0 || disc < 0.0 {
                    continue;
                }
                let t = (-qb - disc.sqrt()) / qa;
                let z = o.z + t * d.z;
                let k = j * w + i;
                if t <= 0.0 || !(0.0..=ztop).contains(&z) || t >= self.zbuf[k] {
                    continue;
                }
                let n = Vector3::new(ox + t * d.x, oy + t * d.y, 0.0) / r;
                let shade = amb + (1.0 - amb) * n.dot(light_w).max(0.0);
                self.zbuf[k] = t;
                put(&mut image.data[3 * k..3 * k + 3], albedo.map(|c| c * shade));
            }
        }
    }
}

/// Render into `image` with a temporary z-buffer (allocates; use a [`Renderer`] per stream
/// of frames).
pub fn render(
    scene: &Scene,
    camera: &Camera,
    camera_in_world: &Isometry3<f64>,
    noise: Option<Noise>,
    image: &mut Image,
) {
    Renderer::new(*camera).render(scene, camera_in_world, noise, image);
}

/// Conservative pixel bounding box (inclusive) of a sphere in front of the camera, one pixel
/// of margin for the anti-aliased rim; `None` if it is off the image.
fn bbox(c: &Vector3<f32>, r: f32, cam: &Camera) -> Option<(usize, usize, usize, usize)> {
    let (zn, zf) = (c.z - r, c.z + r);
    let lo = |x: f32| (x / zn).min(x / zf);
    let hi = |x: f32| (x / zn).max(x / zf);
    let (fx, fy, cx, cy) = (cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
    let umin = fx * lo(c.x - r) + cx - 1.0;
    let umax = fx * hi(c.x + r) + cx + 1.0;
    let vmin = fy * lo(c.y - r) + cy - 1.0;
    let vmax = fy * hi(c.y + r) + cy + 1.0;
    let (wm, hm) = (cam.width as f32 - 1.0, cam.height as f32 - 1.0);
    if umax < 0.0 || vmax < 0.0 || umin > wm || vmin > hm {
        return None;
    }
    Some((
        umin.max(0.0).floor() as usize,
        umax.min(wm).ceil() as usize,
        vmin.max(0.0).floor() as usize,
        vmax.min(hm).ceil() as usize,
    ))
}

#[inline]
fn put(px: &mut [u8], rgb: [f32; 3]) {
    for (p, c) in px.iter_mut().zip(rgb) {
        *p = (c * 255.0 + 0.5).clamp(0.0, 255.0) as u8;
    }
}

/// `floor` as an integer without a libm call (the baseline x86-64 target has no `roundss`).
#[inline]
fn ifloor(x: f32) -> i32 {
    let i = x as i32;
    i - i32::from((i as f32) > x)
}

const GAUSS_BITS: u32 = 12;

/// 4096 standard normal samples (Box–Muller from a fixed seed), shifted and scaled to
/// mean 0 and variance 1 exactly.
fn gauss_table() -> Vec<f32> {
    let mut rng = SplitMix64::new(0x05EE_D0FA_015E);
    let mut t: Vec<f64> = (0..1 << GAUSS_BITS).map(|_| rng.normal()).collect();
    let n = t.len() as f64;
    let mean = t.iter().sum::<f64>() / n;
    let std = (t.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    t.iter_mut().for_each(|x| *x = (*x - mean) / std);
    t.into_iter().map(|x| x as f32).collect()
}

/// The normal table scaled by `sigma` and rounded to grey levels.
fn noise_steps(table: &[f32], sigma: f64) -> Vec<i16> {
    table
        .iter()
        .map(|g| (f64::from(*g) * sigma).round().clamp(-255.0, 255.0) as i16)
        .collect()
}

/// Add noise to every byte: each 64-bit draw indexes the normal table five times. The
/// sample is rounded before it is added, which gives the same result as adding then
/// rounding (the pixel is an integer) and keeps the inner loop in integers.
fn add_noise(data: &mut [u8], seed: u64, steps: &[i16]) {
    let mut rng = SplitMix64::new(seed);
    let mask = (1u64 << GAUSS_BITS) - 1;
    for chunk in data.chunks_mut(5) {
        let mut x = rng.next_u64();
        for p in chunk {
            let n = steps[(x & mask) as usize];
            x >>= GAUSS_BITS;
            *p = (i16::from(*p) + n).clamp(0, 255) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Mount;

    #[test]
    fn target_appears_in_the_middle_and_background_is_not_blank() {
        let cam = Camera::with_hfov(320, 240, 60.0);
        let scene = Scene::ahead(1.0, 1.55);
        let head = Isometry3::translation(0.0, 0.0, 1.55);
        let mut img = Image::new(1, 1);
        render(
            &scene,
            &cam,
            &Mount::default().camera_in_world(&head),
            None,
            &mut img,
        );
        // The yellow sphere (nearest, at the target's centre, 2 cm up) is near the image centre.
        let [r, g, b] = img.get(160, 114);
        assert!(r > 90 && g > 80 && b < 40, "not yellow: {r} {g} {b}");
        // Floor (bottom rows) and wall (top rows) both show at least two tones.
        let distinct = |j: u32| {
            let mut v: Vec<_> = (0..320).map(|i| img.get(i, j)).collect();
            v.sort();
            v.dedup();
            v.len()
        };
        assert!(distinct(235) >= 2 && distinct(5) >= 2);
    }

    #[test]
    fn noise_is_seeded_and_about_the_right_size() {
        let mut a = vec![128u8; 30_000];
        let mut b = a.clone();
        let steps = noise_steps(&gauss_table(), 4.0);
        add_noise(&mut a, 3, &steps);
        add_noise(&mut b, 3, &steps);
        assert_eq!(a, b);
        let var = a
            .iter()
            .map(|&x| (f64::from(x) - 128.0).powi(2))
            .sum::<f64>()
            / a.len() as f64;
        assert!((var.sqrt() - 4.0).abs() < 0.2, "std {}", var.sqrt());
    }
}
