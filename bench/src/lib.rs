//! IPC round-trip latency, in one run, between two real processes (the `ipc-latency`
//! binary re-executes itself as the child with `--role`), with the same payload sizes in
//! every case: `size_of::<PlantState>()` there, `size_of::<TorqueCmd>()` back (the
//! header line prints both, in bytes).
//!
//! Cases, one transport per module:
//! - [`floor`]: an atomic sequence flag plus the payload bytes in a shared `mmap` of a
//!   `/dev/shm` file, both sides spinning: the physical floor (cache-line transfers).
//! - [`bare`]: iceoryx2 0.10 publish-subscribe on raw byte arrays, no wrapper; busy-poll,
//!   and event-woken.
//! - [`ours`]: the `ipc` crate with the real `PlantState` → `TorqueCmd`; busy-poll, blocking
//!   (event-woken) and hybrid (spin, then block).
//! - [`unix`]: a `std::os::unix::net::UnixStream` ping-pong (blocking reads).
//!
//! Both processes are pinned to different cores unless `--no-pin` ([`process`]). Prints a
//! table of p50/p90/p99/p99.9/max in µs, the ratios against bare iceoryx2 and the socket
//! ([`table`]), and the `/dev/shm` and iceoryx2 directory listings before/after (nothing
//! may be left behind, [`process::check_left_behind`]).

use std::time::{Duration, Instant};

use anyhow::Result;
use clap::builder::PossibleValue;
use clap::ValueEnum;
use common::msg::{PlantState, TorqueCmd};
use hdrhistogram::Histogram;

pub mod bare;
pub mod floor;
pub mod ours;
pub mod process;
pub mod table;
pub mod unix;

/// Size of the message the parent sends, bytes: that of a `PlantState`.
pub const PING: usize = core::mem::size_of::<PlantState>();
/// Size of the answer the child sends back, bytes: that of a `TorqueCmd`.
pub const PONG: usize = core::mem::size_of::<TorqueCmd>();
/// The sequence number that tells a child to stop.
pub const STOP: u64 = u64::MAX;
/// A child that hears nothing for this long assumes the parent is gone and exits.
pub const CHILD_IDLE: Duration = Duration::from_secs(10);

/// One measured case: a transport and, for iceoryx2, how the receiver waits.
///
/// Parsed on the command line by its [`Case::role`] name (`ValueEnum` is written by hand
/// so that these docs stay out of `--help`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Case {
    /// [`floor`]: an atomic flag in a shared `/dev/shm` mapping, both sides spinning.
    Floor,
    /// [`bare`] iceoryx2, the receiver busy-polling.
    BareBusy,
    /// [`bare`] iceoryx2, the receiver woken by an event.
    BareEvent,
    /// [`ours`] (`ipc`), `WaitStrategy::BusyPoll`.
    OursBusy,
    /// [`ours`] (`ipc`), `WaitStrategy::Blocking`.
    OursEvent,
    /// [`ours`] (`ipc`), `WaitStrategy::Hybrid` (spin, then block).
    OursHybrid,
    /// [`unix`]: a Unix socket, blocking reads.
    Unix,
}

impl Case {
    /// The case's name in the table.
    pub fn label(self) -> &'static str {
        match self {
            Case::Floor => "floor: atomic flag in shm (spin)",
            Case::BareBusy => "iceoryx2 bare, busy-poll",
            Case::BareEvent => "iceoryx2 bare, event-woken",
            Case::OursBusy => "ours (common::ipc), busy-poll",
            Case::OursEvent => "ours (common::ipc), blocking",
            Case::OursHybrid => "ours (common::ipc), hybrid",
            Case::Unix => "unix socket (blocking read)",
        }
    }

    /// The case's name on the command line (`--only`, `--role`).
    pub fn role(self) -> &'static str {
        match self {
            Case::Floor => "floor",
            Case::BareBusy => "bare-busy",
            Case::BareEvent => "bare-event",
            Case::OursBusy => "ours-busy",
            Case::OursEvent => "ours-event",
            Case::OursHybrid => "ours-hybrid",
            Case::Unix => "unix",
        }
    }
}

impl ValueEnum for Case {
    fn value_variants<'a>() -> &'a [Self] {
        &[
            Case::Floor,
            Case::BareBusy,
            Case::BareEvent,
            Case::OursBusy,
            Case::OursEvent,
            Case::OursHybrid,
            Case::Unix,
        ]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(PossibleValue::new(self.role()))
    }
}

/// Records round trip `i` (counted from 1), begun at `t0`, into `hist` in ns, unless it
/// is one of the first `warmup`.
pub fn record(hist: &mut Histogram<u64>, i: u64, warmup: u64, t0: Instant) -> Result<()> {
    if i > warmup {
        hist.record(t0.elapsed().as_nanos().max(1) as u64)?;
    }
    Ok(())
}
