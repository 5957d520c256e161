//! The small node runtime every process uses (the plant, vision and controller; the Python
//! side mirrors it in `examples/python/biped_ipc.py`): join a domain, open inputs and
//! outputs, wait for the newest input, stop on a signal, time each hop, and say what the
//! process waits for.
//!
//! A node loop is then a handful of lines. This one is a whole controller that fills every
//! field of the wire contract (`run_id` and `state_seq` from the state, its own `seq`,
//! `controller_id`, the stamps, τ1 = 0; `publish_stamped` notifies after sending), leaves the
//! run's last state unanswered and says goodbye (`ipc/examples/controller_loop.rs`, which a
//! test runs against a real-time plant):
//!
//! ```no_run
#![doc = include_str!("../examples/controller_loop.rs")]
//! ```
//!
//! Waiting is in slices of [`Node::SLICE`], so SIGINT/SIGTERM (caught by iceoryx2, see the
//! [crate docs](crate)) ends any wait within that time, and a node that waits a whole slice
//! prints which service it waits on and which process publishes it: at its first wait, then
//! at most once per [`Node::NOTE_EVERY`].

use std::cell::RefCell;
use std::rc::Weak;
use std::time::{Duration, Instant};

use crate::service::{Domain, Topic};
use crate::timing::Timings;
use crate::{
    monotonic_ns, Frame, FramePublisher, FrameSubscriber, IpcError, Message, Participant,
    Publisher, Refresh, Subscriber, WaitStrategy,
};

/// What [`Node::next`] returns.
#[derive(Debug)]
pub enum Next<T> {
    /// The newest input (older unread ones were dropped).
    Input(T),
    /// SIGINT or SIGTERM: leave the loop, drop the ports, exit 0.
    Stop,
}

/// An input a node can wait on: fixed-size messages or camera frames.
pub trait Input {
    /// What one receive yields.
    type Item;
    /// The topic, for messages.
    const TOPIC: Topic;
    /// The next item within `timeout`, then drained to the newest; `Ok(None)` on timeout.
    fn newest_within(&self, timeout: Duration) -> Result<Option<Self::Item>, IpcError>;
    /// The full service name.
    fn service_name(&self) -> &str;
}

impl<M: Message> Input for Subscriber<M> {
    type Item = M;
    const TOPIC: Topic = M::TOPIC;
    fn newest_within(&self, timeout: Duration) -> Result<Option<M>, IpcError> {
        Ok(match self.wait(timeout)? {
            Some(m) => Some(self.receive_latest()?.unwrap_or(m)),
            None => None,
        })
    }
    fn service_name(&self) -> &str {
        self.service()
    }
}

impl Input for FrameSubscriber {
    type Item = Frame;
    const TOPIC: Topic = Topic::CameraImage;
    fn newest_within(&self, timeout: Duration) -> Result<Option<Frame>, IpcError> {
        let Some(mut frame) = self.wait(timeout)? else {
            return Ok(None);
        };
        // Dropping the older frame returns its slot at once.
        while let Some(newer) = self.try_receive()? {
            frame = newer;
        }
        Ok(Some(frame))
    }
    fn service_name(&self) -> &str {
        self.service()
    }
}

/// One process's node: its membership in the domain, its hop timings and its waiting notes.
pub struct Node {
    part: Participant,
    role: String,
    timings: Timings,
    /// When it last said it waits (`None`: not yet, so the first wait says so at once).
    last_note: Option<Instant>,
    strategy: WaitStrategy,
    /// The outputs, refreshed while the node waits so that late joiners get their history.
    outputs: RefCell<Vec<Weak<dyn Refresh>>>,
}

impl std::fmt::Debug for Node {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Node")
            .field("role", &self.role)
            .field("domain", self.part.domain())
            .finish_non_exhaustive()
    }
}

impl Node {
    /// How long one wait lasts before the signal flag is checked again.
    pub const SLICE: Duration = Duration::from_millis(100);
    /// How often a process that waits says so.
    pub const NOTE_EVERY: Duration = Duration::from_secs(2);

    /// Joins `domain` as `role` (`plant`, `vision`, `controller`, or anything of the user's),
    /// cleaning up what killed processes left in the domain (and saying so). Inputs spin
    /// 20 µs, then sleep on the topic's event ([`Node::with_strategy`] changes it).
    pub fn join(domain: &Domain, role: &str) -> Result<Self, IpcError> {
        let part = Participant::new(domain, role)?;
        if part.dead_nodes_cleaned() > 0 {
            eprintln!(
                "{role}: cleaned up {} dead node(s) of an earlier run in domain `{domain}`",
                part.dead_nodes_cleaned()
            );
        }
        Ok(Self {
            part,
            role: role.to_owned(),
            timings: Timings::new(),
            last_note: None,
            strategy: WaitStrategy::Hybrid {
                spin: Duration::from_micros(20),
            },
            outputs: RefCell::new(Vec::new()),
        })
    }

    /// The wait strategy of inputs opened from now on.
    pub fn with_strategy(mut self, strategy: WaitStrategy) -> Self {
        self.strategy = strategy;
        self
    }

    /// The role this node joined as.
    pub fn role(&self) -> &str {
        &self.role
    }

    /// The domain.
    pub fn domain(&self) -> &Domain {
        self.part.domain()
    }

    /// The underlying participant (for custom services and iceoryx2's own API).
    pub fn participant(&self) -> &Participant {
        &self.part
    }

