//! A small z-buffer renderer for the [`Stage`].
//!
//! The background (floor, wall, sky) is ray-cast per pixel; the post and the spheres are
//! rasterized over their projected bounding boxes with an exact ray–sphere (ray–cylinder)
//! test per pixel and a depth test against the z-buffer. A marker whose bounding sphere is
//! behind the camera or off the image is skipped whole; a sphere's rows wider than 16
//! pixels are cut to the columns its cone can reach (the roots of a quadratic per row), and
//! a row's pixels (a sphere's or a post's) are computed 8 or 16 at a time in a loop that
//! vectorises; a background row whose rays all rise is classified without the floor; the
//! z-buffer is reset only where the last frame drew. None of this changes a pixel: it
//! leaves out only work whose result was discarded. Sphere silhouettes are anti-aliased by their analytic pixel coverage (a real sensor integrates over the pixel
//! area; a hard-edged image would hide the sub-pixel information the estimator uses).
//! Shading is Lambert with an ambient term; colours are linear, scaled to 0–255 without
//! gamma. Arithmetic is f32: depths and positions are metres in the camera frame.

use common::SplitMix64;
use nalgebra::{Isometry3, Matrix3, Vector3};

use crate::image::{ImageError, ImageViewMut};
use crate::pinhole::Camera;
use crate::scene::Stage;

/// Additive sensor noise: each channel of each pixel gets an independent zero-mean sample
/// of standard deviation `sigma` grey levels (of 255), then is rounded and clamped.
///
/// The samples come from a table of 2²⁰ independent normal samples of that σ (rounded to
/// grey levels, within ±127), drawn once per σ from a fixed seed: each row of each frame
/// adds the slice of the table that starts at a random offset drawn from `seed`. Within a
/// row the samples are independent; two rows share samples only where their slices
/// overlap (for rows of r bytes, a chance of about 2r / 2²⁰, 0.2 % at 320 pixels). Noise
/// costs little more than a copy of the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Standard deviation, grey levels.
    pub sigma: f64,
    /// Seed; the same seed gives the same noise. Vary it per frame.
    pub seed: u64,
}

const SKY: [f64; 3] = [0.70, 0.80, 0.92];

/// Pixels of a row a sphere's rasterisation computes at once.
const LANES: usize = 16;

/// Pixels of a row a post's rasterisation computes at once (most posts are a few pixels
/// wide).
const POST_LANES: usize = 8;

/// What a sphere's rows need (camera frame, m; pixels): its centre `c`, |c|², radius and its
/// square, the cone test's k, fx, the ambient term, albedo and light direction.
#[derive(Debug, Clone, Copy)]
struct SphereConsts {
    c: Vector3<f32>,
    c2: f32,
    r: f32,
    r2: f32,
    k: f32,
    fx: f32,
    amb: f32,
    albedo: [f32; 3],
    light: Vector3<f32>,
}

/// Renders scenes with a reusable z-buffer, so that a frame allocates nothing.
#[derive(Debug, Clone)]
pub struct Renderer {
    camera: Camera,
    zbuf: Vec<f32>,
    /// (i − cx)/fx per column (in f64, then rounded).
    cols: Vec<f32>,
    /// (i − cx)/fx per column in f32 arithmetic (what the sphere test computes per pixel),
    /// and LANES columns beyond the image.
    col_a: Vec<f32>,
    /// cos and sin of a pixel's angle at the image centre, 1/fx rad (the margin of a
    /// sphere's cone test).
    pixel_cos: f32,
    /// See `pixel_cos`.
    pixel_sin: f32,
    /// Scratch: the background class of each pixel of a row.
    class: Vec<u8>,
    /// Noise samples of σ `noise_sigma`, rounded to grey levels (empty until noise is used).
    noise: Vec<i8>,
    /// The σ of `noise`.
    noise_sigma: f64,
    /// Pixel boxes (columns i0..=i1, rows j0..=j1) the last frame may have written depths
    /// into: the z-buffer is +∞ everywhere else, so the next frame resets only these.
    dirty: Vec<[usize; 4]>,
    /// Scratch: per marker, whether its post and whether its spheres may show.
    seen: Vec<(bool, bool)>,
}

