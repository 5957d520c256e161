//! The `[vision]` section of the run configuration.

use serde::{Deserialize, Serialize};

/// Where ψ comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// The plant's true head pose, no rendering (`--source truth`).
    #[default]
    Truth,
    /// Rendered by the head camera and estimated by model-based matching.
    Vision,
}

/// The vision process's configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VisionConfig {
    /// Where ψ comes from.
    pub source: Source,
    /// Camera frames per second of simulated time (truth: one ψ per plant state when 0).
    pub rate_hz: f64,
}

impl Default for VisionConfig {
    fn default() -> Self {
        Self {
            source: Source::Truth,
            rate_hz: 0.0,
        }
    }
}

impl VisionConfig {
    /// Check the values.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.rate_hz.is_finite() && self.rate_hz >= 0.0) {
            return Err(format!(
                "vision config: `vision.rate_hz` = {}: must be a finite rate >= 0 Hz",
                self.rate_hz
            ));
        }
        Ok(())
    }
}
