//! The search over poses: a population evolved by a genetic algorithm (elitism, binary
//! tournaments, blend crossover, Gaussian mutation with adaptive steps), and a pattern
//! search that polishes its best. Rotations turn about a pivot (the centroid of the spheres
//! that take part), not about Σ_R's origin, which on a course may be metres away.

use common::SplitMix64;
use nalgebra::{UnitQuaternion, Vector3};

use super::geometry::Pose;

/// The pattern search's first step across the view, pixels at the pivot's depth (4 in
/// depth; 0.002 rad in rotation).
pub(crate) const FIRST_STEP_PX: f32 = 0.5;

/// The parabola's vertex is tried only if it lies farther than this fraction of the step from
/// the best (nearer, it would change the pose by less than the next, halved step).
const PARABOLA_MIN_STEP: f32 = 0.125;

/// A hypothesis and its fitness.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Individual {
    pub(crate) pose: Pose,
    pub(crate) fit: f32,
}

impl Individual {
    /// A hypothesis not evaluated yet.
    pub(crate) fn unscored(pose: Pose) -> Self {
        Self {
            pose,
            fit: f32::NEG_INFINITY,
        }
    }
}

/// The population and the search state carried from frame to frame.
#[derive(Debug, Clone)]
pub(crate) struct Search {
    pub(crate) pop: Vec<Individual>,
    next: Vec<Individual>,
    rng: SplitMix64,
    /// Mutation step of the position (per axis), m.
    pub(crate) step_t: f32,
    /// Mutation step of the orientation (per axis), rad.
    pub(crate) step_r: f32,
    /// Centre of rotation in Σ_R.
    pub(crate) pivot: Vector3<f32>,
}

impl Search {
    /// An empty search, room for `n` hypotheses, randomness from `seed`.
    pub(crate) fn new(n: usize, seed: u64) -> Self {
        Self {
            pop: Vec::with_capacity(2 * n),
            next: Vec::with_capacity(2 * n),
            rng: SplitMix64::new(seed),
            step_t: 0.0,
            step_r: 0.0,
            pivot: Vector3::zeros(),
        }
    }

    /// A fresh population of `n`: `centre` and mutants of it at steps `step_t` m,
    /// `step_r` rad.
    pub(crate) fn restart(&mut self, centre: Pose, n: usize, step_t: f32, step_r: f32) {
        self.step_t = step_t;
        self.step_r = step_r;
        self.pop.clear();
        self.pop.push(Individual::unscored(centre));
        while self.pop.len() < n {
            let p = self.mutate(centre, 1.0);
            self.pop.push(Individual::unscored(p));
        }
    }

    /// Where the pivot is seen from the camera at `p`.
    pub(crate) fn pivot_in_camera(&self, p: &Pose) -> Vector3<f32> {
        p.q * self.pivot + p.t
    }

    /// `p` turned by `dq` (Σ_C axes) about the pivot.
    pub(crate) fn rotate(&self, p: Pose, dq: UnitQuaternion<f32>) -> Pose {
        let c = self.pivot_in_camera(&p);
        // Renormalised: a hypothesis turned frame after frame in f32 drifts off the unit
        // sphere (by 5e-5 over a minute's walk), and ψ's quaternion with it.
        let mut q = dq * p.q;
        q.renormalize();
        Pose {
            t: dq * (p.t - c) + c,
            q,
        }
    }

    /// `p` moved by a motion (`dq` about the pivot, then `dc`).
    pub(crate) fn moved(&self, p: Pose, (dq, dc): (UnitQuaternion<f32>, Vector3<f32>)) -> Pose {
        let p = self.rotate(p, dq);
        Pose { t: p.t + dc, ..p }
    }

    /// The best hypothesis (the last of equals).
    pub(crate) fn best(&self) -> Individual {
        let mut best = self.pop[0];
        for ind in &self.pop[1..] {
            if ind.fit >= best.fit {
                best = *ind;
            }
        }
        best
    }

    /// The best hypothesis, the first of equals (a fresh population starts from its seed).
    pub(crate) fn leader(&self) -> Individual {
        let mut lead = self.pop[0];
        for ind in &self.pop[1..] {
            if ind.fit > lead.fit {
                lead = *ind;
            }
        }
        lead
    }

    /// Put `ind` in place of the worst hypothesis.
    pub(crate) fn replace_worst(&mut self, ind: Individual) {
        if let Some(worst) = self.pop.iter_mut().min_by(|a, b| a.fit.total_cmp(&b.fit)) {
            *worst = ind;
        }
    }

    /// Evaluate every hypothesis with `fitness`.
    pub(crate) fn score_all(&mut self, fitness: &mut impl FnMut(&Pose) -> f32) {
        for ind in &mut self.pop {
            ind.fit = fitness(&ind.pose);
        }
    }