impl Renderer {
    /// A renderer for images of `camera`'s resolution.
    pub fn new(camera: Camera) -> Self {
        let cols: Vec<f32> = (0..camera.width)
            .map(|i| ((f64::from(i) - camera.cx) / camera.fx) as f32)
            .collect();
        let (fx, cx) = (camera.fx as f32, camera.cx as f32);
        // Padded by a row chunk: a sphere's last chunk of a row reads LANES columns from its
        // first (the padding's results are not used).
        let col_a = (0..camera.width + LANES as u32)
            .map(|i| (i as f32 - cx) / fx)
            .collect();
        let pixel = 1.0 / fx;
        Self {
            camera,
            col_a,
            pixel_cos: pixel.cos(),
            pixel_sin: pixel.sin(),
            zbuf: vec![f32::INFINITY; camera.pixels()],
            class: vec![0; cols.len()],
            cols,
            noise: Vec::new(),
            noise_sigma: f64::NAN,
            dirty: Vec::new(),
            seen: Vec::new(),
        }
    }

    /// The camera this renderer draws for.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Render `scene` seen by the camera at pose `camera_in_world` (Σ_C in the world) into
    /// `image`, which must be of the camera's resolution (else an error and nothing drawn).
    ///
    /// On a CPU with AVX2 the same code runs compiled for it (the same IEEE operations in the
    /// same order, so the same image; only the vectorised loops are wider).
    pub fn render(
        &mut self,
        scene: &Stage,
        camera_in_world: &Isometry3<f64>,
        noise: Option<Noise>,
        image: &mut ImageViewMut,
    ) -> Result<(), ImageError> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            return unsafe { self.render_avx2(scene, camera_in_world, noise, image) };
        }
        self.render_any(scene, camera_in_world, noise, image)
    }

    /// [`Renderer::render`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn render_avx2(
        &mut self,
        scene: &Stage,
        camera_in_world: &Isometry3<f64>,
        noise: Option<Noise>,
        image: &mut ImageViewMut,
    ) -> Result<(), ImageError> {
        self.render_any(scene, camera_in_world, noise, image)
    }

    /// [`Renderer::render`] for any CPU (inlined into each caller, so compiled for its
    /// target features).
    #[inline(always)]
    fn render_any(
        &mut self,
        scene: &Stage,
        camera_in_world: &Isometry3<f64>,
        noise: Option<Noise>,
        image: &mut ImageViewMut,
    ) -> Result<(), ImageError> {
        let cam = self.camera;
        image.expect_size(cam.width, cam.height)?;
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
        // parameter t is the camera-frame depth. Every object stands above the floor and
        // before the wall, so the background is behind all of them: it needs no depth, and
        // the z-buffer starts at +∞ (objects test only against each other).
        let floor = scene.floor;
        let wall = scene.wall;
        // Flat surfaces under a distant light have one shade each: quantise the five
        // background colours once; each pixel gets a class 0–4 into this palette.
        let quant = |c: [f64; 3], shade: f32| {
            let mut px = [0u8; 3];
            put(&mut px, c.map(|x| x as f32 * shade));
            px
        };
        let (shade_floor, shade_wall) = (lambert(light_w.z), lambert(-light_w.x));
        let palette = [
            quant(floor.colours[0], shade_floor),
            quant(floor.colours[1], shade_floor),
            quant(wall.colours[0], shade_wall),
            quant(wall.colours[1], shade_wall),
            quant(SKY, 1.0),
        ];
        let palette4 = palette.map(|[r, g, b]| [r, g, b, 0]);
        let (inv_sq, inv_stripe) = (1.0 / floor.square as f32, 1.0 / wall.stripe as f32);
        let (r0, r1, r2) = (
            rot.column(0).into_owned(),
            rot.column(1).into_owned(),
            rot.column(2),
        );
        let (wall_x, height) = (wall.x as f32 - origin.x, -origin.z);
        let class = &mut self.class;
        for (j, row_px) in image.rows_mut().enumerate() {
            let b = (j as f32 - cy) / fy;
            let row = r2 + r1 * b;
            // A row whose rays all rise (d.z ≥ 0 at both ends; d.z is monotone along the
            // row, in f32 too) meets no floor: only the wall or the sky, without the floor's
            // division and squares (the same classes).
            let rises = |a: Option<&f32>| a.is_some_and(|&a| (row + r0 * a).z >= 0.0);
            if rises(self.cols.first()) && rises(self.cols.last()) {
                for (c, &a) in class.iter_mut().zip(&self.cols) {
                    let d = row + r0 * a;
                    let t_wall = wall_x / d.x;
                    let hits_wall = d.x > 0.0;
                    let wall_class = 2 + floor_parity((origin.y + d.y * t_wall) * inv_stripe);
                    *c = if hits_wall { wall_class } else { 4 };
                }
                write_row(row_px, class, &palette, &palette4);
                continue;
            }
            // A row whose rays all descend (d.z < 0 at both ends) and meet the floor well
            // before the wall plane at both ends (the floor point's x, a monotone function
            // along the row, at most 99.9 % of the way to the wall: far beyond the f32
            // rounding of the test below) shows the floor only: no wall division.
            let floor_x = |a: Option<&f32>| {
                a.map(|&a| row + r0 * a)
                    .filter(|d| d.z < 0.0)
                    .map(|d| f64::from(height) * f64::from(d.x) / f64::from(d.z))
            };
            let short_of_wall = |x: Option<f64>| x.is_some_and(|x| x <= 0.999 * f64::from(wall_x));
            if wall_x > 0.0
                && short_of_wall(floor_x(self.cols.first()))
                && short_of_wall(floor_x(self.cols.last()))
            {
                for (c, &a) in class.iter_mut().zip(&self.cols) {
                    let d = row + r0 * a;
                    let t_floor = height / d.z;
                    *c = floor_parity((origin.x + d.x * t_floor) * inv_sq)
                        ^ floor_parity((origin.y + d.y * t_floor) * inv_sq);
                }
                write_row(row_px, class, &palette, &palette4);
                continue;
            }
            // The class of every pixel of the row: branch-free, so the compiler vectorises it.
            for (c, &a) in class.iter_mut().zip(&self.cols) {
                let d = row + r0 * a;
                let t_floor = height / d.z;
                let t_wall = wall_x / d.x;
                let hits_floor = d.z < 0.0;
                let hits_wall = d.x > 0.0;
                let on_floor = hits_floor & (!hits_wall | (t_floor <= t_wall));
                let floor_class = floor_parity((origin.x + d.x * t_floor) * inv_sq)
                    ^ floor_parity((origin.y + d.y * t_floor) * inv_sq);
                let wall_class = 2 + floor_parity((origin.y + d.y * t_wall) * inv_stripe);
                *c = if on_floor {
                    floor_class
                } else if hits_wall {
                    wall_class
                } else {
                    4
                };
            }
            write_row(row_px, class, &palette, &palette4);
        }
        // Reset the z-buffer where the last frame drew.
        for [i0, i1, j0, j1] in self.dirty.drain(..) {
            let w = cam.width as usize;
            for j in j0..=j1 {
                self.zbuf[j * w + i0..=j * w + i1].fill(f32::INFINITY);
            }
        }

        let world_to_cam = camera_in_world.inverse();
        // Each marker's origin (its post's top) in the camera frame, and whether the marker
        // can show at all: a bounding sphere about the origin, tested before its spheres.
        let mut seen = std::mem::take(&mut self.seen);
        seen.clear();
        seen.extend(scene.placements().map(|(p, t)| {
            let o = world_to_cam * nalgebra::Point3::from(p.translation.vector);
            // The post's top corners average to its top's centre: with that behind the
            // camera, a corner is too, and `post` would draw nothing.
            let post = o.z > 0.0;
            (post, may_show(&o.coords, bounding_radius(t), &cam))
        }));
        if let Some(post) = scene.post {
            for ((placement, _), _) in scene.placements().zip(&seen).filter(|(_, s)| s.0) {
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
            .zip(&seen)
            .filter(|(_, s)| s.1)
            .flat_map(|((p, t), _)| t.spheres.iter().map(move |s| (p * s.centre, s)))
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
        self.seen = seen;

        if let Some(n) = noise.filter(|n| n.sigma > 0.0) {
            if n.sigma != self.noise_sigma {
                self.noise = noise_table(n.sigma);
                self.noise_sigma = n.sigma;
            }
            add_noise(image, n.seed, &self.noise);
        }
        Ok(())
    }

    /// Rasterize one sphere (centre `c` in the camera frame, m) with coverage
    /// anti-aliasing and a depth test.
    #[inline(always)]
    fn sphere(
        &mut self,
        c: &Vector3<f32>,
        r: f32,
        albedo: [f32; 3],
        amb: f32,
        light_c: &Vector3<f32>,
        image: &mut ImageViewMut,
    ) {
        let cam = self.camera;
        if c.z - r <= 1e-3 {
            return; // behind or around the camera: not drawn (the target is never that close)
        }
        let (fx, fy, cx, cy) = (cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
        let Some((i0, i1, j0, j1)) = bbox(c, r, &cam) else {
            return;
        };
        let (c2, r2) = (c.norm_squared(), r * r);
        // A pixel whose ray d = (a, b, 1) is more than the sphere's angular radius plus a
        // pixel away from its centre cannot be covered: (d·c)² < cos²θ·|d|²·|c|², tested
        // without a root or a division.
        // cos θ = cos(asin s + δ) = cos δ·√(1 − s²) − sin δ·s, s = sin of the angular
        // radius, δ = 1/fx (a pixel at the image centre; less off-axis): no libm call.
        let sin_r = (r / c2.sqrt()).min(1.0);
        let cos_theta = self.pixel_cos * (1.0 - sin_r * sin_r).sqrt() - self.pixel_sin * sin_r;
        let k = if cos_theta > 0.0 {
            cos_theta * cos_theta * c2
        } else {
            0.0
        };
        self.dirty.push([i0, i1, j0, j1]);
        // The cone test along a row, (a·c.x + bc)² ≥ k·(a² + b² + 1), is a quadratic in a:
        // its roots (in f64, widened by a pixel each side) bound the columns to test. The
        // cone reaches a pixel past the silhouette's half-pixel rim, so the columns left out
        // are ones the test below would reject.
        let qa = f64::from(c.x).powi(2) - f64::from(k);
        let inv_qa = 1.0 / qa;
        for j in j0..=j1 {
            let b = (j as f32 - cy) / fy;
            let (b2, bc) = (b * b, b * c.y + c.z);
            let (mut lo, mut hi) = (i0, i1);
            // A box of one chunk's width is tested whole (the columns the roots would leave
            // out fail the cone test below): the roots would save no chunk.
            if qa < 0.0 && i1 + 1 - i0 > LANES {
                let (bc64, q1) = (f64::from(bc), f64::from(b2) + 1.0);
                let qb = f64::from(c.x) * bc64;
                let disc = qb * qb - qa * (bc64 * bc64 - f64::from(k) * q1);
                if disc < 0.0 {
                    continue;
                }
                let (fx64, cx64) = (f64::from(fx), f64::from(cx));
                let root = disc.sqrt();
                // qa < 0: (−qb + root)/qa ≤ (−qb − root)/qa.
                let (a0, a1) = ((-qb + root) * inv_qa, (-qb - root) * inv_qa);
                let (u0, u1) = (a0 * fx64 + cx64 - 1.0, a1 * fx64 + cx64 + 1.0);
                if u1 < i0 as f64 || u0 > i1 as f64 {
                    continue;
                }
                lo = lo.max(u0.floor().max(0.0) as usize);
                hi = hi.min(u1.ceil() as usize);
            }
            // Boxes at most 8 pixels wide (most spheres of a course are far and small) in
            // chunks of 8, wider ones of LANES.
            let sph = SphereConsts {
                c: *c,
                c2,
                r,
                r2,
                k,
                fx,
                amb,
                albedo,
                light: *light_c,
            };
            if i1 + 1 - i0 <= 8 {
                self.sphere_row::<8>(&sph, j, lo, hi, b, image);
            } else {
                self.sphere_row::<LANES>(&sph, j, lo, hi, b, image);
            }
        }
    }

    /// Columns `lo..=hi` of row `j` (ray (a, b, 1)) of the sphere `sph`, N pixels at a time:
    /// every quantity of the test and the shading for all of them in a loop of fixed length
    /// the compiler vectorises (the same operations as one pixel at a time, so the same
    /// values), then the depth test and the writes.
    #[inline(always)]
    fn sphere_row<const N: usize>(
        &mut self,
        sph: &SphereConsts,
        j: usize,
        lo: usize,
        hi: usize,
        b: f32,
        image: &mut ImageViewMut,
    ) {
        let SphereConsts {
            c,
            c2,
            r,
            r2,
            k,
            fx,
            amb,
            albedo,
            light: light_c,
        } = *sph;
        let w = self.camera.width as usize;
        let (b2, bc) = (b * b, b * c.y + c.z);
        let mut i = lo;
        while i <= hi {
            let n = (hi + 1 - i).min(N);
            let mut hit = [false; N];
            let (mut cover, mut depth, mut shade) = ([0.0f32; N], [0.0; N], [0.0; N]);
            // All N computed (a loop of fixed length), the first n used.
            let lanes = self.col_a[i..i + N]
                .iter()
                .zip(&mut hit)
                .zip(&mut cover)
                .zip(&mut depth)
                .zip(&mut shade);
            for ((((&a, hit), cover), depth), shade) in lanes {
                let q = a * a + b2 + 1.0;
                let dc = a * c.x + bc;
                let in_cone = (dc > 0.0) & (dc * dc >= k * q);
                let inv = 1.0 / q.sqrt();
                let dn = Vector3::new(a * inv, b * inv, inv);
                let along = dn.dot(&c);
                let miss2 = (c2 - along * along).max(0.0);
                // Outside the silhouette by half a pixel or more: not covered (the
                // coverage test, without its root and division).
                let reach = r + 0.5 * along / fx;
                let near = miss2 < reach * reach;
                let miss = miss2.sqrt();
                // Signed distance of the pixel centre from the silhouette, in pixels.
                let edge = (miss - r) * fx / along;
                *cover = (0.5 - edge).clamp(0.0, 1.0);
                *hit = in_cone & near & (*cover > 0.0);
                let t = if miss2 < r2 {
                    along - (r2 - miss2).sqrt()
                } else {
                    along
                };
                *depth = t * dn.z;
                let nrm = (dn * t - c) / r;
                *shade = amb + (1.0 - amb) * nrm.dot(&light_c).max(0.0);
            }
            for m in (0..n).filter(|&m| hit[m]) {
                let (ii, cover) = (i + m, cover[m]);
                let kz = j * w + ii;
                if depth[m] >= self.zbuf[kz] {
                    continue;
                }
                let px = image.pixel_mut(ii as u32, j as u32);
                let mut rgb = [0.0; 3];
                if cover >= 1.0 {
                    // Wholly covered: the blend below with the old pixel's weight 0.
                    for ch in 0..3 {
                        rgb[ch] = albedo[ch] * shade[m];
                    }
                } else {
                    let old = [px[0], px[1], px[2]].map(|x| f32::from(x) / 255.0);
                    for ch in 0..3 {
                        rgb[ch] = cover * albedo[ch] * shade[m] + (1.0 - cover) * old[ch];
                    }
                }
                put(px, rgb);
                if cover >= 0.5 {
                    self.zbuf[kz] = depth[m];
                }
            }
            i += n;
        }
    }

    /// Rasterize the vertical post from the floor to `top` (world, m) over its projected
    /// bounding box, with an exact ray–cylinder test.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn post(
        &mut self,
        world_to_cam: &Isometry3<f64>,
        top: &Vector3<f64>,
        radius: f64,
        colour: [f64; 3],
        amb: f32,
        light_w: &Vector3<f32>,
        image: &mut ImageViewMut,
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
        self.dirty.push([i0, i1, j0, j1]);
        let cam_in_world = world_to_cam.inverse();
        let rot: Matrix3<f32> = cam_in_world.rotation.to_rotation_matrix().matrix().cast();
        let o: Vector3<f32> = cam_in_world.translation.vector.cast();
        let (px, py, ztop, r) = (top.x as f32, top.y as f32, top.z as f32, radius as f32);
        let (fy, cy) = (cam.fy as f32, cam.cy as f32);
        let albedo = colour.map(|x| x as f32);
        let w = cam.width as usize;
        let (ox, oy) = (o.x - px, o.y - py);
        let qc = ox * ox + oy * oy - r * r;
        for j in j0..=j1 {
            let b = (j as f32 - cy) / fy;
            // The row's pixels POST_LANES at a time, as the spheres' (the same operations as one
            // pixel at a time): the ray–cylinder test and the shading in a loop of fixed
            // length, then the depth test and the writes.
            let mut i = i0;
            while i <= i1 {
                let n = (i1 + 1 - i).min(POST_LANES);
                let mut hit = [false; POST_LANES];
                let (mut depth, mut shade) = ([0.0f32; POST_LANES], [0.0f32; POST_LANES]);
                let lanes = self.col_a[i..i + POST_LANES]
                    .iter()
                    .zip(&mut hit)
                    .zip(&mut depth)
                    .zip(&mut shade);
                for (((&a, hit), depth), shade) in lanes {
                    let d = rot * Vector3::new(a, b, 1.0);
                    // |(o + t d)_xy − p|² = r²
                    let qa = d.x * d.x + d.y * d.y;
                    let qb = ox * d.x + oy * d.y;
                    let disc = qb * qb - qa * qc;
                    let t = (-qb - disc.sqrt()) / qa;
                    let z = o.z + t * d.z;
                    *hit = (qa > 0.0) & (disc >= 0.0) & (t > 0.0) & (z >= 0.0) & (z <= ztop);
                    *depth = t;
                    let nrm = Vector3::new(ox + t * d.x, oy + t * d.y, 0.0) / r;
                    *shade = amb + (1.0 - amb) * nrm.dot(light_w).max(0.0);
                }
                for m in (0..n).filter(|&m| hit[m]) {
                    let (ii, t) = (i + m, depth[m]);
                    let k = j * w + ii;
                    if t >= self.zbuf[k] {
                        continue;
                    }
                    self.zbuf[k] = t;
                    put(
                        image.pixel_mut(ii as u32, j as u32),
                        albedo.map(|c| c * shade[m]),
                    );
                }
                i += n;
            }
        }
    }
}

/// Render into `image` (of `camera`'s resolution) with a temporary z-buffer (allocates; use
/// a [`Renderer`] per stream of frames).
pub fn render(
    scene: &Stage,
    camera: &Camera,
    camera_in_world: &Isometry3<f64>,
    noise: Option<Noise>,
    image: &mut ImageViewMut,
) -> Result<(), ImageError> {
    Renderer::new(*camera).render(scene, camera_in_world, noise, image)
}

/// Radius (m) of a sphere about the target frame's origin that holds all its spheres.
fn bounding_radius(t: &crate::scene::Target) -> f64 {
    t.spheres
        .iter()
        .map(|s| s.centre.coords.norm() + s.radius)
        .fold(0.0, f64::max)
}

/// Whether a sphere of radius `r` about `o` (camera frame, m) may put a pixel on the image:
/// `false` only where every sphere inside it would be left out by [`Renderer::sphere`]
/// (wholly behind z = 1 mm, or its bounding box off the image, here with two pixels more
/// of margin for the f32 rounding of the spheres' own boxes).
fn may_show(o: &Vector3<f64>, r: f64, cam: &Camera) -> bool {
    if o.z + r <= 0.0 {
        return false;
    }
    let (zn, zf) = (o.z - r, o.z + r);
    if zn <= 1e-2 {
        return true; // too near to bound by a box: test its spheres one by one
    }
    let lo = |x: f64| (x / zn).min(x / zf);
    let hi = |x: f64| (x / zn).max(x / zf);
    let umin = cam.fx * lo(o.x - r) + cam.cx - 3.0;
    let umax = cam.fx * hi(o.x + r) + cam.cx + 3.0;
    let vmin = cam.fy * lo(o.y - r) + cam.cy - 3.0;
    let vmax = cam.fy * hi(o.y + r) + cam.cy + 3.0;
    let (wm, hm) = (f64::from(cam.width) - 1.0, f64::from(cam.height) - 1.0);
    !(umax < 0.0 || vmax < 0.0 || umin > wm || vmin > hm)
}

/// Conservative pixel bounding box (inclusive) of a sphere in front of the camera, one pixel
/// of margin for the anti-aliased rim; `None` if it is off the image.
#[inline(always)]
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

/// A row of background pixels from their classes: each pixel's colour (`palette`, as 4 bytes
/// in `palette4`) written as one 4-byte store at its 3 bytes (the fourth byte is the next
/// pixel's, written over next), the last pixel as 3 bytes.
#[inline(always)]
fn write_row(row_px: &mut [u8], class: &[u8], palette: &[[u8; 3]; 5], palette4: &[[u8; 4]; 5]) {
    let n = class.len().min(row_px.len() / 3);
    if n == 0 {
        return;
    }
    let (body, last) = row_px[..3 * n].split_at_mut(3 * (n - 1));
    for (px, &c) in body.chunks_exact_mut(3).zip(class) {
        let word = palette4[usize::from(c).min(4)];
        // SAFETY: the 4 bytes from `px` lie in `row_px`: `px` is a pixel of `body`, which
        // the last pixel's 3 bytes follow.
        unsafe { px.as_mut_ptr().cast::<[u8; 4]>().write_unaligned(word) };
    }
    last.copy_from_slice(&palette[usize::from(class[n - 1]).min(4)]);
}

/// Write linear RGB in [0, 1] as bytes, rounded to the nearest grey level (ties to even:
/// adding 1.5·2²³ leaves the rounded value in the low mantissa bits, without the saturating
/// float-to-int cast, which does not vectorise).
#[inline(always)]
fn put(px: &mut [u8], rgb: [f32; 3]) {
    const MAGIC: f32 = 12_582_912.0;
    for (p, c) in px.iter_mut().zip(rgb) {
        let v = (c * 255.0).clamp(0.0, 255.0);
        *p = ((v + MAGIC).to_bits() & 0xFF) as u8;
    }
}

/// Parity (0 or 1) of ⌊x⌋ for |x| < 2²², in plain float arithmetic that the compiler
/// vectorises (the baseline x86-64 target has no `roundps`, and a saturating float-to-int
/// cast does not vectorise): adding 1.5·2²³ rounds x to an integer r, whose parity is the
/// lowest mantissa bit; ⌊x⌋ = r − 1 where r > x. Beyond 2²² (floor squares a million
/// kilometres away, far below a pixel) the parity is arbitrary.
#[inline(always)]
fn floor_parity(x: f32) -> u8 {
    const MAGIC: f32 = 12_582_912.0;
    let shifted = x + MAGIC;
    let r = shifted - MAGIC;
    ((shifted.to_bits() & 1) as u8) ^ u8::from(r > x)
}

/// log₂ of the noise table's length.
const NOISE_BITS: u32 = 20;

/// 2²⁰ normal samples of standard deviation `sigma` (Box–Muller from a fixed seed, shifted
/// and scaled to mean 0 and variance 1 exactly before the scaling), rounded and clamped to
/// ±127 grey levels.
fn noise_table(sigma: f64) -> Vec<i8> {
    let mut rng = SplitMix64::new(0x05EE_D0FA_015E);
    let mut t: Vec<f64> = (0..1 << NOISE_BITS).map(|_| rng.normal()).collect();
    let n = t.len() as f64;
    let mean = t.iter().sum::<f64>() / n;
    let std = (t.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    t.iter_mut().for_each(|x| *x = (*x - mean) / std);
    t.into_iter()
        .map(|x| (x * sigma).round().clamp(-127.0, 127.0) as i8)
        .collect()
}

/// Add noise to every byte: each row the slice of `table` from an offset drawn from the
/// stream of `seed`, saturating at 0 and 255 (a loop the compiler vectorises).
#[inline(always)]
fn add_noise(image: &mut ImageViewMut, seed: u64, table: &[i8]) {
    let mut rng = SplitMix64::new(seed);
    for row in image.rows_mut() {
        let room = (table.len() + 1).saturating_sub(row.len()).max(1);
        let off = (rng.next_u64() % room as u64) as usize;
        for (p, &n) in row.iter_mut().zip(&table[off..]) {
            *p = p.saturating_add_signed(n);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::Image;
    use crate::pinhole::Mount;

    #[test]
    fn target_appears_in_the_middle_and_background_is_not_blank() {
        let cam = Camera::with_hfov(320, 240, 60.0);
        let scene = Stage::ahead(1.0, 1.55);
        let head = Isometry3::translation(0.0, 0.0, 1.55);
        let mut img = Image::new(320, 240);
        render(
            &scene,
            &cam,
            &Mount::default().camera_in_world(&head),
            None,
            &mut img.view_mut(),
        )
        .expect("image of the camera's size");
        let mut small = Image::new(1, 1);
        assert!(render(&scene, &cam, &head, None, &mut small.view_mut()).is_err());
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

    /// A marker drawn as a marker (culled whole when its bounding sphere cannot show) and its
    /// spheres drawn as occluders (never culled) give the same image, from poses where it is
    /// in view, cut by each border, off the image and behind the camera.
    #[test]
    fn culling_a_marker_never_drops_a_sphere_that_shows() {
        let cam = Camera::with_hfov(320, 240, 60.0);
        let mut marker = Stage::ahead(1.5, 1.55);
        marker.post = None;
        let mut loose = marker.clone();
        loose.target.spheres.clear();
        loose.occluders = marker
            .target
            .spheres
            .iter()
            .map(|s| crate::scene::Sphere {
                centre: marker.target_in_world * s.centre,
                ..*s
            })
            .collect();
        let (mut a, mut b) = (Image::new(320, 240), Image::new(320, 240));
        let mut renderer = Renderer::new(cam);
        let mut drawn = 0;
        for k in 0..120u32 {
            // Yaw all round and pitch ±23°, so the marker crosses every border.
            let yaw = -3.1 + 6.2 * f64::from(k % 40) / 39.0;
            let pitch = [-0.4, 0.0, 0.4][k as usize / 40];
            let head = Isometry3::from_parts(
                nalgebra::Translation3::new(0.0, 0.0, 1.55),
                nalgebra::UnitQuaternion::from_euler_angles(0.0, pitch, yaw),
            );
            let pose = Mount::default().camera_in_world(&head);
            renderer
                .render(&marker, &pose, None, &mut a.view_mut())
                .expect("size");
            renderer
                .render(&loose, &pose, None, &mut b.view_mut())
                .expect("size");
            assert!(a == b, "yaw {yaw}, pitch {pitch}: the images differ");
            let mut bare = loose.clone();
            bare.occluders.clear();
            let mut c = Image::new(320, 240);
            renderer
                .render(&bare, &pose, None, &mut c.view_mut())
                .expect("size");
            drawn += usize::from(a != c);
        }
        // The marker is in view (wholly or in part) for some poses, not for others.
        assert!(
            (5..100).contains(&drawn),
            "marker drawn in {drawn} of 120 poses"
        );
    }

    /// A renderer that drew a near sphere over much of the image draws the next frame as a
    /// new renderer would: the z-buffer is reset where the last frame wrote.
    #[test]
    fn the_z_buffer_is_reset_where_the_last_frame_drew() {
        let cam = Camera::with_hfov(320, 240, 60.0);
        let head = Mount::default().camera_in_world(&Isometry3::translation(0.0, 0.0, 1.55));
        let scene = Stage::ahead(1.0, 1.55);
        let mut near = scene.clone();
        near.occluders.push(crate::scene::Sphere {
            centre: nalgebra::Point3::new(0.4, 0.05, 1.55),
            radius: 0.1,
            colour: [0.5, 0.5, 0.5],
        });
        let (mut a, mut b) = (Image::new(320, 240), Image::new(320, 240));
        let mut used = Renderer::new(cam);
        used.render(&near, &head, None, &mut a.view_mut())
            .expect("size");
        used.render(&scene, &head, None, &mut a.view_mut())
            .expect("size");
        Renderer::new(cam)
            .render(&scene, &head, None, &mut b.view_mut())
            .expect("size");
        assert!(a == b);
    }

    #[test]
    fn noise_is_seeded_and_about_the_right_size() {
        let mut a = Image::new(100, 100);
        a.data.fill(128);
        let mut b = a.clone();
        let table = noise_table(4.0);
        add_noise(&mut a.view_mut(), 3, &table);
        add_noise(&mut b.view_mut(), 3, &table);
        assert_eq!(a, b);
        let var = a
            .data
            .iter()
            .map(|&x| (f64::from(x) - 128.0).powi(2))
            .sum::<f64>()
            / a.data.len() as f64;
        assert!((var.sqrt() - 4.0).abs() < 0.2, "std {}", var.sqrt());
    }
}
