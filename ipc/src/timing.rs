//! Latency and jitter histograms (HdrHistogram, ns resolution, 1 ns .. 60 s), printed as a
//! table and written as JSON with p50 / p90 / p99 / p99.9 / max in µs.

use std::collections::BTreeMap;

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// Percentiles of one measured quantity, µs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Summary {
    /// Number of samples.
    pub count: u64,
    /// Median, µs.
    pub p50_us: f64,
    /// 90th percentile, µs.
    pub p90_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// 99.9th percentile, µs.
    pub p999_us: f64,
    /// Largest sample, µs.
    pub max_us: f64,
    /// All samples added up, s (what the quantity cost in all; 0 in files written before it).
    #[serde(default)]
    pub total_s: f64,
}

/// A named set of histograms.
#[derive(Debug, Clone)]
pub struct Timings {
    hists: BTreeMap<&'static str, Histogram<u64>>,
}

impl Default for Timings {
    fn default() -> Self {
        Self::new()
    }
}

impl Timings {
    /// Empty.
    pub fn new() -> Self {
        Self {
            hists: BTreeMap::new(),
        }
    }

    /// Record `ns` nanoseconds under `name` (values beyond 60 s are saturated; negative
    /// intervals, from clocks read out of order, count as 0).
    pub fn record(&mut self, name: &'static str, ns: i64) {
        let h = self
            .hists
            .entry(name)
            // Constant, valid bounds: this cannot fail.
            .or_insert_with(|| {
                Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid HdrHistogram bounds")
            });
        h.saturating_record(ns.max(1) as u64);
    }

    /// Adds every sample of `other` (e.g. a worker thread's timings) to these.
    pub fn merge(&mut self, other: &Timings) {
        for (name, h) in &other.hists {
            match self.hists.get_mut(name) {
                // Same bounds on both sides: adding cannot fail.
                Some(mine) => {
                    let _ = mine.add(h);
                }
                None => {
                    self.hists.insert(name, h.clone());
                }
            }
        }
    }

    /// Samples recorded under `name`.
    pub fn count(&self, name: &str) -> u64 {
        self.hists.get(name).map_or(0, |h| h.len())
    }

    /// Percentiles of every histogram.
    pub fn summaries(&self) -> BTreeMap<String, Summary> {
        self.hists
            .iter()
            .map(|(k, h)| {
                let us = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
                (
                    k.to_string(),
                    Summary {
                        count: h.len(),
                        p50_us: us(0.5),
                        p90_us: us(0.9),
                        p99_us: us(0.99),
                        p999_us: us(0.999),
                        max_us: h.max() as f64 / 1e3,
                        total_s: h.mean() * h.len() as f64 / 1e9,
                    },
                )
            })
            .collect()
    }
}

/// A table of summaries, one line each.
pub fn table(s: &BTreeMap<String, Summary>) -> String {
    let mut out = format!(
        "{:<34} {:>9} {:>10} {:>10} {:>10} {:>10} {:>10}\n",
        "µs", "count", "p50", "p90", "p99", "p99.9", "max"
    );
    for (k, v) in s {
        out += &format!(
            "{k:<34} {:>9} {:>10.2} {:>10.2} {:>10.2} {:>10.2} {:>10.2}\n",
            v.count, v.p50_us, v.p90_us, v.p99_us, v.p999_us, v.max_us
        );
    }
    out
}
