//! The fitness of a pose hypothesis: how well the model spheres, projected exactly at that
//! pose, explain the image (see the module doc of [`crate::estimate`]).
//!
//! Colours are matched on the **chroma plane**: a pixel's colour less its grey part lies in
//! the plane normal to (1, 1, 1), where it has the integer coordinates A = 2R − G − B and
//! B = G − B (axes (2, −1, −1)/√6 and (0, 1, −1)/√2, scaled by √6 and √2). A sphere colour's
//! hue is a unit direction in that plane, so the chroma along it and across it are two dot
//! products (no square root), and bilinear sampling of the two chroma channels is exactly
//! the chroma of the bilinearly sampled colour. Each frame is turned into that plane once
//! ([`ChromaImage`]); every sample then reads two 16-bit channels instead of three bytes.

use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::Arc;

use crate::par::Team;
use nalgebra::{Matrix3, Vector3};

use super::geometry::Pose;
use camera::image::ImageView;
use camera::pinhole::Camera;
use camera::scene::Target;

/// A frame on the chroma plane: per pixel (A, B) = (2R − G − B, G − B) as f32, rows packed,
/// so that a sample reads two neighbouring pixels with one 16-byte load per row.
#[derive(Debug, Clone, Default)]
pub(crate) struct ChromaImage {
    width: usize,
    height: usize,
    px: Vec<[f32; 2]>,
}

impl ChromaImage {
    /// The chroma of `image` (the buffer is reused).
    pub(crate) fn fill(&mut self, image: &ImageView) {
        let (w, h) = (image.width() as usize, image.height() as usize);
        self.width = w;
        self.height = h;
        self.px.resize(w * h, [0.0, 0.0]);
        for (j, out) in self.px.chunks_exact_mut(w.max(1)).enumerate().take(h) {
            let row = image.row(j as u32);
            for (o, rgb) in out.iter_mut().zip(row.chunks_exact(3)) {
                let (r, g, b) = (i16::from(rgb[0]), i16::from(rgb[1]), i16::from(rgb[2]));
                *o = [f32::from(2 * r - g - b), f32::from(g - b)];
            }
        }
    }

    /// A new chroma image of `image`.
    pub(crate) fn of(image: &ImageView) -> Self {
        let mut c = Self::default();
        c.fill(image);
        c
    }

    /// Width, pixels.
    pub(crate) fn width(&self) -> usize {
        self.width
    }

    /// Height, pixels.
    pub(crate) fn height(&self) -> usize {
        self.height
    }

    /// The chroma of pixel (i, j), which must be on the image.
    #[inline]
    pub(crate) fn at(&self, i: usize, j: usize) -> [f32; 2] {
        self.px[j * self.width + i]
    }

    /// Bilinear sample at (u, v), which must lie at least one pixel inside the right and
    /// bottom borders (0 ≤ u < w − 1, 0 ≤ v < h − 1).
    // Always inlined: called from two loops of `sphere_score`, it was left as a call per
    // sample (18 % of the loop's time in its own frame).
    #[inline(always)]
    fn bilinear(&self, u: f32, v: f32) -> [f32; 2] {
        let (q, fu, fv) = self.corners(u, v);
        lerp(q, fu, fv)
    }

    /// The four pixels around (u, v), which must lie as for [`ChromaImage::bilinear`]:
    /// [A, B] of (i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1), and the fractions (fu, fv).
    #[inline(always)]
    fn corners(&self, u: f32, v: f32) -> ([[f32; 2]; 4], f32, f32) {
        let (i, j) = (u as usize, v as usize);
        let (fu, fv) = (u - i as f32, v - j as f32);
        let k = j * self.width + i;
        let w = self.width;
        // One bounds check for the four pixels.
        let q = &self.px[k..k + w + 2];
        ([q[0], q[1], q[w], q[w + 1]], fu, fv)
    }
}

