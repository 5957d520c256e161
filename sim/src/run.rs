//! The one simulation loop: every period the plant's state message goes to a [`Driver`],
//! which answers with the torque of the period (a law in-process, the controller over
//! iceoryx2 behind the fallback supervisor in the plant process, a scripted gap in an
//! experiment); the loop applies it with [`Plant::step`] and tells its [`Probe`]s (logs,
//! statistics, frames) about the period, its support switch and its fall. The in-process
//! runner, every experiment and the plant process run their periods through [`run`].

use anyhow::Result;
use common::msg::{state_flags, PlantState};
use common::N_JOINTS;

use crate::error::{Fall, SimError};
use crate::plant::{Plant, StepInfo};

/// The torque of one period, as the driver decided it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// The torque to apply, N·m, role-numbered (the plant clamps it to the joints' limits).
    pub tau: [f64; N_JOINTS],
    /// Whether the fallback computed it (the next state then carries `FALLBACK_ACTIVE`).
    pub fallback: bool,
}

impl Drive {
    /// A torque that is not the fallback's.
    pub fn law(tau: [f64; N_JOINTS]) -> Self {
        Self {
            tau,
            fallback: false,
        }
    }
}

/// What drives the robot.
pub trait Driver {
    /// The torque of period `k` for `state`, the plant's state message of that period (its
    /// flags already carry what the previous period did: `FALLBACK_ACTIVE`,
    /// `TORQUE_CLAMPED`); the driver may add its own flags and stamps before it sends the
    /// message on. `None` ends the run (a stop was requested).
    fn drive(&mut self, plant: &Plant, k: u64, state: &mut PlantState) -> Result<Option<Drive>>;
}

/// Something that watches the loop. Every method has an empty default.
pub trait Probe {
    /// Period `k` is about to be stepped from `state` with `drive`.
    fn period(&mut self, plant: &Plant, k: u64, state: &PlantState, drive: &Drive) -> Result<()> {
        let _ = (plant, k, state, drive);
        Ok(())
    }

    /// Period `k` was stepped; `plant` is in its new state.
    fn stepped(&mut self, plant: &Plant, k: u64, info: &StepInfo) -> Result<()> {
        let _ = (plant, k, info);
        Ok(())
    }

    /// The support switched in period `k` (after [`Probe::stepped`]).
    fn switched(&mut self, plant: &Plant, k: u64, info: &StepInfo) -> Result<()> {
        let _ = (plant, k, info);
        Ok(())
    }

    /// The robot fell in period `k`; the run ends.
    fn fell(&mut self, plant: &Plant, k: u64, fall: &Fall) -> Result<()> {
        let _ = (plant, k, fall);
        Ok(())
    }

    /// The simulation failed in period `k`; the run ends.
    fn failed(&mut self, plant: &Plant, k: u64, error: &SimError) -> Result<()> {
        let _ = (plant, k, error);
        Ok(())
    }
}

/// When a run ends, besides a fall, an error or the driver's stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// At most this many periods.
    pub periods: u64,
    /// After this many forward steps (support switches with a step length > 0).
    pub steps: u32,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum End {
    /// The forward steps of [`Limits::steps`] were walked.
    Steps,
    /// The periods of [`Limits::periods`] ran out.
    Periods,
    /// The robot fell.
    Fell(Fall),
    /// The simulation failed (diverged, a contact problem it could not solve).
    Failed(SimError),
    /// The driver asked to stop.
    Stopped,
}

/// Where a run's wall time went, s: the one loop's own budget.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct LoopTime {
    /// The whole run, from its first period to its end.
    pub wall_s: f64,
    /// In [`Plant::step`]: the dynamics, contact and integration.
    pub physics_s: f64,
    /// In the driver: the control law (in-process), or waiting for the controller's answer
    /// (the plant process: IPC, the controller and, in lockstep, vision).
    pub drive_s: f64,
    /// In the probes: logs, statistics, frames.
    pub probes_s: f64,
}

/// The run's end and its counts.
#[derive(Debug, Clone, PartialEq)]
pub struct Ended {
    /// Why it ended.
    pub end: End,
    /// Periods stepped.
    pub periods: u64,
    /// Forward steps walked.
    pub steps: u32,
    /// The flags the next state would have carried (`FALLBACK_ACTIVE`, `TORQUE_CLAMPED`,
    /// `DIVERGED`), for a last message.
    pub flags: u32,
    /// Where the wall time went.
    pub time: LoopTime,
}

