//! The plant's fallback supervisor: which torque the plant applies each period, the
//! controller's or its fallback's, with no I/O. The plant process, the in-process gap
//! experiments and anything else that stands in for a silent controller run this one type:
//! the transport says what the controller gave for the period ([`Answer`]), the supervisor
//! decides ([`Supervisor::decide`]) and says when it takes over or hands back ([`Change`]).
//!
//! The fallback law is [`laws::Balance`]: it lands the free foot (a capture-point step), comes
//! to rest in double support and stands for as long as the silence lasts. It sees exactly what
//! a controller sees of the robot — the state message the plant publishes (encoders, the
//! support foot's IMU pitch, foot switches), turned into an [`laws::Observation`] by the same
//! [`laws::wire::observation`] — and no ψ, no ground truth. A fresh law instance starts at each
//! entry, so it takes over from whatever moment of the gait the controller went silent in.
//!
//! Every torque the plant applies, the controller's and the fallback's, passes through one
//! [`laws::Handover`]: when the fallback takes over, and when a controller takes back, the
//! applied torque is continuous and the difference fades out over `plant.fallback_ramp`. With
//! no handover under way the controller's torque passes bit for bit, so a run that never
//! falls back is unchanged.

use anyhow::Result;
use common::msg::PlantState;
use common::N_JOINTS;
use laws::{Balance, BalanceConfig, ControlLaw, Handover};
use model::Humanoid;

/// What the controller gave for this period, as the plant's transport saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Answer {
    /// A torque in force for this state (N·m, role-numbered, within the contract): its answer
    /// to this state, or in real time its newest still in force.
    Torque([f64; N_JOINTS]),
    /// Its last command carried the SHUTDOWN flag.
    Shutdown,
    /// Its command for this state was out of contract.
    Rejected,
    /// Nothing in time.
    Silent,
}

/// The torque of one period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// The torque to apply, N·m, role-numbered.
    pub tau: [f64; N_JOINTS],
    /// Whether the fallback's law computed it.
    pub fallback: bool,
    /// What changed in this period, if anything.
    pub change: Option<Change>,
}

/// A change of who drives the robot, for the caller to say and log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Change {
    /// The fallback took over, for this reason.
    Entered(Cause),
    /// A controller answers, but the balance law is still settling: it keeps the robot until
    /// it stands at rest (said once per takeover).
    HeldBack,
    /// A controller took the robot back.
    Left,
    /// A controller took the robot back although the balance law was still settling: it had
    /// held the robot for `plant.settle_limit` (counted,
    /// [`Supervisor::settle_limit_handbacks`]).
    LeftAtSettleLimit,
}

/// Why the fallback took over.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cause {
    /// No valid torque in time (`plant.fallback_after`, or `plant.lockstep_patience`).
    Silence,
    /// The controller's last command carried its SHUTDOWN flag.
    Shutdown,
    /// The controller's command for this period was rejected (out of contract): the
    /// fallback covers the period, and the plant keeps waiting for the controller.
    Rejected,
}

impl Cause {
    /// What happened, in words.
    pub fn describe(self) -> &'static str {
        match self {
            Cause::Silence => "no controller answer",
            Cause::Shutdown => "the controller shut down",
            Cause::Rejected => "a rejected torque",
        }
    }
}

/// Whether a controller that answers may take the robot back.
enum Leave {
    /// Yes: the balance law is at rest (or only covered a rejected command).
    Now,
    /// Yes, though the balance law is still settling: the settle limit is up.
    AtLimit,
    /// No: the balance law is settling.
    NotYet,
}

/// The fallback supervisor's state across periods.
pub struct Supervisor {
    /// The controller's model of the robot (the nominal one, not the simulator's).
    humanoid: Humanoid,
    /// The balance law's gains (`[plant.fallback]`).
    gains: BalanceConfig,
    law: Option<Balance>,
    hand: Handover,
    /// Why it is in charge.
    cause: Option<Cause>,
    /// The state seq at which it last took over: torques answering older states belong to the
    /// controller that went silent.
    pub since_seq: u64,
    /// Times it took over.
    pub entries: u64,
    /// Periods it was applied.
    pub periods: u64,
    /// A controller's answer has been held back since it last took over (said once).
    held_back: bool,
    /// Simulated time (s) after a takeover from which a controller that answers takes the
    /// robot back even while the balance law is settling (`plant.settle_limit`; +∞: never).
    settle_limit: f64,
    /// Simulated time of the last takeover, s.
    entered_at: f64,
    /// Hand-backs at `settle_limit`, the balance law still settling.
    pub settle_limit_handbacks: u64,
}

impl Supervisor {
    /// The balance fallback for `humanoid` with `gains` (`[plant.fallback]`), handing torques
    /// over in `ramp` seconds (`plant.fallback_ramp`) and handing the robot back to a
    /// controller that answers at the latest `settle_limit` seconds of simulated time after a
    /// takeover, settled or not (`plant.settle_limit`; +∞: only once settled).
    pub fn new(
        humanoid: Humanoid,
        gains: BalanceConfig,
        ramp: f64,
        settle_limit: f64,
    ) -> Result<Self> {
        if settle_limit.is_nan() || settle_limit <= 0.0 {
            anyhow::bail!("settle limit {settle_limit} s: must be a duration > 0 s (or inf)");
        }
        Balance::new(humanoid.clone(), gains.clone())?;
        Ok(Self {
            humanoid,
            gains,
            law: None,
            hand: Handover::new(ramp)?,
            cause: None,
            since_seq: 0,
            entries: 0,
            periods: 0,
            held_back: false,
            settle_limit,
            entered_at: 0.0,
            settle_limit_handbacks: 0,
        })
    }

