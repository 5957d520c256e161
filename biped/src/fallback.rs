//! A controller gap in-process: the walk (`laws::Vla`) goes silent at `start`, the plant's own
//! fallback supervisor ([`sim::Supervisor`], the balance law of `[plant.fallback]`) holds the
//! robot for `length` seconds of simulated time, then the walk answers again — a fresh `Vla`
//! for every state the fallback drove the period before, as the controller host makes one —
//! and walks on once the supervisor hands it the robot. Torques are handed over by the
//! supervisor's ramps, as in the plant process; the largest torque step per period at each
//! handover is measured. The table of `biped fallback-table` and the fallback tests run this,
//! through the one simulation loop ([`sim::run`]).
//!
//! Every law sees only its observation ([`crate::observe`]: the plant's state message, and
//! for the walk ψ from the true head pose); the balance law gets no ψ.

use std::cell::{Cell, RefCell};

use anyhow::{Context, Result};
use common::msg::{state_flags, PlantState};
use common::{ContactPhase, Side, N_JOINTS};
use laws::{ControlLaw, Handover, Observation, Vla};
use model::Humanoid;
use sim::{Answer, Drive, DriveFn, Limits, Plant, Probe, StepInfo, Supervisor};

use crate::config::RunConfig;

/// One gap.
#[derive(Debug, Clone, PartialEq)]
pub struct Gap {
    /// When the walking controller goes silent, s of simulated time.
    pub start: f64,
    /// How long the fallback runs, s.
    pub length: f64,
    /// Simulated time the silent controller's last torque stays in force before the fallback
    /// takes over, s: 0 in lockstep (the plant waits for the answer, simulated time stands
    /// still), about `plant.fallback_after` in real time.
    pub hold: f64,
    /// Handover ramp when the fallback takes over, s.
    pub ramp: f64,
    /// Handover ramp when the new controller takes over, s.
    pub ramp_out: f64,
    /// The walk after the gap stops after this many forward steps.
    pub steps_after: u32,
    /// ... or after this much simulated time, s.
    pub max_after: f64,
    /// How long after each handover the largest torque step is taken, s (`None`: the ramp +
    /// 50 ms).
    pub window: Option<f64>,
}

impl Gap {
    /// A gap starting at `start` lasting `length`, in lockstep (no hold), with a 0.1 s ramp,
    /// then 20 steps within 30 s.
    pub fn new(start: f64, length: f64) -> Self {
        Self {
            start,
            length,
            hold: 0.0,
            ramp: 0.1,
            ramp_out: 0.1,
            steps_after: 20,
            max_after: 30.0,
            window: None,
        }
    }
}

/// Which law drove the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// The walk before the gap.
    Before,
    /// The gap: the silent controller's torque held, then the fallback.
    Fallback,
    /// The new controller after the gap.
    After,
}

impl Part {
    /// Lower-case name for tables.
    pub fn name(self) -> &'static str {
        match self {
            Part::Before => "before",
            Part::Fallback => "fallback",
            Part::After => "after",
        }
    }
}

/// What a gap did.
#[derive(Debug, Clone, PartialEq)]
pub struct GapOutcome {
    /// The fall (time s, which part, how), if any.
    pub fall: Option<(f64, Part, String)>,
    /// A simulation error that stopped the run, if any.
    pub error: Option<String>,
    /// At the gap's start: which foot supported, the free foot's phase and the time since the
    /// last switch (s).
    pub at_start: (Side, ContactPhase, f64),
    /// Forward steps walked before the gap.
    pub steps_before: u32,
    /// Support switches during the fallback (steps it took to land and settle).
    pub switches_during: u32,
    /// Forward steps walked by the new controller.
    pub steps_after: u32,
    /// Time from the new controller's start to its first support switch, s.
    pub first_switch_after: Option<f64>,
    /// Simulated time at the end, s.
    pub end: f64,
    /// Largest torque change from one period to the next, per joint (N·m), over the walk
    /// before the gap (for comparison), and over the ramp (+ 50 ms) after each handover.
    pub step_walk: [f64; N_JOINTS],
    /// See `step_walk`: the fallback taking over.
    pub step_in: [f64; N_JOINTS],
    /// See `step_walk`: the new controller taking over.
    pub step_out: [f64; N_JOINTS],
    /// Whether a support switch fell inside the window of `step_in`, and of `step_out` (the
    /// walk's own torque jumps at a switch then count too).
    pub switch_in_window: [bool; 2],
    /// Centre-of-mass speed (m/s, the balance law's estimate) when the fallback ended.
    pub com_speed_at_end: f64,
}

