//! The experiments of the `biped` command, one per file, on the in-process runner
//! ([`crate::Runner`]) or the gap machinery ([`crate::fallback`]), which both run the one
//! simulation loop ([`sim::run`]).
//!
//! What they share lives here: the arguments every experiment takes ([`Common`]), the one
//! shape of a named change to a configuration ([`Variant`]: a gait-table row, a seeing
//! condition, a fallback gain, a stand-laws start) and the one way to run many walks at once
//! ([`parallel_map`]). A new experiment is a file here with its `clap::Args` (flattening
//! [`Common`]), a `run` function, and a line in [`crate::cli::Command`].

pub mod fallback_sensitivity;
pub mod fallback_table;
pub mod gait_table;
pub mod identify;
pub mod section5;
pub mod stand;
pub mod stand_laws;
pub mod sweep;
pub mod vision_vs_truth;

use std::sync::Arc;

use anyhow::{bail, Result};

use crate::config::RunConfig;

/// The arguments every experiment takes.
#[derive(Debug, Clone, clap::Args)]
pub struct Common {
    /// A preset name (`walk`, the gait; `paper`, the law as printed) or a TOML config file
    /// (each experiment names its default in its help).
    #[arg(long)]
    pub config: Option<String>,
    /// Set a config key, `section.key=value` (TOML value syntax); repeatable.
    #[arg(long = "set")]
    pub set: Vec<String>,
    /// Walks run at once (threads; the results do not depend on it). `--jobs` is the same.
    #[arg(long, default_value_t = 2, alias = "jobs")]
    pub threads: usize,
}

impl Common {
    /// The configuration: `--config` (or `default`), `--set` applied.
    pub fn config(&self, default: &str) -> Result<RunConfig> {
        RunConfig::load_set(self.config.as_deref().unwrap_or(default), &self.set)
    }

    /// The name of the configuration, `--config` or `default`.
    pub fn config_name<'a>(&'a self, default: &'a str) -> &'a str {
        self.config.as_deref().unwrap_or(default)
    }
}

/// D values, N·m, checked finite.
pub fn check_d(d: &[f64]) -> Result<()> {
    if let Some(bad) = d.iter().find(|d| !d.is_finite()) {
        bail!("--d {bad}: must be finite");
    }
    Ok(())
}

/// A named change to a run's configuration: the one shape of a variant in every experiment.
#[derive(Clone)]
pub struct Variant {
    /// Its name: a table row label, or the name on the command line.
    pub name: String,
    /// What it changes, in words (the name when not given).
    pub describe: String,
    apply: Arc<dyn Fn(&mut RunConfig) + Send + Sync>,
}

impl std::fmt::Debug for Variant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Variant").field("name", &self.name).finish()
    }
}

impl Variant {
    /// The variant `name` that changes a configuration by `apply`.
    pub fn new(name: &str, apply: impl Fn(&mut RunConfig) + Send + Sync + 'static) -> Self {
        Self {
            name: name.to_owned(),
            describe: name.to_owned(),
            apply: Arc::new(apply),
        }
    }

    /// With `text` as what it changes, in words.
    pub fn described(mut self, text: &str) -> Self {
        text.clone_into(&mut self.describe);
        self
    }

    /// Changes `cfg`.
    pub fn apply(&self, cfg: &mut RunConfig) {
        (self.apply)(cfg);
    }

    /// `base` changed by this variant.
    pub fn applied(&self, base: &RunConfig) -> RunConfig {
        let mut c = base.clone();
        self.apply(&mut c);
        c
    }

    /// The variants of `all` named in `names` (`all` for every one), in the order given,
    /// each once; an unknown name is an error naming `what` and the choices.
    pub fn select(all: &[Variant], names: &[String], what: &str) -> Result<Vec<Variant>> {
        let mut out: Vec<Variant> = Vec::new();
        for n in names {
            let found: Vec<&Variant> = if n == "all" {
                all.iter().collect()
            } else {
                match all.iter().find(|v| v.name == *n) {
                    Some(v) => vec![v],
                    None => bail!(
                        "{what} {n}: must be {} or all",
                        all.iter()
                            .map(|v| v.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                }
            };
            for v in found {
                if !out.iter().any(|o| o.name == v.name) {
                    out.push(v.clone());
                }
            }
        }
        Ok(out)
    }
}

/// `f` over `items` on up to `threads` scoped threads (a machine shared by others: keep it
/// small), results in the order of `items`. A panicking `f` loses only its own results,
/// which are then missing: callers that need every result return `Result`s and count them.
pub fn parallel_map<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let threads = threads.clamp(1, items.len().max(1));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut out: Vec<(usize, R)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if i >= items.len() {
                            break;
                        }
                        mine.push((i, f(&items[i])));
                    }
                    mine
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect()
    });
    out.sort_by_key(|(i, _)| *i);
    out.into_iter().map(|(_, r)| r).collect()
}

/// [`parallel_map`] of fallible runs: every item's result, or the first error (in the order
/// of `items`); a run lost to a panic is an error too.
pub fn try_parallel_map<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(&T) -> Result<R> + Sync,
) -> Result<Vec<R>> {
    let out = parallel_map(items, threads, f);
    if out.len() != items.len() {
        bail!(
            "{} of {} runs were lost (a run thread panicked)",
            items.len() - out.len(),
            items.len()
        );
    }
    out.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parallel_map_keeps_the_order_of_the_items_for_any_thread_count() {
        let items: Vec<u64> = (0..50).collect();
        for threads in [1, 2, 7, 100] {
            let out = parallel_map(&items, threads, |x| x * x);
            assert_eq!(out, items.iter().map(|x| x * x).collect::<Vec<_>>());
        }
    }

    #[test]
    fn try_parallel_map_gives_the_first_error_in_item_order() {
        let items: Vec<u64> = (0..20).collect();
        let r = try_parallel_map(&items, 2, |&x| {
            if x % 7 == 6 {
                bail!("item {x}")
            } else {
                Ok(x)
            }
        });
        assert_eq!(r.expect_err("an error").to_string(), "item 6");
    }

    #[test]
    fn select_finds_by_name_expands_all_and_names_the_choices_when_unknown() {
        let all = vec![Variant::new("a", |_| {}), Variant::new("b", |_| {})];
        let names = |v: Vec<Variant>| v.into_iter().map(|v| v.name).collect::<Vec<_>>();
        let s = |x: &[&str]| x.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(
            names(Variant::select(&all, &s(&["b"]), "--x").expect("found")),
            ["b"]
        );
        assert_eq!(
            names(Variant::select(&all, &s(&["b", "all"]), "--x").expect("found")),
            ["b", "a"]
        );
        let e = Variant::select(&all, &s(&["c"]), "--x").expect_err("unknown");
        assert_eq!(e.to_string(), "--x c: must be a, b or all");
    }
}
