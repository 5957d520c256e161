//! The run configuration with every section typed, for the in-process runner and the
//! launcher (which checks all sections before it starts a process). The file format and the
//! presets are [`common::config`]'s.

use anyhow::{Context, Result};
use common::Scene;
use controller::config::ControllerConfig;
use ipc::config::{ConfigFile, RunSection};
use serde::{Deserialize, Serialize};
use sim::PlantConfig;
use vision::{CameraConfig, CourseConfig, EstimatorSection};

/// The whole configuration, typed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// A name for reports.
    pub name: String,
    /// `[plant]`.
    pub plant: PlantConfig,
    /// `[controller]`: the law and each law's section.
    pub controller: ControllerConfig,
    /// `[camera]` (the plant's: source, rate, intrinsics, mount, noise).
    pub camera: CameraConfig,
    /// `[course]` (the world's markers: rendered by the plant, the estimator's map).
    pub course: CourseConfig,
    /// `[estimator]` (the vision process's: which estimator, its settings).
    pub estimator: EstimatorSection,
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
            controller: ControllerConfig::from_table(&f.controller)
                .with_context(|| format!("config {}", f.origin))?,
            camera: f.section("camera")?,
            course: f.section("course")?,
            estimator: f.section("estimator")?,
            scene: f.scene.clone(),
            run: f.run.clone(),
        };
        cfg.validate_sections()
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

    /// [`RunConfig::load`], then each of `assignments` applied by [`RunConfig::set`] (the
    /// `--set section.key=value` flags of the commands).
    pub fn load_set(name_or_path: &str, assignments: &[String]) -> Result<Self> {
        let mut cfg = Self::load(name_or_path)?;
        for kv in assignments {
            cfg.set(kv)?;
        }
        Ok(cfg)
    }

    /// Check every section and how they fit together (call it after overriding keys, e.g.
    /// from the command line: loading checks only the sections one by one).
    pub fn validate(&self) -> Result<()> {
        self.validate_sections()?;
        self.check_course_length()
    }

    /// Check every section on its own.
    pub fn validate_sections(&self) -> Result<()> {
        self.plant.validate()?;
        self.controller.validate(None)?;
        self.camera.validate().map_err(anyhow::Error::msg)?;
        self.course.validate().map_err(anyhow::Error::msg)?;
        self.camera
            .check_course(&self.course)
            .map_err(anyhow::Error::msg)?;
        self.estimator.validate().map_err(anyhow::Error::msg)?;
        self.run
            .validate()
            .map_err(|m| anyhow::anyhow!("run config: {m}"))?;
        Ok(())
    }

    /// Longest step the reach estimate allows, m (the 17-link body's legs are 0.8 m long; its
    /// steps are 0.2–0.3 m).
    pub const MAX_STEP: f64 = 0.5;

    /// How far along x_R the head can get in this run, m: from the start along the desired
    /// head's path (`speed` from `start` until `run.max_time`, in `time` mode), and never
    /// farther than `run.steps` steps of [`Self::MAX_STEP`].
    pub fn head_reach_x(&self) -> f64 {
        let h = &self.controller.vla.desired_head;
        let start = self.scene.target_pose().inverse()
            * nalgebra::Point3::from(nalgebra::Vector3::from(self.estimator.start_head));
        let by_steps = self.run.steps as f64 * Self::MAX_STEP;
        let travel = match h.mode {
            laws::vla::HeadMode::Time => {
                (h.speed.max(0.0) * (self.run.max_time - h.start).max(0.0)).min(by_steps)
            }
            laws::vla::HeadMode::Support => by_steps,
        };
        start.x + travel
    }

    /// With the camera in the loop the course must reach two stations past where the head can
    /// get: near the last station there is nothing left ahead to see, ψ is lost and the walk
    /// falls (a 32-marker course ended 1 m short of a 100-step walk at D = 50).
    fn check_course_length(&self) -> Result<()> {
        if self.camera.source != vision::Source::Vision {
            return Ok(());
        }
        let c = &self.course;
        let needed = self.head_reach_x() + 2.0 * c.spacing;
        if c.last_x() < needed {
            let stations = ((needed - c.first) / c.spacing).ceil() as usize + 1;
            let count = if c.both_sides { 2 * stations } else { stations };
            anyhow::bail!(
                "course config: `course` ends at x_R = {:.1} m, but the head can reach \
                 x_R = {:.1} m in this run (run.steps = {}, run.max_time = {} s, \
                 controller.vla.desired_head.speed = {} m/s) and needs markers {:.1} m beyond: \
                 set `course.count` to at least {count}",
                c.last_x(),
                self.head_reach_x(),
                self.run.steps,
                self.run.max_time,
                self.controller.vla.desired_head.speed,
                2.0 * c.spacing,
            );
        }
        Ok(())
    }

    /// Set one key, `section.key.sub = value` with the value in TOML syntax (`1.5`, `true`,
    /// `"edge"`, `[1, 2, 3]`), as if the file had said so: the key must exist (an unknown key
    /// is an error naming it) and the result is validated section by section, the camera
    /// source with no rate at 200 Hz ([`CameraConfig::fill_camera_rate`]).
    pub fn set(&mut self, assignment: &str) -> Result<()> {
        let (key, value) = assignment
            .split_once('=')
            .with_context(|| format!("`{assignment}`: expected KEY=VALUE"))?;
        let (key, value) = (key.trim(), value.trim());
        let parsed: toml::Table = toml::from_str(&format!("v = {value}"))
            .with_context(|| format!("`{key}`: `{value}` is not a TOML value"))?;
        let value = parsed["v"].clone();
        let mut root = toml::Value::try_from(&*self)?;
        let mut slot = &mut root;
        for part in key.split('.') {
            slot = slot
                .as_table_mut()
                .and_then(|t| t.get_mut(part))
                .with_context(|| format!("`{key}`: no such key (at `{part}`)"))?;
        }
        *slot = value;
        *self = root.try_into().with_context(|| {
            format!(
                "`{key}` = {}",
                assignment.split_once('=').map_or("", |x| x.1).trim()
            )
        })?;
        // As every process resolves it: the camera source with no rate runs at 200 Hz.
        self.camera.fill_camera_rate();
        self.validate_sections()
    }

    /// Seed the run's randomness: the camera's noise (`camera.seed`) and the estimator's
    /// (`estimator.seed`) alike, as the sweeps and section 5 vary it.
    pub fn set_seed(&mut self, seed: u64) {
        self.camera.seed = seed;
        self.estimator.seed = seed;
    }

    /// The configuration as TOML, to hand the same run to every process.
    pub fn to_toml(&self) -> Result<String> {
        Ok(toml::to_string(self)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_set_key_must_exist_and_the_camera_source_alone_gets_the_cameras_rate() {
        let mut cfg = RunConfig::load("walk").expect("walk");
        let err = cfg.set("camera.sauce=1").expect_err("unknown key");
        assert!(format!("{err:#}").contains("camera.sauce"), "{err:#}");
        let err = cfg.set("estimator.ga.sauce=1").expect_err("unknown key");
        assert!(format!("{err:#}").contains("estimator.ga.sauce"), "{err:#}");
        let err = cfg
            .set("vision.rate_hz=100")
            .expect_err("the former section");
        assert!(format!("{err:#}").contains("vision.rate_hz"), "{err:#}");
        assert_eq!(cfg.camera.rate_hz, 0.0);
        cfg.set("camera.source=\"vision\"")
            .expect("the camera source");
        assert_eq!(cfg.camera.source, vision::Source::Vision);
        assert_eq!(cfg.camera.rate_hz, vision::config::CAMERA_RATE_HZ);
        cfg.set("camera.rate_hz=100").expect("a rate");
        cfg.set("estimator.kind=\"pnp\"")
            .expect("the pnp estimator");
        assert_eq!(cfg.estimator.kind, vision::EstimatorKind::Pnp);
        let err = cfg
            .set("estimator.kind=\"sift\"")
            .expect_err("no such estimator");
        assert!(format!("{err:#}").contains("estimator.kind"), "{err:#}");
        assert_eq!(cfg.camera.rate_hz, 100.0);
    }
}
