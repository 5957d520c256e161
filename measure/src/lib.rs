//! What the benchmarks, the allocation tests, the long commands and the run reports share,
//! none of it on a process's loop:
//!
//! - [`budget`]: where a run's wall time went (the `budget` of report.json and summary.json);
//! - [`bench`](mod@bench): the median of repeated measurements, settings from the environment, the
//!   calling thread's CPU time;
//! - [`alloc_count`]: a global allocator that counts heap allocations, for the tests that
//!   check a hot path allocates nothing;
//! - [`progress`]: progress bars on stderr for commands of many runs.

pub mod alloc_count;
pub mod bench;
pub mod budget;
pub mod progress;
