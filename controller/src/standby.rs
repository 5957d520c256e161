//! Standing while ψ is lost: the walk (`laws::Vla`) needs the head pose; when the newest valid
//! ψ is older than `--stand-after` seconds of simulated time (the vision process is gone, or
//! sees nothing; counted from the controller's first state of the run while no valid ψ has
//! come yet), the controller hands the joints to the balance law ([`laws::Balance`], on the
//! state alone), which lands the free foot and stands. By default that is the walk's own ψ
//! gate's limit, `controller.vla.psi_max_age`: the walk's gate bridges a short loss by holding the
//! last ψ, and where it stops (τh = 0) the balance law takes over, because the walk without τh
//! falls within a second (docs/fallback.md). Once ψ has been fresh again (no older than
//! `psi_max_age`) for `--walk-after` seconds and the balance law is not settling
//! ([`laws::Balance::settling`]), a fresh walk takes over, as a new controller
//! would (its restart ramp, from whatever motion it finds). Both handovers go through a
//! [`laws::Handover`]: no jump in torque. With ψ never lost the walk's torque passes bit for
//! bit.
//!
//! A ψ that comes back farther than [`STAND_REACH`] from the last one before the loss, or
//! higher or lower by more than [`STAND_RISE`], is not trusted: the robot stood meanwhile, so
//! its head has not gone far, and such a ψ is an estimator locked onto the wrong place (a
//! restarted one that searched from the run's start, where the course's repeating marker
//! codes look alike). The balance law stands on until ψ is back near where it was lost.

use common::N_JOINTS;
use laws::{Balance, ControlLaw, Handover, Observation};
use model::Humanoid;
use nalgebra::Vector3;

/// The ramp of the standby's handovers (balance law in, fresh walk in), s: as the plant's
/// (`plant.fallback_ramp`'s default).
pub const RAMP: f64 = 0.1;

/// `--walk-after`'s default, s: how long ψ must have been fresh before a fresh walk takes over.
pub const WALK_AFTER: f64 = 0.5;

/// How far the head may be from where ψ was lost, in Σ_R, for a returning ψ to be trusted,
/// m: coming to rest from a walk, the balance law may take a step or two (the head went 0.6 m
/// in a chaos run), and a third of the course's period (4.5 m) keeps the wrong period out.
pub const STAND_REACH: f64 = 1.5;

/// How far the head may have risen or sunk (along z_R) since ψ was lost, for a returning ψ
/// to be trusted, m: a robot standing keeps its head within a few centimetres of its walking
/// height.
pub const STAND_RISE: f64 = 0.2;

