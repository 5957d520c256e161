//! The run configuration with every section typed, for the in-process runner and the
//! launcher (which checks all sections before it starts a process). The file format and the
//! presets are [`common::config`]'s.

use anyhow::{Context, Result};
use common::config::{ConfigFile, RunSection};
use common::Scene;
use controller::VlaConfig;
use plant::PlantConfig;
use serde::{Deserialize, Serialize};
use vision::VisionConfig;

/// The whole configuration, typed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// A name for reports.
    pub name: String,
    /// `[plant]`.
    pub plant: PlantConfig,
    /// `[controller]`.
    pub controller: VlaConfig,
    /// `[vision]`.
    pub vision: VisionConfig,
    /// `[scene]`.
    pub scene: Scene,
    /// `[run]`.
    pub run: RunSection,
}

impl RunConfig {
    /// Type every section of a parsed file and validate it.
    pub fn from_file(f: &ConfigFile) -> Result<Self> {
        let cfg = RunConfig {
            name: f.name.clone(),
            plant: f.section("plant")?,
            controller: f.section("controller")?,
            vision: f.section("vision")?,
            scene: f.scene.clone(),
            run: f.run.clone(),
        };
        cfg.validate()
            .with_context(|| format!("config {}", f.origin))?;
        Ok(cfg)
    }

    /// Parse TOML text and validate it. `origin` names the source in messages.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self> {
        Self::from_file(&ConfigFile::parse(text, origin)?)
    }

    /// A preset name (`paper`) or a path to a TOML file.
    pub fn load(name_or_path: &str) -> Result<Self> {
        Self::from_file(&ConfigFile::load(name_or_path)?)
    }

    /// Check every section.
    pub fn validate(&self) -> Result<()> {
        self.plant.validate()?;
        self.controller.validate()?;
        self.vision.validate().map_err(anyhow::Error::msg)?;
        self.run
            .validate()
            .map_err(|m| anyhow::anyhow!("run config: {m}"))?;
        Ok(())
    }

    /// The configuration as TOML, to hand the same run to every process.
    pub fn to_toml(&self) -> Result<String> {
        Ok(toml::to_string(self)?)
    }
}