/// ⌊x⌋ for 0 ≤ x < 2²², in float arithmetic that vectorises (a saturating float-to-int cast
/// does not): adding 1.5·2²³ rounds x to an integer r in the low mantissa bits, and
/// ⌊x⌋ = r − 1 where r > x.
#[inline(always)]
fn floor_of(x: f32) -> u32 {
    const MAGIC: f32 = 12_582_912.0;
    let shifted = x + MAGIC;
    let r = shifted - MAGIC;
    (shifted.to_bits() & 0x003F_FFFF) - u32::from(r > x)
}

/// Bilinear interpolation of the corners `q` (as [`ChromaImage::corners`] gives them) at the
/// fractions (fu, fv): lerp down, then across.
#[inline(always)]
fn lerp(q: [[f32; 2]; 4], fu: f32, fv: f32) -> [f32; 2] {
    let [t0, t1, b0, b1] = q;
    let l = [
        t0[0] + (b0[0] - t0[0]) * fv,
        t0[1] + (b0[1] - t0[1]) * fv,
        t1[0] + (b1[0] - t1[0]) * fv,
        t1[1] + (b1[1] - t1[1]) * fv,
    ];
    [l[0] + (l[2] - l[0]) * fu, l[1] + (l[3] - l[1]) * fu]
}

/// A colour to match, on the chroma plane, with the match's threshold and ramp: the unit hue
/// direction and the direction across it, scaled to the raw (A, B) coordinates and divided by
/// the ramp, and the threshold over the ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Hue {
    along: [f32; 2],
    across: [f32; 2],
    offset: f32,
}

/// √6 and √2: the scales of the raw chroma coordinates A and B.
const SQRT6: f32 = 2.449_489_8;
const SQRT2: f32 = std::f32::consts::SQRT_2;

impl Hue {
    /// The hue of an albedo (linear RGB), matched from `threshold` grey levels of chroma up
    /// over `ramp` grey levels; grey has no hue and matches nothing.
    pub(crate) fn of(colour: [f64; 3], threshold: f32, ramp: f32) -> Self {
        let c = colour.map(|x| x as f32);
        let (a, b) = ((2.0 * c[0] - c[1] - c[2]) / SQRT6, (c[1] - c[2]) / SQRT2);
        let n = a.hypot(b);
        let (ha, hb) = if n > 1e-6 { (a / n, b / n) } else { (0.0, 0.0) };
        let k = 1.0 / ramp;
        Self {
            along: [k * ha / SQRT6, k * hb / SQRT2],
            across: [-k * hb / SQRT6, k * ha / SQRT2],
            offset: if n > 1e-6 {
                k * threshold
            } else {
                f32::INFINITY
            },
        }
    }

    /// How well a pixel of chroma `ab` (raw A, B) matches, in [0, 1]: chroma along the hue
    /// less the chroma across it (grey levels), above the threshold and through the ramp.
    #[inline(always)]
    pub(crate) fn matching(&self, ab: [f32; 2]) -> f32 {
        let along = self.along[0] * ab[0] + self.along[1] * ab[1];
        let across = (self.across[0] * ab[0] + self.across[1] * ab[1]).abs();
        (along - across - self.offset).clamp(0.0, 1.0)
    }
}

/// Squared chroma magnitude (grey levels²) of raw chroma `ab`.
#[inline]
pub(crate) fn chroma2(ab: [f32; 2]) -> f32 {
    ab[0] * ab[0] * (1.0 / 6.0) + ab[1] * ab[1] * 0.5
}

/// One model sphere, ready for projection.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ModelSphere {
    /// Centre in Σ_R, m.
    pub(crate) centre: Vector3<f32>,
    /// Radius, m.
    pub(crate) radius: f32,
    /// The sphere colour's hue, for the colour match.
    pub(crate) hue: Hue,
}