/// Largest entry.
pub fn max_of(v: &[f64; N_JOINTS]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}

/// The walk's configuration `cfg` at `d`, a gap, and a run through it; the fallback's gains
/// are `cfg.plant.fallback`.
pub fn run_gap(cfg: &RunConfig, d: f64, gap: &Gap) -> Result<GapOutcome> {
    run_gap_probed(cfg, d, gap, &mut NoProbe)
}

struct NoProbe;
impl Probe for NoProbe {}

/// [`run_gap`] with one more probe on its loop (what a test or a study records of it).
pub fn run_gap_probed(
    cfg: &RunConfig,
    d: f64,
    gap: &Gap,
    extra: &mut dyn Probe,
) -> Result<GapOutcome> {
    let mut cfg = cfg.clone();
    cfg.controller.vla.d = d;
    cfg.validate()?;
    let humanoid = Humanoid::default_model().context("model")?;
    let mut plant = Plant::new(humanoid.clone(), cfg.plant.clone()).context("plant")?;
    let walk = || Vla::new(humanoid.clone(), cfg.controller.vla.clone(), &cfg.scene);
    let mut before = walk().context("controller")?;
    let mut after: Option<Vla> = None;
    let mut sup = Supervisor::new(
        humanoid.clone(),
        cfg.plant.fallback.clone(),
        gap.ramp,
        cfg.plant.settle_limit,
    )?;
    Handover::new(gap.ramp_out)?; // checked before the run
    let dt = plant.config().dt;
    let periods = |t: f64| (t / dt).round() as u64;
    let (k_silent, k_fallback) = (periods(gap.start), periods(gap.start + gap.hold));
    // When the walk answers again; it takes over once the supervisor hands it the robot.
    let k_back = periods(gap.start + gap.hold + gap.length);
    let out = RefCell::new(GapOutcome {
        fall: None,
        error: None,
        at_start: (Side::Right, ContactPhase::Flat, 0.0),
        steps_before: 0,
        switches_during: 0,
        steps_after: 0,
        first_switch_after: None,
        end: 0.0,
        step_walk: [0.0; N_JOINTS],
        step_in: [0.0; N_JOINTS],
        step_out: [0.0; N_JOINTS],
        switch_in_window: [false; 2],
        com_speed_at_end: 0.0,
    });
    let windows = [
        periods(gap.window.unwrap_or(gap.ramp + 0.05)),
        periods(gap.window.unwrap_or(gap.ramp_out + 0.05)),
    ];
    let part = Cell::new(Part::Before);
    // The period the new walk took over at.
    let k_after: Cell<Option<u64>> = Cell::new(None);
    let mut prev: Option<([f64; N_JOINTS], Side)> = None;
    let mut held = [0.0; N_JOINTS];
    let mut driver = DriveFn(|plant: &Plant, k: u64, state: &mut PlantState| {
        let mut o = out.borrow_mut();
        if part.get() == Part::After && o.steps_after >= gap.steps_after {
            return Ok(None);
        }
        let obs = crate::observe(plant, &cfg.scene, k);
        if k == k_silent {
            o.at_start = (obs.support, obs.free_foot, obs.t - obs.t_switch);
        }
        let answer = if k < k_silent {
            held = before.torque(&obs);
            Answer::Torque(held)
        } else if k < k_fallback {
            // The silent controller's last torque, still in force (real time only).
            Answer::Torque(held)
        } else if k < k_back {
            Answer::Silent
        } else {
            if after.is_none() {
                sup.set_ramp(gap.ramp_out)?;
            }
            if after.is_none() || state.flags & state_flags::FALLBACK_ACTIVE != 0 {
                after = Some(walk()?);
            }
            let law = after.as_mut().context("the new walk")?;
            Answer::Torque(law.torque(&obs))
        };
        let speed = sup.law().map_or(0.0, |b| {
            b.state.com_velocity[0].hypot(b.state.com_velocity[1])
        });
        let d = sup.decide(answer, state);
        if k >= k_back && !d.fallback && k_after.get().is_none() {
            k_after.set(Some(k));
            o.com_speed_at_end = speed;
        }
        part.set(if k < k_silent {
            Part::Before
        } else if k_after.get().is_some() {
            Part::After
        } else {
            Part::Fallback
        });
        let (applied, _) = plant.clamp_torque(&d.tau);
        let in_window = [
            k >= k_fallback && k < k_fallback + windows[0],
            k_after.get().is_some_and(|a| k >= a && k < a + windows[1]),
        ];
        if let Some((mut p, side)) = prev {
            if side != obs.support {
                common::joints::swap_leg_roles(&mut p);
                for (w, inside) in o.switch_in_window.iter_mut().zip(in_window) {
                    *w |= inside;
                }
            }
            let slot = if k < k_silent {
                (k > 0).then_some(&mut o.step_walk)
            } else if in_window[0] {
                Some(&mut o.step_in)
            } else if in_window[1] {
                Some(&mut o.step_out)
            } else {
                None
            };
            if let Some(s) = slot {
                for j in 0..N_JOINTS {
                    s[j] = s[j].max((applied[j] - p[j]).abs());
                }
            }
        }
        prev = Some((applied, obs.support));
        Ok(Some(Drive {
            tau: d.tau,
            fallback: d.fallback,
        }))
    });
    let mut watch = GapWatch {
        out: &out,
        part: &part,
        k_after: &k_after,
        dt,
    };
    let limits = Limits {
        periods: k_back + periods(gap.max_after),
        steps: u32::MAX,
    };
    let ended = sim::run(
        &mut plant,
        0,
        0,
        limits,
        &mut driver,
        &mut [&mut watch, extra],
    )?;
    let mut o = out.borrow().clone();
    match ended.end {
        sim::End::Fell(f) => o.fall = Some((plant.state.t, part.get(), f.to_string())),
        sim::End::Failed(e) => o.error = Some(e.to_string()),
        _ => {}
    }
    o.end = plant.state.t;
    Ok(o)
}

