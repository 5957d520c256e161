//! `[controller]`: which control law the controller runs, and each law's own section
//! `[controller.<law>]`, read strictly (an unknown key names itself). A law of your own served
//! with [`crate::node::main`] reads its section `[controller.<its name>]` with
//! [`ControllerConfig::params`].

use std::collections::BTreeMap;

use anyhow::{bail, Context, Result};
use laws::{BalanceConfig, VlaConfig};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// The posture hold's parameters (`[controller.posture]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PostureConfig {
    /// Scale of [`laws::posture::posture_hold`]'s PD gains (1: as printed there).
    pub gain: f64,
}

impl Default for PostureConfig {
    fn default() -> Self {
        Self { gain: 1.0 }
    }
}

/// `[controller]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ControllerConfig {
    /// The law the controller runs, by name: one of [`crate::registry::LAWS`] (`vla`, `stand`,
    /// `posture`), or the name a law of your own is served under. `controller run --law`
    /// overrides it.
    pub law: String,
    /// `[controller.vla]`: the paper's Visual Lifting Approach with our gait terms.
    pub vla: VlaConfig,
    /// `[controller.stand]`: the balance law that lands a free foot, settles and stands.
    pub stand: BalanceConfig,
    /// `[controller.posture]`: the posture hold.
    pub posture: PostureConfig,
    /// The sections of laws of your own, `[controller.<name>]`, as written; each law reads its
    /// own with [`ControllerConfig::params`].
    #[serde(flatten)]
    pub others: BTreeMap<String, toml::Value>,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            law: "vla".into(),
            vla: VlaConfig::default(),
            stand: BalanceConfig::default(),
            posture: PostureConfig::default(),
            others: BTreeMap::new(),
        }
    }
}

impl ControllerConfig {
    /// `[controller]` from the file's raw section: the built-in laws' sections typed, the
    /// others kept as tables. A key of `[controller]` that is neither `law` nor a law's
    /// section is an error naming it.
    pub fn from_table(table: &toml::Table) -> Result<Self> {
        let cfg: Self = toml::Value::Table(table.clone())
            .try_into()
            .map_err(|e| anyhow::anyhow!("[controller]: {}", e.message()))?;
        for (k, v) in &cfg.others {
            if !v.is_table() {
                bail!(
                    "[controller]: unknown key `controller.{k}` (keys: `law` and a section \
                     `[controller.<law>]` per law, e.g. `[controller.vla]`)"
                );
            }
        }
        Ok(cfg)
    }

    /// The section `[controller.<name>]` of a law of your own, read strictly into `P` (its
    /// defaults fill missing keys; no section: all defaults).
    pub fn params<P: DeserializeOwned + Default>(&self, name: &str) -> Result<P> {
        match self.others.get(name) {
            None => Ok(P::default()),
            Some(v) => v
                .clone()
                .try_into()
                .with_context(|| format!("[controller.{name}]")),
        }
    }

    /// Check every built-in law's values, and that the law is known (`served`: the name of
    /// a law of your own that this process serves, if any).
    pub fn validate(&self, served: Option<&str>) -> Result<()> {
        self.vla.validate()?;
        self.stand.validate()?;
        if !(self.posture.gain.is_finite() && self.posture.gain >= 0.0) {
            bail!(
                "`controller.posture.gain` = {}: must be finite and >= 0",
                self.posture.gain
            );
        }
        if served.is_none() {
            crate::registry::find(&self.law)?;
        }
        for name in self.others.keys() {
            if Some(name.as_str()) != served && crate::registry::find(name).is_err() {
                bail!(
                    "[controller.{name}]: no law named `{name}` (laws: {})",
                    crate::registry::names()
                );
            }
        }
        Ok(())
    }
}
