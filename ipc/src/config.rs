//! The one run configuration file shared by all processes: TOML with the sections
//! `[plant]`, `[controller]`, `[camera]`, `[course]`, `[estimator]`, `[scene]` and `[run]`
//! (and a top-level `name`). `[camera]` (source, rate, intrinsics, mount, noise) is the
//! plant's; `[estimator]` (which estimator, its settings, start, gate) the vision process's;
//! `[course]` (the markers) is the world's, rendered by the plant and matched by the
//! estimator as its surveyed map. (They replace the former `[vision]` section.)
//!
//! The file's top level is checked here (an unknown section is an error); each process then
//! reads its own section strictly into its own type with [`ConfigFile::section`] (an unknown
//! key is an error naming the section), and the launcher checks every section before it
//! starts anything.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use common::Scene;

/// Built-in configurations, by name (`--config paper`).
pub const PRESETS: &[(&str, &str)] = &[
    ("paper", include_str!("../../configs/paper.toml")),
    ("walk", include_str!("../../configs/walk.toml")),
];

/// A configuration that cannot be used; the message names the file and the key.
#[derive(Debug, thiserror::Error)]
#[error("config {origin}: {message}")]
pub struct ConfigError {
    /// Where the config came from (a path or `preset NAME`).
    pub origin: String,
    /// What is wrong.
    pub message: String,
}

/// The `[run]` section: how long and what to record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunSection {
    /// Stop after this many forward steps.
    pub steps: u32,
    /// Stop after this much simulated time, s.
    pub max_time: f64,
    /// Write the MCAP logs: the plant's `run.mcap`, the controller's `controller.mcap`, the
    /// vision process's `vision.mcap`, the in-process runner's `run.mcap` and
    /// `controller.mcap` (each process's `--no-log` turns off its own). Without them a run
    /// still writes its summaries and timings; `biped run` then reports the counts of the
    /// plant's `summary.json` and draws no pictures.
    pub log: bool,
    /// Write a log row every this many control periods.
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
            log: true,
            log_every: 1,
            frame_rate: 30.0,
            steady_after_switches: 11,
        }
    }
}

impl RunSection {
    /// Check the values.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.max_time.is_finite() && self.max_time > 0.0) {
            return Err(format!(
                "`run.max_time` = {}: must be a finite time > 0 s",
                self.max_time
            ));
        }
        if self.log_every == 0 {
            return Err("`run.log_every` = 0: must be at least 1".into());
        }
        if !(self.frame_rate.is_finite() && self.frame_rate > 0.0) {
            return Err(format!(
                "`run.frame_rate` = {}: must be > 0",
                self.frame_rate
            ));
        }
        Ok(())
    }
}

/// The file, with the process sections still untyped.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConfigFile {
    /// A name for reports.
    pub name: String,
    /// `[plant]`, read by the plant.
    pub plant: toml::Table,
    /// `[controller]`, read by the controller.
    pub controller: toml::Table,
    /// `[camera]`, read by the plant (the vision process reads the camera's model from it).
    pub camera: toml::Table,
    /// `[course]`: the markers, rendered by the plant and matched by the vision process.
    pub course: toml::Table,
    /// `[estimator]`, read by the vision process.
    pub estimator: toml::Table,
    /// `[scene]`: where the target stands (everyone).
    pub scene: Scene,
    /// `[run]`: duration and recording (plant, launcher).
    pub run: RunSection,
    /// Where it came from, for messages.
    #[serde(skip)]
    pub origin: String,
}

impl ConfigFile {
    /// Parse TOML text; `origin` names the source in messages.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let mut f: ConfigFile = toml::from_str(text).map_err(|e| ConfigError {
            origin: origin.into(),
            message: e.message().to_string() + &span(text, e.span()),
        })?;
        f.origin = origin.to_string();
        f.run.validate().map_err(|message| ConfigError {
            origin: origin.into(),
            message,
        })?;
        for (i, v) in f.scene.target_position.iter().enumerate() {
            if !v.is_finite() {
                return Err(ConfigError {
                    origin: origin.into(),
                    message: format!("`scene.target_position[{i}]` = {v}: must be finite"),
                });
            }
        }
        Ok(f)
    }

    /// A preset name (`paper`) or a path to a TOML file.
    pub fn load(name_or_path: &str) -> Result<Self, ConfigError> {
        if let Some((_, text)) = PRESETS.iter().find(|(n, _)| *n == name_or_path) {
            return Self::parse(text, &format!("preset `{name_or_path}`"));
        }
        let text = std::fs::read_to_string(name_or_path).map_err(|e| {
            let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
            ConfigError {
                origin: name_or_path.into(),
                message: format!(
                    "neither a preset ({}) nor a readable file: {e}",
                    names.join(", ")
                ),
            }
        })?;
        Self::parse(&text, name_or_path)
    }

    /// Section `name` (`plant`, `controller`, `camera`, `course`, `estimator`) read strictly
    /// into `T` (whose
    /// defaults fill missing keys).
    pub fn section<T: DeserializeOwned>(&self, name: &str) -> Result<T, ConfigError> {
        let table = match name {
            "plant" => &self.plant,
            "controller" => &self.controller,
            "camera" => &self.camera,
            "course" => &self.course,
            "estimator" => &self.estimator,
            other => {
                return Err(ConfigError {
                    origin: self.origin.clone(),
                    message: format!("no section `{other}`"),
                })
            }
        };
        toml::Value::Table(table.clone())
            .try_into::<T>()
            .map_err(|e| ConfigError {
                origin: self.origin.clone(),
                message: format!("[{name}]: {}", e.message()),
            })
    }

    /// The file as TOML text (to hand the same configuration to every process).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

fn span(text: &str, span: Option<std::ops::Range<usize>>) -> String {
    match span {
        Some(r) if r.start <= text.len() => {
            let line = text[..r.start].matches('\n').count() + 1;
            format!(" (line {line})")
        }
        _ => String::new(),
    }
}