/// The gap's counts per part.
struct GapWatch<'a> {
    out: &'a RefCell<GapOutcome>,
    part: &'a Cell<Part>,
    /// The period the new walk took over at, once it has.
    k_after: &'a Cell<Option<u64>>,
    dt: f64,
}

impl Probe for GapWatch<'_> {
    fn switched(&mut self, plant: &Plant, _: u64, info: &StepInfo) -> Result<()> {
        let mut o = self.out.borrow_mut();
        match self.part.get() {
            Part::Before if info.forward_step() => o.steps_before += 1,
            Part::Fallback => o.switches_during += 1,
            Part::After if info.forward_step() => o.steps_after += 1,
            _ => {}
        }
        if let (Part::After, None, Some(k)) =
            (self.part.get(), o.first_switch_after, self.k_after.get())
        {
            o.first_switch_after = Some(plant.state.t - (k as f64) * self.dt);
        }
        Ok(())
    }
}

/// A loss of ψ in-process: the walk runs in the controller process's standby
/// ([`controller::standby::Standby`], the balance law while ψ is lost, then a fresh walk),
/// ψ from the true head pose; from `start` for `length` s of simulated time no new ψ comes
/// (the vision process is gone: the controller keeps the last ψ message it received).
#[derive(Debug, Clone, PartialEq)]
pub struct PsiLoss {
    /// When ψ stops, s of simulated time.
    pub start: f64,
    /// How long it stays away, s.
    pub length: f64,
    /// `controller run --stand-after`, s.
    pub stand_after: f64,
    /// `controller run --walk-after`, s.
    pub walk_after: f64,
    /// The run stops this many forward steps after ψ is back ...
    pub steps_after: u32,
    /// ... or this much simulated time after, s.
    pub max_after: f64,
}