/// `--stand-after`'s default for a walk whose ψ gate holds a ψ up to `psi_max_age` s
/// (`controller.vla.psi_max_age`), with control period `dt` s: the gate's limit, at least a period.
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
    /// The head's position in Σ_R from the newest valid ψ, m.
    head: Option<Vector3<f64>>,
    /// While standing: where the head was when ψ was lost, m, and whether an untrusted ψ
    /// has been reported since.
    lost_at: Option<(Vector3<f64>, bool)>,
    /// Times the balance law took over.
    pub entries: u64,
    /// Periods with a fresh ψ not trusted while standing (farther than [`STAND_REACH`], or
    /// higher or lower by more than [`STAND_RISE`], than where ψ was lost).
    pub untrusted: u64,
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
            head: None,
            lost_at: None,
            entries: 0,
            untrusted: 0,
        })
    }

    /// Whether the balance law is in charge.
    pub fn standing(&self) -> bool {
        self.stand.is_some()
    }

    /// Makes `stand_after` at least the control period `dt` s (unless 0: never): a ψ one
    /// period old is never lost.
    pub fn at_least(&mut self, dt: f64) {
        if self.stand_after > 0.0 && dt.is_finite() {
            self.stand_after = self.stand_after.max(dt);
        }
    }

    /// Forget the run (a new plant run starts).
    pub fn reset(&mut self) {
        self.stand = None;
        self.fresh_since = None;
        self.last_psi = None;
        self.head = None;
        self.lost_at = None;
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
        let head = obs
            .psi
            .map(|p| p.to_isometry().inverse().translation.vector);
        let mut fresh = head.is_some() && age <= self.fresh_age;
        if let (Some(h), Some((lost, said))) = (head, self.lost_at.as_mut()) {
            let d = (h - *lost).norm();
            if fresh && (d > STAND_REACH || (h.z - lost.z).abs() > STAND_RISE) {
                fresh = false;
                self.untrusted += 1;
                if !*said {
                    *said = true;
                    eprintln!(
                        "controller: ψ at t = {:.3} s is {d:.2} m ({:+.2} m in height) from where it was lost while the robot stood (at most {STAND_REACH} m, ±{STAND_RISE} m): not trusted, the balance law stands on",
                        obs.t,
                        h.z - lost.z
                    );
                }
            }
        }
        if obs.psi.is_some() && (fresh || self.stand.is_none()) {
            self.last_psi = Some(obs.psi_captured);
            self.head = head;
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
                self.lost_at = None;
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
            self.lost_at = self.head.map(|h| (h, false));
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

#[cfg(test)]
mod tests {
    use super::*;
    use common::{ContactPhase, Side};
    use laws::Psi;
    use nalgebra::{Isometry3, Translation3};

    /// A walk that asks for nothing (its torque is not what is tested).
    struct Still;
    impl ControlLaw for Still {
        fn torque(&mut self, _: &Observation) -> [f64; N_JOINTS] {
            [0.0; N_JOINTS]
        }
    }

    /// Upright and at rest at time `t`, ψ of a head at `head` (Σ_R, m) captured now.
    fn obs(t: f64, head: Option<[f64; 3]>) -> Observation {
        Observation {
            t,
            t_switch: 0.0,
            support: Side::Right,
            switches: 0,
            q: [0.0; N_JOINTS],
            qd: [0.0; N_JOINTS],
            free_foot: ContactPhase::Flat,
            support_foot: ContactPhase::Flat,
            psi: head.map(|h| {
                Psi::from_isometry(&Isometry3::from(Translation3::new(h[0], h[1], h[2])).inverse())
            }),
            psi_captured: t,
        }
    }

    #[test]
    fn a_psi_back_far_from_where_it_was_lost_is_not_trusted_and_one_near_it_is() {
        let humanoid = Humanoid::default_model().expect("model");
        let mut s = Standby::new(humanoid, 0.1, WALK_AFTER, 0.1, RAMP).expect("standby");
        let mut walk: Box<dyn ControlLaw> = Box::new(Still);
        let mut run = |s: &mut Standby, from: f64, to: f64, head: Option<[f64; 3]>| {
            let mut t = from;
            while t < to {
                s.torque(&obs(t, head), &mut walk, || Ok(Box::new(Still)))
                    .expect("torque");
                t += 1e-3;
            }
        };
        let here = [3.0, 0.0, 0.07];
        run(&mut s, 0.0, 1.0, Some(here));
        assert!(!s.standing());
        run(&mut s, 1.0, 1.3, None);
        assert!(s.standing(), "ψ lost for 0.3 s");
        // A course period (4.5 m) back: for 2 s, four times --walk-after.
        run(&mut s, 1.3, 3.3, Some([here[0] - 4.5, 0.0, 0.07]));
        assert!(s.standing(), "walked on a ψ 4.5 m from where it was lost");
        assert!(s.untrusted > 1900, "{} periods not trusted", s.untrusted);
        // Half a metre low, as a lock onto the wrong place was once.
        run(&mut s, 3.3, 5.3, Some([here[0], 0.0, 0.07 - 0.5]));
        assert!(s.standing(), "walked on a ψ 0.5 m below where it was lost");
        assert!(s.untrusted > 3900, "{} periods not trusted", s.untrusted);
        // 0.6 m on, as far as the balance law went coming to rest in a chaos run: the walk
        // takes over.
        run(&mut s, 5.3, 6.3, Some([here[0] + 0.6, 0.0, 0.08]));
        assert!(
            !s.standing(),
            "a ψ 0.6 m from where it was lost was not trusted"
        );
        assert_eq!(s.entries, 1);
    }
}