    /// Whether it is in charge because the controller is gone (silent or shut down), not for
    /// a rejected command: then a lockstep plant no longer waits for it.
    pub fn holds(&self) -> bool {
        self.law.is_some() && self.cause != Some(Cause::Rejected)
    }

    /// The balance law in charge, if any (for experiments that look at its estimates).
    pub fn law(&self) -> Option<&Balance> {
        self.law.as_ref()
    }

    /// Sets the handover ramp (s) of the next takeover or hand-back.
    pub fn set_ramp(&mut self, ramp: f64) -> Result<()> {
        Ok(self.hand.set_ramp(ramp)?)
    }

    /// The torque of the period of `state` (the message just published) given what the
    /// controller gave for it: the controller's torque through the handover (unchanged unless
    /// it has just taken the robot back), or the balance law's when the controller shut down,
    /// was rejected or is silent, or while the balance law, in charge, is still settling
    /// ([`Balance::settling`]: a controller that answers then is held back and answers again
    /// next period, up to the settle limit after the takeover; a new controller starts a fresh
    /// law at every state flagged `FALLBACK_ACTIVE`).
    pub fn decide(&mut self, answer: Answer, state: &PlantState) -> Decision {
        let mut change = None;
        let offered = match answer {
            Answer::Torque(tau) => Some(tau),
            Answer::Shutdown => {
                change = self.enter(Cause::Shutdown, state);
                None
            }
            Answer::Rejected | Answer::Silent => None,
        };
        let mut at_limit = false;
        let taken = offered.filter(|_| match self.may_leave(state.t_sim) {
            Leave::Now => true,
            Leave::AtLimit => {
                at_limit = true;
                true
            }
            Leave::NotYet => {
                if !self.held_back {
                    self.held_back = true;
                    change = Some(Change::HeldBack);
                }
                false
            }
        });
        match taken {
            Some(tau) => {
                if self.leave(state.t_sim) {
                    change = Some(if at_limit {
                        self.settle_limit_handbacks += 1;
                        Change::LeftAtSettleLimit
                    } else {
                        Change::Left
                    });
                }
                Decision {
                    tau: self.controller(state, &tau),
                    fallback: false,
                    change,
                }
            }
            None => {
                let cause = if answer == Answer::Rejected {
                    Cause::Rejected
                } else {
                    Cause::Silence
                };
                if let Some(c) = self.enter(cause, state) {
                    change = Some(c);
                }
                Decision {
                    tau: self.torque(state),
                    fallback: true,
                    change,
                }
            }
        }
    }

    /// Takes over at `state` for `cause` (a no-op if already in charge, but for a controller
    /// that was rejected and then went silent: then the fallback holds). Returns the change
    /// to report (none for a rejected command, which the plant reports itself).
    fn enter(&mut self, cause: Cause, state: &PlantState) -> Option<Change> {
        if self.law.is_some() {
            if cause != Cause::Rejected && self.cause == Some(Cause::Rejected) {
                self.cause = Some(cause);
                self.entries += 1;
                self.since_seq = state.seq;
                return Some(Change::Entered(cause));
            }
            return None;
        }
        self.cause = Some(cause);
        // Checked by `new`: the gains are valid.
        self.law = Balance::new(self.humanoid.clone(), self.gains.clone()).ok();
        self.held_back = false;
        self.entered_at = state.t_sim;
        self.hand.begin(state.t_sim);
        if cause == Cause::Rejected {
            return None;
        }
        self.entries += 1;
        self.since_seq = state.seq;
        Some(Change::Entered(cause))
    }

    /// Whether a controller that answers may take the robot back at `t_sim` (s): not while
    /// the balance law is settling, unless it has held the robot for the settle limit.
    fn may_leave(&self, t_sim: f64) -> Leave {
        if self.cause == Some(Cause::Rejected) || !self.law.as_ref().is_some_and(Balance::settling)
        {
            Leave::Now
        } else if t_sim - self.entered_at >= self.settle_limit {
            Leave::AtLimit
        } else {
            Leave::NotYet
        }
    }

    /// Hands back to a controller at time `t_sim` (s): its next torque starts from the one
    /// applied last. Whether the fallback had held the robot (not merely covered a rejected
    /// command).
    fn leave(&mut self, t_sim: f64) -> bool {
        let was = self.cause.take();
        if self.law.take().is_some() {
            self.hand.begin(t_sim);
            return was != Some(Cause::Rejected);
        }
        false
    }

    /// The controller's torque through the handover.
    fn controller(&mut self, state: &PlantState, tau: &[f64; N_JOINTS]) -> [f64; N_JOINTS] {
        match state.support_side() {
            Ok(support) => self.hand.torque(state.t_sim, support, tau),
            Err(_) => *tau,
        }
    }

    /// The fallback torque for `state` through the handover; zeros if not in charge or if the
    /// message cannot be decoded (it is the plant's own, so it always can).
    fn torque(&mut self, state: &PlantState) -> [f64; N_JOINTS] {
        let Some(law) = self.law.as_mut() else {
            return [0.0; N_JOINTS];
        };
        self.periods += 1;
        match laws::wire::observation(state, None) {
            Ok(obs) => {
                let tau = law.torque(&obs);
                self.hand.torque(obs.t, obs.support, &tau)
            }
            Err(_) => [0.0; N_JOINTS],
        }
    }
}