impl PsiLoss {
    /// ψ lost at `start` for `length` s, the controller's defaults (`--stand-after` the walk's
    /// `psi_max_age`, `--walk-after 0.5`), then 20 steps within 30 s.
    pub fn new(cfg: &RunConfig, start: f64, length: f64) -> Self {
        Self {
            start,
            length,
            stand_after: controller::standby::default_stand_after(
                cfg.controller.vla.psi_max_age,
                cfg.plant.dt,
            ),
            walk_after: controller::standby::WALK_AFTER,
            steps_after: 20,
            max_after: 30.0,
        }
    }
}

/// What a loss of ψ did.
#[derive(Debug, Clone, PartialEq)]
pub struct PsiLossOutcome {
    /// When and how the robot fell, if it did.
    pub fall: Option<(f64, String)>,
    /// Times the balance law took over.
    pub stood: u64,
    /// Forward steps after ψ came back.
    pub steps_after: u32,
    /// Simulated time at the end, s.
    pub end: f64,
}

/// The walk `cfg` at `d` through `loss`.
pub fn run_psi_loss(cfg: &RunConfig, d: f64, loss: &PsiLoss) -> Result<PsiLossOutcome> {
    let mut cfg = cfg.clone();
    cfg.controller.vla.d = d;
    cfg.validate()?;
    let humanoid = Humanoid::default_model().context("model")?;
    let mut plant = Plant::new(humanoid.clone(), cfg.plant.clone()).context("plant")?;
    let make = || -> Result<Box<dyn ControlLaw>> {
        Ok(Box::new(Vla::new(
            humanoid.clone(),
            cfg.controller.vla.clone(),
            &cfg.scene,
        )?))
    };
    let mut host = controller::host::Host::new(
        make,
        &humanoid,
        loss.stand_after,
        loss.walk_after,
        cfg.controller.vla.psi_max_age,
    )?;
    let dt = plant.config().dt;
    let periods = |t: f64| (t / dt).round() as u64;
    let (k_lost, k_back) = (periods(loss.start), periods(loss.start + loss.length));
    let k_end = k_back + periods(loss.max_after);
    let mut last = None;
    let steps_after = Cell::new(0);
    let mut driver = DriveFn(|plant: &Plant, k: u64, _: &mut PlantState| {
        if steps_after.get() >= loss.steps_after {
            return Ok(None);
        }
        let mut obs = crate::observe(plant, &cfg.scene, k);
        if (k_lost..k_back).contains(&k) {
            if let Some((psi, captured)) = last {
                (obs.psi, obs.psi_captured) = (psi, captured);
            }
        } else {
            last = Some((obs.psi, obs.psi_captured));
        }
        Ok(Some(Drive::law(host.torque_for(&obs)?)))
    });
    let mut count = StepsFrom {
        from: k_back,
        steps: &steps_after,
    };
    let limits = Limits {
        periods: k_end,
        steps: u32::MAX,
    };
    let ended = sim::run(&mut plant, 0, 0, limits, &mut driver, &mut [&mut count])?;
    let fall = match ended.end {
        sim::End::Fell(f) => Some((plant.state.t, f.to_string())),
        sim::End::Failed(e) => return Err(e.into()),
        _ => None,
    };
    Ok(PsiLossOutcome {
        fall,
        stood: host.standby_counts().0,
        steps_after: steps_after.get(),
        end: plant.state.t,
    })
}

/// Counts the forward steps of the periods from `from` on.
struct StepsFrom<'a> {
    from: u64,
    steps: &'a Cell<u32>,
}

