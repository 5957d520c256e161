//! Random states shared by the dynamics tests (`mod support;`).
#![allow(dead_code)]

use common::SplitMix64;

/// A random state: q in [-1, 1] rad, qd in [-3, 3] rad/s, qdd in [-10, 10] rad/s².
pub fn random_state(rng: &mut SplitMix64, n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let q = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
    let qd = (0..n).map(|_| rng.range(-3.0, 3.0)).collect();
    let qdd = (0..n).map(|_| rng.range(-10.0, 10.0)).collect();
    (q, qd, qdd)
}

pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}
