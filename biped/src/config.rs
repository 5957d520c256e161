//! The one run configuration shared by the plant, the controller and the vision process: a
//! TOML file with `[plant]`, `[controller]`, `[scene]` and `[run]` sections. Unknown keys are
//! errors; every value is validated before anything runs.

use std::path::Path;

use anyhow::{Context, Result};
use common::Scene;
use controller::VlaConfig;
use plant::PlantConfig;
use serde::{Deserialize, Serialize};

/// Built-in configurations, by name.
pub const PRESETS: &[(&str, &str)] = &[
    ("paper", include_str!("../../configs/paper.toml")),
    ("walk", include_str!("../../configs/walk.toml")),
];

/// The `[run]` section: how long and what to record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunSection {
    /// Stop after this many forward steps.
    pub steps: u32,
    /// Stop after this much simulated time, s.
    pub max_time: f64,
    /// Write a CSV row every this many control periods.
    pub log_every: u32,
    /// Frames per second of the stick-figure animation.
    pub frame_rate: f64,
    /// The steady phase for δq, δq̇ starts after this many support switches (the paper: 11).
    pub steady_after_switches: u32,
}

impl Default for RunSection {
    fn default() -> Self {
        Self {
            steps: 100,
            max_time: 120.0,
            log_every: 1,
            frame_rate: 30.0,
            steady_after_switches: 11,
        }
    }
}

/// The whole configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// A name for reports.
    pub name: String,
    /// `[plant]`.
    pub plant: PlantConfig,
    /// `[controller]`.
    pub controller: VlaConfig,
    /// `[scene]`.
    pub scene: Scene,
    /// `[run]`.
    pub run: RunSection,
}

impl RunConfig {
    /// Parse TOML text and validate it. `origin` names the source in messages.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self> {
        let cfg: RunConfig = toml::from_str(text).with_context(|| format!("config {origin}"))?;
        cfg.validate().with_context(|| format!("config {origin}"))?;
        Ok(cfg)
    }

    /// A preset name (`paper`) or a path to a TOML file.
    pub fn load(name_or_path: &str) -> Result<Self> {
        if let Some((_, text)) = PRESETS.iter().find(|(n, _)| *n == name_or_path) {
            return Self::from_toml(text, &format!("preset `{name_or_path}`"));
        }
        let path = Path::new(name_or_path);
        let text = std::fs::read_to_string(path).with_context(|| {
            let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
            format!(
                "`{name_or_path}` is neither a preset ({}) nor a readable file",
                names.join(", ")
            )
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// Check every section.
    pub fn validate(&self) -> Result<()> {
        self.plant.validate()?;
        self.controller.validate()?;
        let r = &self.run;
        if !(r.max_time.is_finite() && r.max_time > 0.0) {
            anyhow::bail!(
                "run config: `run.max_time` = {}: must be a finite time > 0 s",
                r.max_time
            );
        }
        if r.log_every == 0 {
            anyhow::bail!("run config: `run.log_every` = 0: must be at least 1");
        }
        if !(r.frame_rate.is_finite() && r.frame_rate > 0.0) {
            anyhow::bail!(
                "run config: `run.frame_rate` = {}: must be > 0",
                r.frame_rate
            );
        }
        for (i, v) in self.scene.target_position.iter().enumerate() {
            if !v.is_finite() {
                anyhow::bail!("run config: `scene.target_position[{i}]` = {v}: must be finite");
            }
        }
        Ok(())
    }
}
