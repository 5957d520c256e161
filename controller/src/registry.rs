//! The control laws by name: what `[controller] law = "…"` and `controller run --law` pick
//! from, in the controller process and in-process alike. Each entry builds a law from its own
//! section of [`ControllerConfig`]; the controller host ([`crate::node::serve`]) and the
//! in-process runner make a fresh one for every run and after every fallback.

use anyhow::{bail, Result};
use common::Scene;
use laws::posture::PostureHold;
use laws::{Balance, ControlLaw, Vla};
use model::Humanoid;

use crate::config::ControllerConfig;

/// Makes a fresh law.
pub type MakeLaw = Box<dyn Fn() -> Result<Box<dyn ControlLaw>>>;

/// A law built from its config, with what the host needs to know of it.
pub struct Built {
    /// Makes a fresh instance.
    pub make: MakeLaw,
    /// Hand the joints to the balance law when the newest valid ψ is older than this, s of
    /// simulated time (0: never; the host makes it at least one control period): the host's
    /// default for `--stand-after`.
    pub stand_after: f64,
    /// How old a ψ still counts as fresh for the host's standby, s.
    pub psi_max_age: f64,
}

/// A law in the registry.
pub struct Law {
    /// Its name, as in `[controller] law` and `[controller.<name>]`.
    pub name: &'static str,
    /// What it does, in a line.
    pub about: &'static str,
    /// Builds it from `[controller]`, on the robot `humanoid` in the world `scene`.
    pub build: fn(&ControllerConfig, &Humanoid, &Scene) -> Result<Built>,
}

/// Every law the controller process knows.
pub const LAWS: &[Law] = &[
    Law {
        name: "vla",
        about: "the paper's Visual Lifting Approach with our gait terms ([controller.vla])",
        build: |c, h, scene| {
            let cfg = c.vla.clone();
            let (h, scene) = (h.clone(), scene.clone());
            Vla::new(h.clone(), cfg.clone(), &scene)?;
            Ok(Built {
                stand_after: cfg.psi_max_age,
                psi_max_age: cfg.psi_max_age,
                make: Box::new(move || Ok(Box::new(Vla::new(h.clone(), cfg.clone(), &scene)?))),
            })
        },
    },
    Law {
        name: "stand",
        about: "stand: the balance law lands a free foot, settles and stands ([controller.stand])",
        build: |c, h, _| {
            let (cfg, h) = (c.stand.clone(), h.clone());
            Balance::new(h.clone(), cfg.clone())?;
            Ok(Built {
                stand_after: 0.0,
                psi_max_age: c.vla.psi_max_age,
                make: Box::new(move || Ok(Box::new(Balance::new(h.clone(), cfg.clone())?))),
            })
        },
    },
    Law {
        name: "posture",
        about: "hold the first observed posture with a PD (falls within seconds: no balance; \
                for comparison) ([controller.posture])",
        build: |c, _, _| {
            let gain = c.posture.gain;
            Ok(Built {
                stand_after: 0.0,
                psi_max_age: c.vla.psi_max_age,
                make: Box::new(move || Ok(Box::new(PostureHold::with_gain(gain)))),
            })
        },
    },
];

/// The law named `name`, or an error that lists the names.
pub fn find(name: &str) -> Result<&'static Law> {
    match LAWS.iter().find(|l| l.name == name) {
        Some(l) => Ok(l),
        None => bail!("no control law named `{name}` (laws: {})", names()),
    }
}

/// The laws' names, comma-separated.
pub fn names() -> String {
    LAWS.iter().map(|l| l.name).collect::<Vec<_>>().join(", ")
}

/// The law `[controller] law` names, built from its section.
pub fn build(cfg: &ControllerConfig, humanoid: &Humanoid, scene: &Scene) -> Result<Built> {
    (find(&cfg.law)?.build)(cfg, humanoid, scene)
}
