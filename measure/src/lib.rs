//! What the benchmarks, the allocation tests and the long commands share, none of it part of
//! a process's loop:
//!
//! - [`bench`](mod@bench): the median of repeated measurements, settings from the environment, the
//!   calling thread's CPU time;
//! - [`alloc_count`]: a global allocator that counts heap allocations, for the tests that
//!   check a hot path allocates nothing;
//! - [`progress`]: progress bars on stderr for commands of many runs.

pub mod alloc_count;
pub mod bench;
pub mod progress;