impl Probe for StepsFrom<'_> {
    fn switched(&mut self, _: &Plant, k: u64, info: &StepInfo) -> Result<()> {
        if k >= self.from && info.forward_step() {
            self.steps.set(self.steps.get() + 1);
        }
        Ok(())
    }
}

/// What the fallback sees: the observation without ψ (it must not depend on vision).
pub fn blind(obs: &Observation) -> Observation {
    Observation {
        psi: None,
        psi_captured: f64::NAN,
        ..*obs
    }
}

/// An instant of the walk to start a gap at, with where it falls in the gait.
#[derive(Debug, Clone, PartialEq)]
pub struct Instant {
    /// Simulated time, s.
    pub t: f64,
    /// The support foot, the free foot's phase and the time since the last switch, e.g.
    /// `right, free swing, 0.21 s`.
    pub label: String,
    /// The fraction of the step (time since the last switch over the step's duration).
    pub fraction: f64,
}

/// Instants of the walk `cfg` at `d` from support switch `first` on, over `steps` steps: every
/// `every` seconds, and the named ones of each step — double support just after the switch,
/// toe-off (the free foot on its toe), the free foot's lift-off, mid-swing, and 5 ms before
/// touchdown. Both lists are in time order.
pub fn gait_instants(
    cfg: &RunConfig,
    d: f64,
    first: u32,
    steps: u32,
    every: f64,
) -> Result<(Vec<Instant>, Vec<Instant>)> {
    let mut cfg = cfg.clone();
    cfg.controller.vla.d = d;
    cfg.validate()?;
    let humanoid = Humanoid::default_model().context("model")?;
    let mut plant = Plant::new(humanoid.clone(), cfg.plant.clone()).context("plant")?;
    let mut law = Vla::new(humanoid, cfg.controller.vla.clone(), &cfg.scene)?;
    // (t, support, free phase) of every period of the steps asked for, and the switch times.
    let mut rows: Vec<(f64, Side, ContactPhase)> = Vec::new();
    let last = first + steps;
    let mut driver = DriveFn(|plant: &Plant, k: u64, _: &mut PlantState| {
        if plant.state.switches >= last {
            return Ok(None);
        }
        let obs = crate::observe(plant, &cfg.scene, k);
        if plant.state.switches >= first {
            rows.push((obs.t, obs.support, obs.free_foot));
        }
        Ok(Some(Drive::law(law.torque(&obs))))
    });
    let mut tally = sim::Tally::default();
    let limits = Limits {
        periods: (cfg.run.max_time / plant.config().dt).ceil() as u64 + 1,
        steps: u32::MAX,
    };
    let ended = sim::run(&mut plant, 0, 0, limits, &mut driver, &mut [&mut tally])?;
    if ended.end != sim::End::Stopped {
        anyhow::bail!(
            "the walk did not reach switch {last} (D = {d}): {:?}",
            ended.end
        );
    }
    let switches = tally.switch_times;
    let step_of = |t: f64| {
        let i = switches.partition_point(|s| *s <= t);
        (
            switches[i - 1],
            switches.get(i).copied().unwrap_or(f64::INFINITY),
        )
    };
    let instant = |t: f64, support: Side, phase: ContactPhase| {
        let (t0, t1) = step_of(t);
        Instant {
            t,
            label: format!("{}, free {}, {:.2} s", support.name(), phase.name(), t - t0),
            fraction: (t - t0) / (t1 - t0),
        }
    };
    let t_first = rows.first().map_or(0.0, |r| r.0);
    let mut periodic = Vec::new();
    let mut next = t_first;
    let mut named = Vec::new();
    for (i, &(t, support, phase)) in rows.iter().enumerate() {
        if t + 1e-9 >= next {
            periodic.push(instant(t, support, phase));
            next += every;
        }
        let prev = i.checked_sub(1).map(|j| rows[j]);
        let (t0, t1) = step_of(t);
        let after_switch = prev.is_none_or(|p| p.1 != support);
        if after_switch {
            named.push(instant(t, support, phase)); // double support, just after the switch
        }
        if phase == ContactPhase::Toe && prev.is_some_and(|p| p.2 != ContactPhase::Toe) {
            named.push(instant(t, support, phase)); // toe-off
        }
        if phase == ContactPhase::Swing && prev.is_some_and(|p| p.2.touching()) {
            named.push(instant(t, support, phase)); // lift-off
        }
        let mid = 0.5 * (t0 + t1);
        if t <= mid && mid < t + 1e-3 {
            named.push(instant(t, support, phase)); // mid-step
        }
        if t1.is_finite() && t <= t1 - 0.005 && t1 - 0.005 < t + 1e-3 {
            named.push(instant(t, support, phase)); // just before touchdown
        }
    }
    named.sort_by(|a, b| a.t.total_cmp(&b.t));
    named.dedup_by(|a, b| (a.t - b.t).abs() < 1e-9);
    Ok((periodic, named))
}

