//! Where a run's wall time went: seconds per part of the loop and each part's share of the
//! run's wall time, with what no part accounts for as `other`. Each `report.json` and the
//! plant's `summary.json` carry one (`budget`).

use serde::{Deserialize, Serialize};

/// One part of a [`Budget`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Part {
    /// What it is (`physics`, `controller`, `render`, …).
    pub name: String,
    /// Wall time spent in it, s.
    pub seconds: f64,
    /// Its share of the run's wall time, 0..1.
    pub share: f64,
}

/// Where a run's wall time went.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Budget {
    /// The run's wall time, s.
    pub wall_s: f64,
    /// The parts, in the order given, then `other` (the wall time no part accounts for, ≥ 0).
    pub parts: Vec<Part>,
}

impl Budget {
    /// The budget of a run of `wall_s` s whose parts took `parts` (name, s).
    pub fn new(wall_s: f64, parts: &[(&str, f64)]) -> Self {
        let share = |s: f64| if wall_s > 0.0 { s / wall_s } else { 0.0 };
        let mut out: Vec<Part> = parts
            .iter()
            .map(|&(name, seconds)| Part {
                name: name.to_owned(),
                seconds,
                share: share(seconds),
            })
            .collect();
        let other = (wall_s - parts.iter().map(|p| p.1).sum::<f64>()).max(0.0);
        out.push(Part {
            name: "other".to_owned(),
            seconds: other,
            share: share(other),
        });
        Self { wall_s, parts: out }
    }

    /// The seconds of the part `name` (0 if there is none).
    pub fn seconds(&self, name: &str) -> f64 {
        self.parts
            .iter()
            .find(|p| p.name == name)
            .map_or(0.0, |p| p.seconds)
    }

    /// One line: each part's share in percent (`physics 12 %, controller 3 %, …`).
    pub fn line(&self) -> String {
        self.parts
            .iter()
            .map(|p| format!("{} {:.0} %", p.name, 100.0 * p.share))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_parts_and_other_add_up_to_the_wall_time() {
        let b = Budget::new(2.0, &[("physics", 0.5), ("controller", 0.25)]);
        let names: Vec<&str> = b.parts.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["physics", "controller", "other"]);
        assert_eq!(b.parts[2].seconds, 1.25);
        assert_eq!(b.parts.iter().map(|p| p.share).sum::<f64>(), 1.0);
        let b = Budget::new(2.0, &[("physics", 0.5), ("controller", 0.3)]);
        assert_eq!(b.line(), "physics 25 %, controller 15 %, other 60 %");
        // Parts that overlap (threads) never make `other` negative.
        assert_eq!(Budget::new(1.0, &[("a", 2.0)]).parts[1].seconds, 0.0);
    }
}
