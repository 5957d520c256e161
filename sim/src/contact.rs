//! Unilateral constraints with Coulomb friction, solved at the velocity level once per step
//! (time-stepping in the manner of Stewart–Trinkle / Anitescu, solved by projected
//! Gauss–Seidel as Bullet and MuJoCo's PGS do).
//!
//! Each constraint row r has a Jacobian J_r (1×n), a lower bound on its velocity after the
//! step and an impulse λ_r. Normal rows (foot sole points against the floor) and joint-limit
//! rows push only (λ ≥ 0); a friction row belongs to a normal row and stays inside the
//! friction cone |λ_t| ≤ μ λ_n. The rows' velocities after the step are u = J v_free + W λ
//! with W = J H⁻¹ Jᵀ, H the step's (mass + implicit damping) matrix.

use model::fd::ltdl_solve;
use model::Model;

/// Upper bound on simultaneous rows: 2 feet × 2 sole points × (normal + friction) + joint limits.
pub const MAX_ROWS: usize = 8 + 24;

/// What kind of row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RowKind {
    /// Non-penetration: u ≥ target, λ ≥ 0.
    Normal,
    /// Friction of the normal row `normal` (an index into the rows), |λ| ≤ μ λ_normal, u → 0.
    Friction {
        /// Index of the normal row this friction row belongs to.
        normal: usize,
    },
    /// One-sided joint limit: u ≥ target, λ ≥ 0.
    Limit,
}

/// A constraint set with its solver scratch (allocated once).
#[derive(Debug, Clone)]
pub struct Constraints {
    n: usize,
    /// Number of active rows.
    pub rows: usize,
    /// Row kinds.
    pub kind: Vec<RowKind>,
    /// Row Jacobians, row-major (rows × n).
    pub jac: Vec<f64>,
    /// Lower bound on each row's velocity after the step (m/s or rad/s).
    pub target: Vec<f64>,
    /// Impulses (N·s or N·m·s), warm start in, solution out.
    pub impulse: Vec<f64>,
    /// Row velocities after the step.
    pub velocity: Vec<f64>,
    /// H⁻¹ Jᵀ, row-major (rows × n).
    y: Vec<f64>,
    /// Delassus matrix W = J H⁻¹ Jᵀ (rows × rows, stride MAX_ROWS).
    w: Vec<f64>,
    /// Free velocities of the rows, J v_free.
    u_free: Vec<f64>,
}

impl Constraints {
    /// Scratch for a model with `n` degrees of freedom.
    pub fn new(n: usize) -> Self {
        Self {
            n,
            rows: 0,
            kind: vec![RowKind::Normal; MAX_ROWS],
            jac: vec![0.0; MAX_ROWS * n],
            target: vec![0.0; MAX_ROWS],
            impulse: vec![0.0; MAX_ROWS],
            velocity: vec![0.0; MAX_ROWS],
            y: vec![0.0; MAX_ROWS * n],
            w: vec![0.0; MAX_ROWS * MAX_ROWS],
            u_free: vec![0.0; MAX_ROWS],
        }
    }

    /// Forget all rows.
    pub fn clear(&mut self) {
        self.rows = 0;
    }

    /// Add a row; returns its index, or `None` when full. `jac` is written by the caller into
    /// [`Self::row_jacobian`] of the returned index.
    pub fn push(&mut self, kind: RowKind, target: f64, warm: f64) -> Option<usize> {
        if self.rows == MAX_ROWS {
            return None;
        }
        let r = self.rows;
        self.kind[r] = kind;
        self.target[r] = target;
        self.impulse[r] = warm;
        self.jac[r * self.n..(r + 1) * self.n]
            .iter_mut()
            .for_each(|x| *x = 0.0);
        self.rows += 1;
        Some(r)
    }

    /// Mutable Jacobian of row `r`.
    pub fn row_jacobian(&mut self, r: usize) -> &mut [f64] {
        &mut self.jac[r * self.n..(r + 1) * self.n]
    }

    /// Solve for the impulses with `iterations` sweeps of projected Gauss–Seidel, given the
    /// factor of H (from [`model::fd::ltdl`]) and the free velocity. Adds H⁻¹ Jᵀ λ to `v`.
    pub fn solve(
        &mut self,
        model: &Model,
        factor: &nalgebra::DMatrix<f64>,
        v: &mut [f64],
        mu: f64,
        iterations: usize,
    ) {
        let (n, m) = (self.n, self.rows);
        if m == 0 {
            return;
        }
        for r in 0..m {
            let (jr, yr) = (
                &self.jac[r * n..(r + 1) * n],
                &mut self.y[r * n..(r + 1) * n],
            );
            yr.copy_from_slice(jr);
            ltdl_solve(model, factor, yr);
            self.u_free[r] = jr.iter().zip(v.iter()).map(|(a, b)| a * b).sum();
        }
        for r in 0..m {
            for s in r..m {
                let jr = &self.jac[r * n..(r + 1) * n];
                let ys = &self.y[s * n..(s + 1) * n];
                let value: f64 = jr.iter().zip(ys).map(|(a, b)| a * b).sum();
                self.w[r * MAX_ROWS + s] = value;
                self.w[s * MAX_ROWS + r] = value;
            }
        }
        for _ in 0..iterations {
            let mut change: f64 = 0.0;
            for r in 0..m {
                let mut u = self.u_free[r];
                for s in 0..m {
                    u += self.w[r * MAX_ROWS + s] * self.impulse[s];
                }
                let d = self.w[r * MAX_ROWS + r].max(1e-12);
                let old = self.impulse[r];
                self.impulse[r] = match self.kind[r] {
                    RowKind::Normal | RowKind::Limit => (old - (u - self.target[r]) / d).max(0.0),
                    RowKind::Friction { normal } => {
                        let bound = mu * self.impulse[normal];
                        (old - (u - self.target[r]) / d).clamp(-bound, bound)
                    }
                };
                change = change.max((self.impulse[r] - old).abs());
            }
            // Converged: no impulse moved by more than 1 µN·s in a sweep.
            if change < 1e-6 {
                break;
            }
        }
        for r in 0..m {
            let mut u = self.u_free[r];
            for s in 0..m {
                u += self.w[r * MAX_ROWS + s] * self.impulse[s];
            }
            self.velocity[r] = u;
            let lam = self.impulse[r];
            for (vi, yi) in v.iter_mut().zip(&self.y[r * n..(r + 1) * n]) {
                *vi += yi * lam;
            }
        }
    }
}