/// Rings inside the projected disk: (fraction of the rim's tangent, offset px, samples).
const SURFACE_RINGS: [(f32, f32, usize); 2] = [(0.5, 0.0, 6), (1.0, -0.5, 12)];
/// Rings of the background strip just outside the rim.
pub(crate) const STRIP_RINGS: [(f32, f32, usize); 2] = [(1.0, 0.5, 12), (1.6, 1.0, 8)];
/// Surface samples per sphere (the first of the samples).
const SURFACE: usize = 18;
/// Samples per sphere, surface then strip.
const SAMPLES: usize = 38;
/// The larger of the surface's and the strip's sample counts.
const RING_SET: usize = if SURFACE > SAMPLES - SURFACE {
    SURFACE
} else {
    SAMPLES - SURFACE
};

/// Per-sphere outcome of a detailed evaluation.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct SphereScore {
    /// Mean surface match minus mean strip match.
    pub(crate) score: f32,
    /// Whether it was judged at all (at least half its surface samples on the image).
    pub(crate) seen: bool,
}

/// The sample pattern on the cone of a sphere: sample n lies at the angle whose (cos, sin)
/// is (`cos[n]`, `sin[n]`) about the cone axis, on a ring whose tangent radius is
/// `scale[n]` times the rim's plus `offset_px[n]` pixels (1 = rim; offsets move rings half a
/// pixel or a pixel off it). Rings are staggered so that neighbouring rings' samples do not
/// line up.
#[derive(Debug, Clone, Copy)]
struct Pattern {
    cos: [f32; SAMPLES],
    sin: [f32; SAMPLES],
    scale: [f32; SAMPLES],
    offset_px: [f32; SAMPLES],
}

impl Pattern {
    fn new() -> Self {
        let mut p = Self {
            cos: [0.0; SAMPLES],
            sin: [0.0; SAMPLES],
            scale: [0.0; SAMPLES],
            offset_px: [0.0; SAMPLES],
        };
        let mut n = 0;
        for (surface, set) in [(true, &SURFACE_RINGS[..]), (false, &STRIP_RINGS[..])] {
            for (k, &(scale, offset_px, count)) in set.iter().enumerate() {
                let phase = 0.5 * k as f32 + if surface { 0.0 } else { 0.25 };
                for m in 0..count {
                    let a = std::f32::consts::TAU * (m as f32 + phase) / count as f32;
                    (p.cos[n], p.sin[n]) = (a.cos(), a.sin());
                    (p.scale[n], p.offset_px[n]) = (scale, offset_px);
                    n += 1;
                }
            }
        }
        debug_assert_eq!(n, SAMPLES);
        p
    }
}

/// The model and the sampling pattern: scores poses against a frame.
#[derive(Debug, Clone)]
pub(crate) struct Fitness {
    camera: Camera,
    /// The model spheres.
    pub(crate) spheres: Vec<ModelSphere>,
    pattern: Pattern,
    /// Chroma (grey levels) before a pixel starts to match a colour.
    pub(crate) threshold: f32,
    /// With a team of more than one thread: the spheres of an evaluation scored in parts on
    /// its threads ([`Fitness::fitness`]).
    split: Option<Split>,
}

/// Active spheres per part of a split evaluation (a sphere's score is about half a µs).
const SPHERES_PER_PART: usize = 2;

/// The team a fitness evaluation is split over, and the per-sphere scores its parts write.
#[derive(Debug)]
struct Split {
    team: Arc<Team>,
    /// One slot per active sphere (an f32's bits), written by the part that scores it.
    scores: Vec<AtomicU32>,
}

impl Clone for Split {
    /// The same team (a clone of the estimator is used in turn with it, on the same thread);
    /// scratch of its own.
    fn clone(&self) -> Self {
        Self {
            team: Arc::clone(&self.team),
            scores: self.scores.iter().map(|_| AtomicU32::new(0)).collect(),
        }
    }
}