    /// `generations` GA generations, keeping `elite` unchanged each. The population must be
    /// evaluated.
    pub(crate) fn evolve(
        &mut self,
        generations: usize,
        elite: usize,
        fitness: &mut impl FnMut(&Pose) -> f32,
    ) {
        let n = self.pop.len();
        let elite = elite.min(n);
        for g in 0..generations {
            // Stable sort with a total order: deterministic ties.
            self.pop.sort_by(|a, b| b.fit.total_cmp(&a.fit));
            self.next.clear();
            self.next.extend_from_slice(&self.pop[..elite]);
            // Coarse to fine within the frame.
            let shrink = 0.6f32.powi(g as i32);
            while self.next.len() < n {
                let a = self.tournament();
                let child = if self.rng.uniform() < 0.5 {
                    let b = self.tournament();
                    let w = self.rng.uniform() as f32;
                    // Blend where the parents put the pivot, and their orientations.
                    let c = self.pivot_in_camera(&a) * w + self.pivot_in_camera(&b) * (1.0 - w);
                    let q = a.q.try_slerp(&b.q, 1.0 - w, 1e-6).unwrap_or(a.q);
                    Pose {
                        t: c - q * self.pivot,
                        q,
                    }
                } else {
                    a
                };
                // Spread the steps over a factor 8 so that both coarse and fine moves are tried.
                let scale = shrink * 0.5f32.powi((self.rng.next_u64() % 4) as i32) * 2.0;
                let pose = self.mutate(child, scale);
                let fit = fitness(&pose);
                self.next.push(Individual { pose, fit });
            }
            std::mem::swap(&mut self.pop, &mut self.next);
        }
    }

    /// Binary tournament.
    fn tournament(&mut self) -> Pose {
        let n = self.pop.len() as u64;
        let a = &self.pop[(self.rng.next_u64() % n) as usize];
        let b = &self.pop[(self.rng.next_u64() % n) as usize];
        if a.fit >= b.fit {
            a.pose
        } else {
            b.pose
        }
    }

    /// Gaussian mutation: position per axis, orientation as a small rotation about the
    /// pivot (in Σ_C axes), both scaled from the current adaptive steps.
    pub(crate) fn mutate(&mut self, p: Pose, scale: f32) -> Pose {
        let (st, sr) = (self.step_t * scale, self.step_r * scale);
        let mut n = || self.rng.normal() as f32;
        let dt = Vector3::new(n(), n(), n()) * st;
        let dr = Vector3::new(n(), n(), n()) * sr;
        let p = self.rotate(p, UnitQuaternion::from_scaled_axis(dr));
        Pose { t: p.t + dt, ..p }
    }

    /// Pattern search from `start`, `sweeps` times: for each of x, y, z and the rotations
    /// about x, y, z (Σ_C axes through the pivot), try ± the step and keep an improvement;
    /// where neither improves, try the vertex of the parabola through the three fits (kept if
    /// better) and halve the step. With `halvings` > 0, a coordinate whose step has halved
    /// that many times is settled, and the search ends early when all six are. `fx` is the
    /// focal length, pixels (the first steps are half a pixel, [`FIRST_STEP_PX`]).
    pub(crate) fn refine(
        &self,
        start: Individual,
        sweeps: usize,
        halvings: usize,
        fx: f32,
        fitness: &mut impl FnMut(&Pose) -> f32,
    ) -> Individual {
        let mut best = start;
        let z = self.pivot_in_camera(&best.pose).z.max(0.1);
        // About half a pixel for x and y, more in depth (seen by size and spread only).
        let px = FIRST_STEP_PX * z / fx;
        let mut steps = [px, px, 4.0 * px, 0.002, 0.002, 0.002];
        // Times each coordinate's step has halved; one halved `halvings` times is settled.
        let mut halved = [0usize; 6];
        let settled = |h: usize| halvings > 0 && h >= halvings;
        for _ in 0..sweeps {
            if halved.iter().all(|&h| settled(h)) {
                break;
            }
            for (k, step) in steps.iter_mut().enumerate() {
                if settled(halved[k]) {
                    continue;
                }
                // `from` moved by d along coordinate k.
                let along = |from: &Pose, d: f32| {
                    if k < 3 {
                        let mut p = *from;
                        p.t[k] += d;
                        p
                    } else {
                        let mut axis = Vector3::zeros();
                        axis[k - 3] = d;
                        self.rotate(*from, UnitQuaternion::from_scaled_axis(axis))
                    }
                };
                let mut tried = [f32::NEG_INFINITY; 2];
                let mut improved = false;
                for (n, sign) in [1.0f32, -1.0].into_iter().enumerate() {
                    let cand = along(&best.pose, sign * *step);
                    let fit = fitness(&cand);
                    tried[n] = fit;
                    if fit > best.fit {
                        best = Individual { pose: cand, fit };
                        improved = true;
                        break;
                    }
                }
                if !improved {
                    // Both sides worse: the parabola through them and the best has its
                    // vertex within half a step; worth a try unless it is next to the best.
                    let [up, down] = tried;
                    let curvature = 2.0 * best.fit - up - down;
                    if curvature > 0.0 {
                        let d = 0.5 * *step * (up - down) / curvature;
                        if d.abs() > PARABOLA_MIN_STEP * *step {
                            let cand = along(&best.pose, d);
                            let fit = fitness(&cand);
                            if fit > best.fit {
                                best = Individual { pose: cand, fit };
                            }
                        }
                    }
                    *step *= 0.5;
                    halved[k] += 1;
                }
            }
        }
        best
    }
}
