//! Standing while ψ is lost: the walk (`laws::Vla`) needs the head pose; when the newest valid
//! ψ is older than `--stand-after` seconds of simulated time (the vision process is gone, or
//! sees nothing; counted from the controller's first state of the run while no valid ψ has
//! come yet), the controller hands the joints to the balance law ([`laws::Balance`], on the
//! state alone), which lands the free foot and stands. By default that is the walk's own ψ
//! gate's limit, `controller.psi_max_age`: the walk's gate bridges a short loss by holding the
//! last ψ, and where it stops (τh = 0) the balance law takes over, because the walk without τh
//! falls within a second (docs/fallback.md). Once ψ has been fresh again (no older than
//! `psi_max_age`) for `--walk-after` seconds and the balance law is not settling
//! ([`laws::Balance::settling`]), a fresh walk takes over, as a new controller
//! would (its restart ramp, from whatever motion it finds). Both handovers go through a
//! [`laws::Handover`]: no jump in torque. With ψ never lost the walk's torque passes bit for
//! bit.

use common::N_JOINTS;
use laws::{Balance, ControlLaw, Handover, Observation};
use model::Humanoid;

/// The ramp of the standby's handovers (balance law in, fresh walk in), s: as the plant's
/// (`plant.fallback_ramp`'s default).
pub const RAMP: f64 = 0.1;

/// `--walk-after`'s default, s: how long ψ must have been fresh before a fresh walk takes over.
pub const WALK_AFTER: f64 = 0.5;

/// `--stand-after`'s default for a walk whose ψ gate holds a ψ up to `psi_max_age` s
/// (`controller.psi_max_age`), with control period `dt` s: the gate's limit, at least a period.
pub fn default_stand_after(psi_max_age: f64, dt: f64) -> f64 {
    psi_max_age.max(dt)
}

/// The balance law standing in for the walk while ψ is lost.
pub struct Standby {
    humanoid: Humanoid,
    stand_after: f64,
    walk_after: f64,
    fresh_age: f64,
    stand: Option<Balance>,
    fresh_since: Option<f64>,
    /// Capture time of the newest valid ψ seen, or the time of the first observation while
    /// none has come, s.
    last_psi: Option<f64>,
    hand: Handover,
    /// Times the balance law took over.
    pub entries: u64,
}

impl Standby {
    /// Stand when ψ is older than `stand_after` s; walk again after `walk_after` s of ψ no
    /// older than `fresh_age` s; handovers of `ramp` s. A `stand_after` of 0 never stands.
    pub fn new(
        humanoid: Humanoid,
        stand_after: f64,
        walk_after: f64,
        fresh_age: f64,
        ramp: f64,
    ) -> anyhow::Result<Self> {
        for (name, v) in [("--stand-after", stand_after), ("--walk-after", walk_after)] {
            anyhow::ensure!(
                v.is_finite() && v >= 0.0,
                "{name} {v}: must be a duration >= 0 s"
            );
        }
        Ok(Self {
            humanoid,
            stand_after,
            walk_after,
            fresh_age,
            stand: None,
            fresh_since: None,
            last_psi: None,
            hand: Handover::new(ramp)?,
            entries: 0,
        })
    }

    /// Whether the balance law is in charge.
    pub fn standing(&self) -> bool {
        self.stand.is_some()
    }

    /// Forget the run (a new plant run starts).
    pub fn reset(&mut self) {
        self.stand = None;
        self.fresh_since = None;
        self.last_psi = None;
    }

    /// The torque for `obs` (N·m, role-numbered): the walk's, or the balance law's while ψ is
    /// lost, through the handover. When ψ is back, `walk` is replaced by a fresh one from
    /// `make` first.
    pub fn torque(
        &mut self,
        obs: &Observation,
        walk: &mut Box<dyn ControlLaw>,
        make: impl FnOnce() -> anyhow::Result<Box<dyn ControlLaw>>,
    ) -> anyhow::Result<[f64; N_JOINTS]> {
        let age = obs.t - obs.psi_captured;
        let fresh = obs.psi.is_some() && age <= self.fresh_age;
        if obs.psi.is_some() {
            self.last_psi = Some(obs.psi_captured);
        } else if self.last_psi.is_none() {
            self.last_psi = Some(obs.t);
        }
        if self.stand.is_some() {
            if !fresh {
                self.fresh_since = None;
            } else if obs.t - *self.fresh_since.get_or_insert(obs.t) >= self.walk_after
                && !self.stand.as_ref().is_some_and(Balance::settling)
            {
                *walk = make()?;
                self.stand = None;
                self.fresh_since = None;
                self.hand.begin(obs.t);
                eprintln!(
                    "controller: ψ is back at t = {:.3} s: a fresh walk takes over",
                    obs.t
                );
            }
        } else if self.stand_after > 0.0
            && self.last_psi.is_some_and(|c| obs.t - c > self.stand_after)
        {
            self.stand = Some(Balance::with_defaults(self.humanoid.clone()));
            self.hand.begin(obs.t);
            self.entries += 1;
            eprintln!(
                "controller: no valid ψ for {:.3} s at t = {:.3} s: the balance law stands the robot",
                self.stand_after, obs.t
            );
        }
        let tau = match self.stand.as_mut() {
            Some(b) => b.torque(&Observation { psi: None, ..*obs }),
            None => walk.torque(obs),
        };
        Ok(self.hand.torque(obs.t, obs.support, &tau))
    }
}