/// Runs `plant` from period `first` under `driver` until `limits`, a fall, a failure or the
/// driver's stop, telling `probes` in order. States carry `run_id`. An error of the driver
/// or a probe ends the run with that error.
pub fn run(
    plant: &mut Plant,
    run_id: u64,
    first: u64,
    limits: Limits,
    driver: &mut dyn Driver,
    probes: &mut [&mut dyn Probe],
) -> Result<Ended> {
    let mut flags = 0;
    let mut steps = 0;
    let mut k = first;
    let start = std::time::Instant::now();
    let mut time = LoopTime::default();
    // Adds the time since `*t` to `slot` and restarts `*t`.
    let lap = |t: &mut std::time::Instant, slot: &mut f64| {
        let now = std::time::Instant::now();
        *slot += (now - *t).as_secs_f64();
        *t = now;
    };
    let end = loop {
        if k >= limits.periods {
            break End::Periods;
        }
        let mut t = std::time::Instant::now();
        let mut state = plant.state_message(run_id, k);
        state.flags |= std::mem::take(&mut flags);
        let drive = driver.drive(plant, k, &mut state)?;
        lap(&mut t, &mut time.drive_s);
        let Some(drive) = drive else {
            break End::Stopped;
        };
        for p in probes.iter_mut() {
            p.period(plant, k, &state, &drive)?;
        }
        lap(&mut t, &mut time.probes_s);
        if drive.fallback {
            flags |= state_flags::FALLBACK_ACTIVE;
        }
        let stepped = plant.step(&drive.tau);
        lap(&mut t, &mut time.physics_s);
        let info = match stepped {
            Ok(i) => i,
            Err(e) => {
                for p in probes.iter_mut() {
                    p.failed(plant, k, &e)?;
                }
                flags |= state_flags::DIVERGED;
                break End::Failed(e);
            }
        };
        if info.clamped > 0 {
            flags |= state_flags::TORQUE_CLAMPED;
        }
        for p in probes.iter_mut() {
            p.stepped(plant, k, &info)?;
        }
        steps += u32::from(info.forward_step());
        if info.switched {
            for p in probes.iter_mut() {
                p.switched(plant, k, &info)?;
            }
        }
        lap(&mut t, &mut time.probes_s);
        k += 1;
        if let Some(f) = plant.state.fall.clone() {
            for p in probes.iter_mut() {
                p.fell(plant, k - 1, &f)?;
            }
            break End::Fell(f);
        }
        if steps >= limits.steps {
            break End::Steps;
        }
    };
    time.wall_s = start.elapsed().as_secs_f64();
    Ok(Ended {
        end,
        periods: k,
        steps,
        flags,
        time,
    })
}

/// The counts every run reports: support switches, their step lengths and times, forward
/// steps, clamped torques. A [`Probe`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tally {
    /// Support switches.
    pub switches: u32,
    /// Forward steps (switches with a step length > 0).
    pub steps: u32,
    /// The step length of every switch, m.
    pub step_lengths: Vec<f64>,
    /// The time of every switch, s.
    pub switch_times: Vec<f64>,
    /// Torque entries clamped to their joint's limit, summed over periods.
    pub clamped: u64,
}

impl Probe for Tally {
    fn stepped(&mut self, _: &Plant, _: u64, info: &StepInfo) -> Result<()> {
        self.clamped += u64::from(info.clamped);
        Ok(())
    }

    fn switched(&mut self, plant: &Plant, _: u64, info: &StepInfo) -> Result<()> {
        self.switches += 1;
        self.step_lengths.push(info.step_length);
        self.switch_times.push(plant.state.t);
        self.steps += u32::from(info.forward_step());
        Ok(())
    }
}

/// A probe whose time is measured: its calls' wall time summed in `seconds`.
pub struct Timed<P> {
    /// The probe.
    pub inner: P,
    /// Wall time spent in its calls so far, s.
    pub seconds: f64,
}

impl<P: Probe> Timed<P> {
    /// `inner`, timed.
    pub fn new(inner: P) -> Self {
        Self {
            inner,
            seconds: 0.0,
        }
    }

    fn timed(&mut self, f: impl FnOnce(&mut P) -> Result<()>) -> Result<()> {
        let t = std::time::Instant::now();
        let r = f(&mut self.inner);
        self.seconds += t.elapsed().as_secs_f64();
        r
    }
}

impl<P: Probe> Probe for Timed<P> {
    fn period(&mut self, plant: &Plant, k: u64, state: &PlantState, drive: &Drive) -> Result<()> {
        self.timed(|p| p.period(plant, k, state, drive))
    }
    fn stepped(&mut self, plant: &Plant, k: u64, info: &StepInfo) -> Result<()> {
        self.timed(|p| p.stepped(plant, k, info))
    }
    fn switched(&mut self, plant: &Plant, k: u64, info: &StepInfo) -> Result<()> {
        self.timed(|p| p.switched(plant, k, info))
    }
    fn fell(&mut self, plant: &Plant, k: u64, fall: &Fall) -> Result<()> {
        self.timed(|p| p.fell(plant, k, fall))
    }
    fn failed(&mut self, plant: &Plant, k: u64, error: &SimError) -> Result<()> {
        self.timed(|p| p.failed(plant, k, error))
    }
}

/// A closure as a driver.
pub struct DriveFn<F>(pub F);

impl<F> Driver for DriveFn<F>
where
    F: FnMut(&Plant, u64, &mut PlantState) -> Result<Option<Drive>>,
{
    fn drive(&mut self, plant: &Plant, k: u64, state: &mut PlantState) -> Result<Option<Drive>> {
        (self.0)(plant, k, state)
    }
}