impl Fitness {
    /// The scorer of `target` in images of `camera`, colour thresholds in grey levels.
    pub(crate) fn new(camera: Camera, target: &Target, threshold: f64, ramp: f64) -> Self {
        let spheres = target
            .spheres
            .iter()
            .map(|s| ModelSphere {
                centre: s.centre.coords.cast(),
                radius: s.radius as f32,
                hue: Hue::of(s.colour, threshold as f32, ramp as f32),
            })
            .collect();
        Self {
            camera,
            spheres,
            pattern: Pattern::new(),
            threshold: threshold as f32,
            split: None,
        }
    }

    /// Evaluations split over `team`'s threads from now on (none with a team of one thread).
    /// The fitness is the same, bit for bit: each sphere is scored by the same code on
    /// whichever thread, and the scores are summed here, in order.
    pub(crate) fn split_over(&mut self, team: Arc<Team>) {
        self.split = (team.threads() > 1).then(|| Split {
            team,
            scores: self.spheres.iter().map(|_| AtomicU32::new(0)).collect(),
        });
    }

    /// Fitness of a pose: mean over the `active` spheres of (mean surface match − mean strip
    /// match); a sphere the pose puts outside the image counts 0.
    ///
    /// On a CPU with AVX2 the same code runs compiled for it (the same IEEE operations in the
    /// same order, so the same fitness).
    ///
    /// With a team ([`Fitness::split_over`]) the active spheres are scored in parts of
    /// [`SPHERES_PER_PART`] on its threads and summed here in the same order: the same value.
    pub(crate) fn fitness(&self, pose: &Pose, active: &[usize], frame: &ChromaImage) -> f32 {
        if let Some(split) = self
            .split
            .as_ref()
            .filter(|s| active.len() > SPHERES_PER_PART && active.len() <= s.scores.len())
        {
            return self.fitness_split(split, pose, active, frame);
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            return unsafe { self.fitness_avx2(pose, active, frame) };
        }
        self.fitness_any(pose, active, frame)
    }

