//! The plant's fallback: the law it applies while no valid torque arrives in time.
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
use laws::{Balance, ControlLaw, Handover};
use model::Humanoid;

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
    fn describe(self) -> &'static str {
        match self {
            Cause::Silence => "no controller answer",
            Cause::Shutdown => "the controller shut down",
            Cause::Rejected => "a rejected torque",
        }
    }
}

/// The fallback's state across periods.
pub struct Fallback {
    /// The controller's model of the robot (the nominal one, not the simulator's).
    humanoid: Humanoid,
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
}

impl Fallback {
    /// The balance fallback for `humanoid`, handing torques over in `ramp` seconds
    /// (`plant.fallback_ramp`).
    pub fn new(humanoid: Humanoid, ramp: f64) -> Result<Self> {
        Ok(Self {
            humanoid,
            law: None,
            hand: Handover::new(ramp)?,
            cause: None,
            since_seq: 0,
            entries: 0,
            periods: 0,
            held_back: false,
        })
    }

    /// Whether it is in charge because the controller is gone (silent or shut down), not for
    /// a rejected command: then a lockstep plant no longer waits for it.
    pub fn holds(&self) -> bool {
        self.law.is_some() && self.cause != Some(Cause::Rejected)
    }

    /// Takes over at state `state` for `cause` (a no-op if already in charge).
    pub fn enter(&mut self, cause: Cause, state: &PlantState, silence: std::time::Duration) {
        if self.law.is_some() {
            if cause != Cause::Rejected && self.cause == Some(Cause::Rejected) {
                // The controller, rejected, then went silent: now the fallback holds.
                self.cause = Some(cause);
                self.entries += 1;
                self.since_seq = state.seq;
            }
            return;
        }
        self.cause = Some(cause);
        self.law = Some(Balance::with_defaults(self.humanoid.clone()));
        self.held_back = false;
        self.hand.begin(state.t_sim);
        if cause == Cause::Rejected {
            return;
        }
        self.entries += 1;
        self.since_seq = state.seq;
        let wait = match cause {
            Cause::Silence => format!(" for {silence:?}"),
            Cause::Shutdown | Cause::Rejected => String::new(),
        };
        eprintln!(
            "plant: {}{wait} at t = {:.3} s: the fallback holds the robot",
            cause.describe(),
            state.t_sim
        );
    }

    /// Whether a controller that answers may take the robot back now: not while the balance
    /// law is settling ([`Balance::settling`]); it then answers again next period (a new
    /// controller starts a fresh law at every state flagged `FALLBACK_ACTIVE`). The first
    /// answer held back after each takeover is said, at time `t_sim` (s).
    pub fn may_leave(&mut self, t_sim: f64) -> bool {
        let may = self.cause == Some(Cause::Rejected)
            || !self.law.as_ref().is_some_and(Balance::settling);
        if !may && !self.held_back {
            self.held_back = true;
            eprintln!(
                "plant: a controller answers at t = {t_sim:.3} s; the balance law hands it the robot once it stands at rest"
            );
        }
        may
    }

    /// Hands back to a controller at time `t_sim` (s): its next torque starts from the one
    /// applied last.
    pub fn leave(&mut self, t_sim: f64) {
        let was = self.cause.take();
        if self.law.take().is_some() {
            self.hand.begin(t_sim);
            if was != Some(Cause::Rejected) {
                eprintln!("plant: a controller answers again at t = {t_sim:.3} s; fallback ends");
            }
        }
    }

    /// The controller's torque `tau` (N·m, role-numbered) for `state`, through the handover:
    /// unchanged unless a controller has just taken back from the fallback.
    pub fn controller(&mut self, state: &PlantState, tau: &[f64; N_JOINTS]) -> [f64; N_JOINTS] {
        match state.support_side() {
            Ok(support) => self.hand.torque(state.t_sim, support, tau),
            Err(_) => *tau,
        }
    }

    /// The fallback torque for `state` (the message just published), N·m, through the
    /// handover; zeros if not in charge or if the message cannot be decoded (it is our own,
    /// so it always can).
    pub fn torque(&mut self, state: &PlantState) -> [f64; N_JOINTS] {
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