    /// A subscriber of `M`.
    pub fn input<M: Message>(&self) -> Result<Subscriber<M>, IpcError> {
        self.part.subscriber::<M>(self.strategy)
    }

    /// A publisher of `M`, refreshed while the node waits ([`Node::refresh_outputs`]).
    pub fn output<M: Message>(&self) -> Result<Publisher<M>, IpcError> {
        let p = self.part.publisher::<M>()?;
        self.outputs.borrow_mut().push(p.refresher());
        Ok(p)
    }

    /// A subscriber of camera frames.
    pub fn frame_input(&self) -> Result<FrameSubscriber, IpcError> {
        self.part.frame_subscriber(self.strategy)
    }

    /// A publisher of camera frames of up to `max_bytes` pixel bytes, refreshed while the
    /// node waits.
    pub fn frame_output(&self, max_bytes: usize) -> Result<FramePublisher, IpcError> {
        let p = self.part.frame_publisher(max_bytes)?;
        self.outputs.borrow_mut().push(p.refresher());
        Ok(p)
    }

    /// Connects subscribers that joined the node's outputs since, delivering each output's
    /// last sample (iceoryx2 does it only when a publisher sends or is refreshed). Called by
    /// [`Node::next`] at every slice it waits; a node waiting in its own loop calls it too.
    pub fn refresh_outputs(&self) -> Result<(), IpcError> {
        let mut outputs = self.outputs.borrow_mut();
        outputs.retain(|w| w.strong_count() > 0);
        for o in outputs.iter().filter_map(Weak::upgrade) {
            o.refresh().map_err(|reason| IpcError::Io {
                op: "update connections",
                service: format!("an output of {}", self.role),
                reason,
            })?;
        }
        Ok(())
    }

    /// True once SIGINT or SIGTERM was received (sticky).
    pub fn stop_requested(&self) -> bool {
        self.part.termination_requested()
    }

    /// The newest item of `input`, waiting as long as it takes; [`Next::Stop`] on a signal.
    pub fn next<I: Input>(&mut self, input: &I) -> Result<Next<I::Item>, IpcError> {
        loop {
            if let Some(item) = self.next_within(input, Self::SLICE)? {
                return Ok(Next::Input(item));
            }
            if self.stop_requested() {
                return Ok(Next::Stop);
            }
            self.refresh_outputs()?;
            self.note_waiting(input.service_name(), I::TOPIC);
        }
    }

    /// The newest item of `input` within `timeout`, or `None` (no note, no signal check).
    pub fn next_within<I: Input>(
        &mut self,
        input: &I,
        timeout: Duration,
    ) -> Result<Option<I::Item>, IpcError> {
        input.newest_within(timeout)
    }

    /// Says that this node waits on `service`: at the first wait, then at most once per
    /// [`Node::NOTE_EVERY`].
    pub fn note_waiting(&mut self, service: &str, topic: Topic) {
        if self
            .last_note
            .is_none_or(|t| t.elapsed() >= Self::NOTE_EVERY)
        {
            eprintln!(
                "{}: waiting for the {} on {service}",
                self.role,
                topic.spec().publisher
            );
            self.last_note = Some(Instant::now());
        }
    }

    /// Records the hop from stamp `from_ns` to stamp `to_ns` (`CLOCK_MONOTONIC` ns) under
    /// `name`.
    pub fn hop(&mut self, name: &'static str, from_ns: u64, to_ns: u64) {
        self.timings.record(name, to_ns as i64 - from_ns as i64);
    }

    /// Records the hop from stamp `from_ns` to now.
    pub fn hop_to_now(&mut self, name: &'static str, from_ns: u64) -> u64 {
        let now = monotonic_ns();
        self.hop(name, from_ns, now);
        now
    }

    /// Records a duration of `ns` under `name`.
    pub fn record(&mut self, name: &'static str, ns: i64) {
        self.timings.record(name, ns);
    }

    /// The hop timings so far.
    pub fn timings(&self) -> &Timings {
        &self.timings
    }

    /// The hop timings, to merge others into.
    pub fn timings_mut(&mut self) -> &mut Timings {
        &mut self.timings
    }

    /// Writes the timings as JSON to `path` (if given) and prints their table.
    pub fn write_timings(&self, path: Option<&std::path::Path>) -> std::io::Result<()> {
        let sums = self.timings.summaries();
        if let Some(p) = path {
            common::outfile::write(
                p,
                serde_json::to_string_pretty(&sums).map_err(std::io::Error::other)? + "\n",
            )?;
        }
        eprint!("{}", crate::timing::table(&sums));
        Ok(())
    }
}

/// Ask the kernel for real-time scheduling (SCHED_FIFO at `prio`) and lock all memory.
/// Returns a description of what was obtained. Applies to the calling thread (and threads it
/// starts afterwards); the memory lock to the whole process.
pub fn realtime_scheduling(prio: i32) -> String {
    if prio <= 0 {
        return "SCHED_OTHER (not requested)".into();
    }
    let param = libc::sched_param {
        sched_priority: prio.min(99),
    };
    // SAFETY: plain syscalls on the calling process with valid arguments.
    let fifo = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0;
    // SAFETY: as above.
    let locked = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0;
    match (fifo, locked) {
        (true, true) => format!("SCHED_FIFO {prio}, memory locked"),
        (true, false) => format!("SCHED_FIFO {prio}, memory not locked"),
        (false, _) => format!(
            "SCHED_OTHER (SCHED_FIFO {prio} refused: {})",
            std::io::Error::last_os_error()
        ),
    }
}
