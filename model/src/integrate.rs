//! Fixed-step integration of the free dynamics (no contact): classic 4th-order Runge–Kutta on
//! (q, q̇). Buffers are allocated once in [`Rk4::new`].

use crate::fd::forward_dynamics;
use crate::{Data, DynamicsError, Model};

/// RK4 integrator with its own scratch.
#[derive(Debug, Clone)]
pub struct Rk4 {
    q0: Vec<f64>,
    v0: Vec<f64>,
    qt: Vec<f64>,
    vt: Vec<f64>,
    kq: [Vec<f64>; 4],
    kv: [Vec<f64>; 4],
}

impl Rk4 {
    /// Scratch for `model`.
    pub fn new(model: &Model) -> Self {
        let z = vec![0.0; model.nq()];
        Self {
            q0: z.clone(),
            v0: z.clone(),
            qt: z.clone(),
            vt: z.clone(),
            kq: [z.clone(), z.clone(), z.clone(), z.clone()],
            kv: [z.clone(), z.clone(), z.clone(), z],
        }
    }

    /// Advance (q, q̇) by `dt` seconds under constant torques `tau`.
    pub fn step(
        &mut self,
        model: &Model,
        data: &mut Data,
        q: &mut [f64],
        qd: &mut [f64],
        tau: &[f64],
        dt: f64,
    ) -> Result<(), DynamicsError> {
        self.q0.copy_from_slice(q);
        self.v0.copy_from_slice(qd);
        for (s, c) in [0.0, 0.5, 0.5, 1.0].into_iter().enumerate() {
            if s == 0 {
                self.qt.copy_from_slice(&self.q0);
                self.vt.copy_from_slice(&self.v0);
            } else {
                for i in 0..q.len() {
                    self.qt[i] = self.q0[i] + c * dt * self.kq[s - 1][i];
                    self.vt[i] = self.v0[i] + c * dt * self.kv[s - 1][i];
                }
            }
            forward_dynamics(model, data, &self.qt, &self.vt, tau)?;
            self.kq[s].copy_from_slice(&self.vt);
            self.kv[s].copy_from_slice(&data.qdd);
        }
        for i in 0..q.len() {
            q[i] = self.q0[i]
                + dt / 6.0
                    * (self.kq[0][i] + 2.0 * self.kq[1][i] + 2.0 * self.kq[2][i] + self.kq[3][i]);
            qd[i] = self.v0[i]
                + dt / 6.0
                    * (self.kv[0][i] + 2.0 * self.kv[1][i] + 2.0 * self.kv[2][i] + self.kv[3][i]);
        }
        Ok(())
    }
}
