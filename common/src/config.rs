//! What the processes agree on about a run's configuration without reading the file: the
//! default control period, the camera period in control periods, and the error a section's
//! `validate` returns. The file itself (TOML, one section per process) is read by the `ipc`
//! crate's `config` module.

/// The default control period `plant.dt` = the integration step, s.
pub const DEFAULT_DT: f64 = 1e-3;

/// One camera frame (ψ) every this many plant states: the camera period `1 / rate_hz` in
/// control periods `dt` (s), at least 1; every state when `rate_hz` is 0.
pub fn frame_every(rate_hz: f64, dt: f64) -> u64 {
    if rate_hz > 0.0 && dt > 0.0 {
        (1.0 / (rate_hz * dt)).round().max(1.0) as u64
    } else {
        1
    }
}

/// A value of a section that cannot be used: the key (with its section, e.g.
/// `plant.friction`), the value and what it must be. Each section's `validate` returns the
/// first one it finds.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[error("`{key}` = {value}: {expected}")]
pub struct BadValue {
    /// The key, with its section.
    pub key: String,
    /// Its value, as written.
    pub value: String,
    /// What it must be.
    pub expected: String,
}