    /// [`Fitness::fitness`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn fitness_avx2(&self, pose: &Pose, active: &[usize], frame: &ChromaImage) -> f32 {
        self.fitness_any(pose, active, frame)
    }

    /// [`Fitness::fitness`] for any CPU (inlined into each caller, so compiled for its
    /// target features).
    #[inline(always)]
    fn fitness_any(&self, pose: &Pose, active: &[usize], frame: &ChromaImage) -> f32 {
        let rot = pose.q.to_rotation_matrix().into_inner();
        let mut total = 0.0;
        for &k in active {
            total += self.sphere_score(&rot, &pose.t, k, frame).score;
        }
        total / active.len().max(1) as f32
    }

    /// Wakes the team's helpers ahead of a frame's evaluations (nothing without a team).
    pub(crate) fn wake(&self) {
        if let Some(s) = &self.split {
            s.team.wake();
        }
    }

    /// [`Fitness::fitness`] with the spheres scored in parts on `split`'s team: each part
    /// writes the scores of its run of `active` into their slots, then they are summed in
    /// order (the same operations as [`Fitness::fitness_any`], so the same value).
    fn fitness_split(
        &self,
        split: &Split,
        pose: &Pose,
        active: &[usize],
        frame: &ChromaImage,
    ) -> f32 {
        let rot = pose.q.to_rotation_matrix().into_inner();
        let slots = &split.scores[..active.len()];
        let parts = active.len().div_ceil(SPHERES_PER_PART);
        split.team.for_each(parts, |p| {
            let run = p * SPHERES_PER_PART..((p + 1) * SPHERES_PER_PART).min(active.len());
            self.scores(&rot, &pose.t, &active[run.clone()], frame, &slots[run]);
        });
        let mut total = 0.0;
        for s in slots {
            total += f32::from_bits(s.load(Ordering::Relaxed));
        }
        total / active.len().max(1) as f32
    }

    /// The scores of spheres `ks` at the pose (`rot`, `t`) into `out` (an f32's bits each).
    fn scores(
        &self,
        rot: &Matrix3<f32>,
        t: &Vector3<f32>,
        ks: &[usize],
        frame: &ChromaImage,
        out: &[AtomicU32],
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            return unsafe { self.scores_avx2(rot, t, ks, frame, out) };
        }
        self.scores_any(rot, t, ks, frame, out)
    }

    /// [`Fitness::scores`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn scores_avx2(
        &self,
        rot: &Matrix3<f32>,
        t: &Vector3<f32>,
        ks: &[usize],
        frame: &ChromaImage,
        out: &[AtomicU32],
    ) {
        self.scores_any(rot, t, ks, frame, out)
    }

    /// [`Fitness::scores`] for any CPU (inlined into each caller).
    #[inline(always)]
    fn scores_any(
        &self,
        rot: &Matrix3<f32>,
        t: &Vector3<f32>,
        ks: &[usize],
        frame: &ChromaImage,
        out: &[AtomicU32],
    ) {
        for (&k, o) in ks.iter().zip(out) {
            let s = self.sphere_score(rot, t, k, frame).score;
            o.store(s.to_bits(), Ordering::Relaxed);
        }
    }

    /// The score of sphere `k` at the pose (`rot`, `t`).
    #[inline(always)]
    pub(crate) fn sphere_score(
        &self,
        rot: &Matrix3<f32>,
        t: &Vector3<f32>,
        k: usize,
        frame: &ChromaImage,
    ) -> SphereScore {
        let s = &self.spheres[k];
        let cam = &self.camera;
        let (fx, fy, cx, cy) = (cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
        let p = rot * s.centre + t;
        let d2 = p.norm_squared();
        let r = s.radius;
        if p.z <= 2.0 * r || d2 <= 4.0 * r * r {
            return SphereScore::default();
        }
        // Wholly off the image, strip included: no sample would land on it.
        let (uc, vc) = (fx * p.x / p.z + cx, fy * p.y / p.z + cy);
        let reach = 2.0 * fx * r / p.z + 2.0;
        let (w, h) = (frame.width() as f32, frame.height() as f32);
        if uc < -reach || vc < -reach || uc > w + reach || vc > h + reach {
            return SphereScore::default();
        }
        let d = d2.sqrt();
        let axis = p / d;
        let sin_a = r / d;
        let tan_a = sin_a / (1.0 - sin_a * sin_a).sqrt();
        // Orthonormal basis across the cone axis (e1 has no y component).
        let e1 = Vector3::new(axis.z, 0.0, -axis.x).normalize();
        let e2 = axis.cross(&e1);
        // Tangent per pixel at the rim, to express the rim offsets in pixels.
        let tan_per_px = axis.z / fx;
        // Project every sample (a loop the compiler vectorises), then read the frame.
        let pat = &self.pattern;
        let (mut us, mut vs) = ([0.0f32; SAMPLES], [0.0f32; SAMPLES]);
        for n in 0..SAMPLES {
            let radius = tan_a * pat.scale[n] + pat.offset_px[n] * tan_per_px;
            let (c, sn) = (pat.cos[n] * radius, pat.sin[n] * radius);
            let dx = axis.x + e1.x * c + e2.x * sn;
            let dy = axis.y + e2.y * sn;
            let dz = axis.z + e1.z * c + e2.z * sn;
            let iz = 1.0 / dz;
            us[n] = fx * dx * iz + cx;
            vs[n] = fy * dy * iz + cy;
        }
        let (umax, vmax) = ((frame.width() - 1) as f32, (frame.height() - 1) as f32);
        // Means over the samples that land on the image: a sphere cut by the border is judged
        // by its visible part, so the fit is not pulled to drag it inside. Less than half of
        // its surface on the image: it does not count.
        let on_image = |u: f32, v: f32| u >= 0.0 && v >= 0.0 && u < umax && v < vmax;
        // Most spheres lie wholly on the image: their samples are summed without a test each
        // (the same sums, in the same order).
        let all_on = us.iter().zip(&vs).all(|(&u, &v)| on_image(u, v));
        let (surf, nsurf) = sum_matches(
            &s.hue,
            frame,
            &us[..SURFACE],
            &vs[..SURFACE],
            all_on,
            umax,
            vmax,
        );
        if 2 * nsurf < SURFACE {
            return SphereScore::default();
        }
        let (strip, nstrip) = sum_matches(
            &s.hue,
            frame,
            &us[SURFACE..],
            &vs[SURFACE..],
            all_on,
            umax,
            vmax,
        );
        SphereScore {
            score: surf / nsurf as f32 - strip / nstrip.max(1) as f32,
            seen: true,
        }
    }

    /// How well a pixel of chroma `ab` matches sphere colour `hue`, in [0, 1].
    #[inline]
    pub(crate) fn matching(&self, ab: [f32; 2], hue: &Hue) -> f32 {
        hue.matching(ab)
    }
}

