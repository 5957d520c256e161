//! Which ψ the head term uses, and the fallback when vision has none (shared by the
//! controller process and the in-process runner through [`crate::Vla`]).
//!
//! The controller is handed the newest ψ message if it is valid ([`Observation::psi`], with
//! its capture time). When the newest is invalid or missing:
//! - **hold**: the last valid ψ is used while it is at most `controller.psi_max_age` s old
//!   (simulated time since its capture);
//! - **drop**: beyond that, τh = 0 for the period (ψ treated as equal to ψd).
//!
//! Why not hold the last ψ for ever: the head moves about 0.5 m/s and bobs ±3 cm per step, so
//! a stale ψ soon pulls the head towards a place it no longer is, with K_p = 10⁴ N/m on y and
//! z (1 cm → 100 N). Zero τh is what the printed law does with δψ = 0; the feed-forward and
//! gait terms keep walking for a while without it (the ablation "without τh" walks 13–19
//! steps), so a short outage is survivable and a long one is at least not driven by a wrong
//! measurement. Every such period is counted ([`PsiStats`]).

use nalgebra::Isometry3;
use serde::Serialize;

use crate::Observation;

/// Counts of how ψ was used, per control period.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct PsiStats {
    /// Periods seen by the head term.
    pub periods: u64,
    /// Periods with the newest ψ valid (used as is).
    pub fresh: u64,
    /// Fallback periods: newest ψ invalid or missing, the last valid one held (within the age
    /// limit).
    pub held: u64,
    /// Fallback periods: no valid ψ within the age limit, τh = 0.
    pub dropped: u64,
    /// Largest age of a ψ used, s of simulated time.
    pub max_age_s: f64,
    /// Mean age of the ψ used, s.
    pub mean_age_s: f64,
}

impl PsiStats {
    /// One line for logs: periods, fresh, fallbacks (held, τh = 0), ψ age max and mean.
    pub fn line(&self) -> String {
        format!(
            "{} periods, {} fresh, {} fallback ({} held, {} with τh = 0), age max {:.1} ms mean {:.2} ms",
            self.periods,
            self.fresh,
            self.fallback(),
            self.held,
            self.dropped,
            self.max_age_s * 1e3,
            self.mean_age_s * 1e3
        )
    }

    /// Fallback periods (held + dropped).
    pub fn fallback(&self) -> u64 {
        self.held + self.dropped
    }
}

/// The newest valid ψ within an age limit.
#[derive(Debug, Clone)]
pub struct PsiGate {
    max_age: f64,
    last: Option<(f64, Isometry3<f64>)>,
    stats: PsiStats,
    age_sum: f64,
    /// Whether a valid ψ has been seen at all (periods before it are not fallbacks: nothing
    /// has been measured yet, the head term waits).
    seen: bool,
}

impl PsiGate {
    /// A gate holding a ψ for at most `max_age` s.
    pub fn new(max_age: f64) -> Self {
        Self {
            max_age,
            last: None,
            stats: PsiStats::default(),
            age_sum: 0.0,
            seen: false,
        }
    }

    /// ψ (H_T_R) to use this period, or `None` for τh = 0.
    pub fn select(&mut self, obs: &Observation) -> Option<Isometry3<f64>> {
        self.stats.periods += 1;
        if let Some(p) = obs.psi {
            self.last = Some((obs.psi_captured, p.to_isometry()));
            self.seen = true;
            self.stats.fresh += 1;
        } else if !self.seen {
            return None;
        }
        let (t, psi) = self.last?;
        let age = (obs.t - t).max(0.0);
        if obs.psi.is_none() {
            if age > self.max_age {
                self.stats.dropped += 1;
                return None;
            }
            self.stats.held += 1;
        }
        self.stats.max_age_s = self.stats.max_age_s.max(age);
        self.age_sum += age;
        let used = self.stats.fresh + self.stats.held;
        self.stats.mean_age_s = self.age_sum / used.max(1) as f64;
        Some(psi)
    }

    /// The counts so far.
    pub fn stats(&self) -> PsiStats {
        self.stats
    }
}