/// How a law did standing from t = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct StandOutcome {
    /// When and how it fell, if it did.
    pub fall: Option<(f64, String)>,
    /// When the support foot first rolled onto its toe or heel (tilted by more than 0.01 rad),
    /// s.
    pub rolled: Option<(f64, ContactPhase)>,
    /// The centre of mass ahead of the support ankle then (m; the true state, for evaluation).
    pub com_ahead_at_roll: f64,
    /// Support switches (steps taken).
    pub switches: u32,
}

/// Stand from the configured initial state with `law` (given the observation without ψ) for
/// `seconds` of simulated time.
pub fn stand_from_start(
    cfg: &RunConfig,
    law: &mut dyn ControlLaw,
    seconds: f64,
) -> Result<StandOutcome> {
    let humanoid = Humanoid::default_model().context("model")?;
    let mut plant = Plant::new(humanoid, cfg.plant.clone()).context("plant")?;
    let mut out = StandOutcome {
        fall: None,
        rolled: None,
        com_ahead_at_roll: 0.0,
        switches: 0,
    };
    let mut driver = DriveFn(|plant: &Plant, k: u64, _: &mut PlantState| {
        let obs = blind(&crate::observe(plant, &cfg.scene, k));
        Ok(Some(Drive::law(law.torque(&obs))))
    });
    let limits = Limits {
        periods: (seconds / cfg.plant.dt).round() as u64,
        steps: u32::MAX,
    };
    let mut watch = Rolled(&mut out);
    let ended = sim::run(&mut plant, 0, 0, limits, &mut driver, &mut [&mut watch])?;
    match ended.end {
        sim::End::Fell(f) => out.fall = Some((plant.state.t, f.to_string())),
        sim::End::Failed(e) => return Err(e.into()),
        _ => {}
    }
    Ok(out)
}

/// When the support foot first rolls onto its edge, and the switches.
struct Rolled<'a>(&'a mut StandOutcome);

impl Probe for Rolled<'_> {
    fn stepped(&mut self, plant: &Plant, _: u64, info: &StepInfo) -> Result<()> {
        let out = &mut *self.0;
        out.switches += u32::from(info.switched);
        let phase = plant.state.support_contact().phase;
        if out.rolled.is_none()
            && plant.state.joints()[0].abs() > 0.01
            && matches!(phase, ContactPhase::Toe | ContactPhase::Heel)
        {
            out.rolled = Some((plant.state.t, phase));
            let links = plant.link_states();
            let m: f64 = plant.humanoid().fixed(Side::Right).total_mass();
            let c = links
                .iter()
                .zip(&plant.humanoid().floating(plant.state.support).links[2..]);
            let com = c.map(|((_, p, _), l)| l.mass * p.x).sum::<f64>() / m;
            out.com_ahead_at_roll = com
                - plant.data().world_pos[model::links::BASE_LINKS + model::links::SUPPORT_SHANK].x;
        }
        Ok(())
    }
}