/// The sum of `hue`'s match over the samples at (`us`, `vs`) that lie on the image
/// (0 ≤ u < `umax`, 0 ≤ v < `vmax`), and their number; with `all_on` every sample is known to
/// lie on it and none is tested (the same sum, in the same order). A function rather than a
/// closure so that it can be inlined always, into callers compiled for AVX2 too.
#[inline(always)]
fn sum_matches(
    hue: &Hue,
    frame: &ChromaImage,
    us: &[f32],
    vs: &[f32],
    all_on: bool,
    umax: f32,
    vmax: f32,
) -> (f32, usize) {
    let mut acc = 0.0f32;
    if all_on && us.len() <= RING_SET && vs.len() == us.len() {
        // Four passes: the pixel and the fractions of every sample (a loop the compiler
        // vectorises: ⌊u⌋ by the rounding trick of `floor_of`, exact for 0 ≤ u < 2²²),
        // the corners gathered (scalar loads, one bounds check for them all), then every
        // sample interpolated and matched (vectorised), then summed in order. The same
        // values as one sample at a time through `ChromaImage::bilinear`.
        let n = us.len();
        let (mut k, mut fu, mut fv) = ([0u32; RING_SET], [0.0f32; RING_SET], [0.0f32; RING_SET]);
        let width = frame.width as u32;
        for ((((&u, &v), k), fu), fv) in us.iter().zip(vs).zip(&mut k).zip(&mut fu).zip(&mut fv) {
            let (i, j) = (floor_of(u), floor_of(v));
            *k = j * width + i;
            (*fu, *fv) = (u - i as f32, v - j as f32);
        }
        // Every sample lies inside the right and bottom borders (`all_on`: u < w − 1,
        // v < h − 1), so its four pixels are on the image: k + w + 1 < w·h.
        let last = k[..n].iter().copied().max().unwrap_or(0) as usize + frame.width + 1;
        let mut q = [[[0.0f32; 2]; 4]; RING_SET];
        if last < frame.px.len() {
            let (px, w) = (&frame.px[..], frame.width);
            for (q, &k) in q.iter_mut().zip(&k[..n]) {
                let k = k as usize;
                // SAFETY: k + w + 1 ≤ `last` < px.len(), checked above for every sample.
                *q = unsafe {
                    [
                        *px.get_unchecked(k),
                        *px.get_unchecked(k + 1),
                        *px.get_unchecked(k + w),
                        *px.get_unchecked(k + w + 1),
                    ]
                };
            }
        }
        let mut m = [0.0f32; RING_SET];
        for (((m, &q), &fu), &fv) in m.iter_mut().zip(&q).zip(&fu).zip(&fv) {
            *m = hue.matching(lerp(q, fu, fv));
        }
        for &x in &m[..n] {
            acc += x;
        }
        return (acc, n);
    }
    let mut n = 0;
    for (&u, &v) in us.iter().zip(vs) {
        if u >= 0.0 && v >= 0.0 && u < umax && v < vmax {
            acc += hue.matching(frame.bilinear(u, v));
            n += 1;
        }
    }
    (acc, n)
}
