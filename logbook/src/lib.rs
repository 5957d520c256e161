//! Run logs as MCAP, the log format Foxglove, PlotJuggler and rerun open.
//!
//! A [`Logbook`] is fed by the process loop over a queue and written by a thread of its own
//! (zstd-compressed chunks, `file`), so logging does not block the loop. The loop packs each
//! message (a 16-byte header and its bytes) into a batch of the queue and hands the batch
//! over when it is full; the writer wakes every 20 ms (or, unless in real time, when half the
//! queue is full), takes the full batches and the one being filled, and builds the file's
//! chunks from them.
//! A message thus costs the loop a copy of its bytes and an uncontended lock, no system call
//! and no allocation. The queue is of a fixed size, allocated at the start
//! ([`LogbookSpec::queue`]): a writer falling behind costs no memory, and a loop that finds it
//! full waits, or in real time ([`Logbook::realtime`]) drops the message (both counted, never
//! silently). It flushes as it goes and is finished on every exit path, so what was logged up
//! to a failure is kept. Three kinds of channel:
//!
//! - **raw**: a wire message as it crossed shared memory (`biped::v2::PlantState`, …), its bytes
//!   unchanged; MCAP message encoding `biped-wire`, schema encoding `biped-contract` with the
//!   message's layout from [`common::contract`] as the schema data (the same description other
//!   languages' mirrors are made from). Replay publishes these bytes again.
//! - **events**: `foxglove.Log` messages on `/events` (support switches, fallbacks, rejections,
//!   falls), which Foxglove's Log panel shows.
//! - **poses**: `foxglove.FrameTransforms` on `/tf`, `world` → every link, so that the robot's
//!   model (the URDF, attached to the file and on `/robot_description`) moves in Foxglove's 3-D
//!   panel.
//!
//! **A full disk** (or any failed write) stops the log, not the loop: the writer stops
//! appending and ends the file at its last finished chunk, in space reserved for that end
//! (`sink`), so the file is valid MCAP with every message of the chunks finished before;
//! it says so once on stderr (the process's name, the simulated time, the reason) and
//! [`LogStats::stopped`] reports it. The loop's messages after the stop are not logged.
//!
//! Message log times are simulated time (ns since the plant started), so a lockstep run logs
//! the same messages at the same times whatever the machine does. [`Recording`] reads a file
//! back.

mod file;
mod sink;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use crossbeam_channel::{bounded, Receiver, Sender, TryRecvError};
use foxglove::messages::log::Level as LogLevel;
use foxglove::messages::{FrameTransform, FrameTransforms, Log, Quaternion, Timestamp, Vector3};
use foxglove::{Context, Encode, Schema};

/// Largest raw message, bytes (the largest logged is `biped::v2::Terms`, 584). Each queued
/// raw message takes this much room, inline.
pub const RAW_MAX: usize = 640;

/// MCAP message encoding of raw channels.
pub const RAW_ENCODING: &str = "biped-wire";

/// MCAP schema encoding of raw channels: the schema data is the message's layout JSON.
pub const SCHEMA_ENCODING: &str = "biped-contract";

/// What went wrong with a log file; the message names the file.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// Creating, writing or reading the file failed.
    #[error("{path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// A raw message larger than [`RAW_MAX`].
    #[error("{topic}: a message of {len} bytes, at most {RAW_MAX} are logged")]
    TooLarge {
        /// The topic.
        topic: String,
        /// Its length.
        len: usize,
    },
}

/// A raw channel: a wire message type on a topic.
#[derive(Debug, Clone)]
pub struct RawTopic {
    /// Topic, e.g. `/plant/state`.
    pub topic: String,
    /// The message's type name (the schema name).
    pub type_name: String,
    /// The message's layout as JSON (the schema data).
    pub layout: String,
}

impl RawTopic {
    /// The raw channel of `M` on `topic`.
    pub fn of<M: common::contract::Described>(topic: &str) -> Self {
        let spec = common::contract::spec::<M>();
        Self {
            topic: topic.to_owned(),
            type_name: M::TYPE_NAME.to_owned(),
            layout: serde_json::to_string(&spec).unwrap_or_default(),
        }
    }
}

/// What a log file holds.
#[derive(Debug, Clone)]
pub struct LogbookSpec {
    /// The raw channels, by index ([`Logbook::raw`] takes the index).
    pub raw: Vec<RawTopic>,
    /// The link frame ids of `/tf` (URDF link names), by index ([`Logbook::poses`]).
    pub links: Vec<String>,
    /// The robot's URDF, attached and published once on `/robot_description`.
    pub urdf: Option<String>,
    /// Key–value metadata of the run (config name, D, mode, …).
    pub metadata: BTreeMap<String, String>,
    /// How many messages the writer may fall behind the loop by: the queue between them,
    /// allocated (and, in a process with locked memory, resident) from [`Logbook::create`]
    /// on, [`ENTRY_BYTES`] a message (the largest; the queue holds more of smaller ones), so
    /// that a writer falling behind costs no memory. A loop
    /// that finds it full waits for the writer ([`LogStats::waits`]), or, once
    /// [`Logbook::realtime`], drops the message ([`LogStats::dropped`]).
    /// [`QUEUE_DEFAULT`] by default.
    pub queue: usize,
    /// The process that writes the log, as its stderr lines begin (`plant`, `controller`):
    /// the name of the events and of the line that says the log stopped.
    pub name: String,
}

impl Default for LogbookSpec {
    fn default() -> Self {
        Self {
            raw: Vec::new(),
            links: Vec::new(),
            urdf: None,
            metadata: BTreeMap::new(),
            queue: QUEUE_DEFAULT,
            name: "logbook".into(),
        }
    }
}

/// The default [`LogbookSpec::queue`]: 1 s of a loop logging one message a period at
/// 1 kHz (the controller's terms), 5 s of the camera's ψ at 200 Hz.
pub const QUEUE_DEFAULT: usize = 1024;

/// Bytes of a message's header in a batch: kind, topic (or level), length, log time.
const RECORD_HEAD: usize = 16;

/// Bytes of the queue a message of [`LogbookSpec::queue`] stands for: the largest raw message
/// and its header. The queue is [`BATCH_BYTES`] batches, as many as that many bytes take.
pub const ENTRY_BYTES: usize = RAW_MAX + RECORD_HEAD;

/// Bytes of one batch of the queue: the loop packs its messages into a batch of its own
/// (each a [`RECORD_HEAD`]-byte header and its bytes) and hands it to the writer when it is
/// full or when the writer asks for it (at each wake-up), so that a message costs the loop a
/// copy of its bytes into memory only it writes, and the hand-over a pair of channel
/// operations per batch.
pub const BATCH_BYTES: usize = 64 << 10;

const KIND_RAW: u8 = 0;
const KIND_EVENT: u8 = 1;
const KIND_POSES: u8 = 2;

/// Messages packed one after the other, and how many.
struct Batch {
    bytes: Vec<u8>,
    messages: u64,
}

impl Batch {
    fn clear(&mut self) {
        self.bytes.clear();
        self.messages = 0;
    }

    fn new(bytes: usize) -> Self {
        Self {
            bytes: Vec::with_capacity(bytes),
            messages: 0,
        }
    }
}

/// The loop's end of the queue.
struct Feed {
    /// The batch being filled, shared with the writer: the writer takes it when it wakes
    /// (a loop that stopped logging does not keep its last messages from the file).
    open: Arc<Mutex<Batch>>,
    /// Full batches to the writer, sent with `open` locked (so that the writer, holding the
    /// lock, finds every batch older than the open one queued).
    full: Sender<Batch>,
    /// Empty batches back from it.
    free: Receiver<Batch>,
    /// The writer thread, to wake it early.
    writer: std::thread::Thread,
    /// Full batches queued from which the loop wakes the writer (half the queue).
    wake_at: usize,
}

/// Severity of an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Something that happened (a support switch).
    Info,
    /// Something that should not have (a fallback, a rejected torque).
    Warning,
    /// The run is over because of it (a fall, a diverged simulation).
    Error,
}

impl Level {
    fn tag(self) -> u16 {
        match self {
            Level::Info => 0,
            Level::Warning => 1,
            Level::Error => 2,
        }
    }

    fn foxglove(tag: u16) -> LogLevel {
        match tag {
            0 => LogLevel::Info,
            1 => LogLevel::Warning,
            _ => LogLevel::Error,
        }
    }
}

/// What was logged.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LogStats {
    /// Messages written.
    pub messages: u64,
    /// File size, bytes.
    pub bytes: u64,
    /// The most messages queued when the writer woke: how far it fell behind the loop
    /// (at most about [`LogbookSpec::queue`]).
    pub max_backlog: u64,
    /// Times the loop had to wait for the writer, the queue being full (each wait is one
    /// message held until a batch came back).
    pub waits: u64,
    /// Messages not logged, the queue being full in a real-time loop ([`Logbook::realtime`]).
    pub dropped: u64,
    /// The log stopped before the end of the run (a write failed: a full disk), if it did.
    pub stopped: Option<Stopped>,
}

/// A log stopped by a failed write ([`LogStats::stopped`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stopped {
    /// Log time (simulated ns) of the last message handed to the file when the write failed.
    pub at_ns: u64,
    /// Log time (simulated ns) of the last message the finished file keeps.
    pub kept_ns: u64,
    /// The OS error of the failed write (`libc::ENOSPC` for a full disk), if it was one.
    pub errno: Option<i32>,
}

impl Stopped {
    /// Why, in words (`No space left on device (os error 28)`).
    pub fn reason(&self) -> String {
        match self.errno {
            Some(e) => std::io::Error::from_raw_os_error(e).to_string(),
            None => "a write failed".into(),
        }
    }
}

/// An MCAP log written by a thread of its own.
pub struct Logbook {
    feed: Option<Feed>,
    handle: Option<JoinHandle<Result<LogStats, LogError>>>,
    topics: Vec<String>,
    path: PathBuf,
    waits: AtomicU64,
    dropped: AtomicU64,
    realtime: AtomicBool,
    /// The writer thread's id (0: none).
    writer_tid: libc::pid_t,
}

impl std::fmt::Debug for Logbook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Logbook")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

fn io(path: &Path, e: impl std::fmt::Display) -> LogError {
    LogError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// Gives the calling thread a nice value 10 above the process's (at most 19; Linux: per
/// thread), so that the writer is always below the loop that feeds it. Failure is harmless:
/// it then runs at the process's priority.
fn lower_priority() {
    // SAFETY: gettid, getpriority and setpriority on the calling thread, no memory involved.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        *libc::__errno_location() = 0;
        let nice = libc::getpriority(libc::PRIO_PROCESS, tid);
        if nice != -1 || *libc::__errno_location() == 0 {
            libc::setpriority(libc::PRIO_PROCESS, tid, (nice + 10).min(19));
        }
    }
}

/// The writer wakes this often (wall clock), asks the loop for the batch it is filling, and
/// writes every batch handed over meanwhile; a loop that fills half the queue wakes it
/// earlier. A loop that logs never makes a system call for a message, and the writer takes a
/// core in short bursts.
const BATCH_EVERY: std::time::Duration = std::time::Duration::from_millis(20);
/// At most this long (wall clock) passes before what was written reaches the file as a
/// finished chunk (or [`CHUNK_BYTES`] end it first). Each chunk stays in the writer's memory
/// until the file is closed, as its entry in the chunk index of MCAP's summary (0.2 kB
/// each), so a log grows its process with the run's length: chunks every 250 ms grew each
/// process of a 10-minute soak by 0.8-1 MB, every 2 s by 180-300 kB (docs/fallback.md, soak).
const FLUSH_AFTER: std::time::Duration = std::time::Duration::from_secs(2);
/// A finished chunk is also committed (the point a full disk ends the file at, `sink`) once
/// this many bytes reached the file since the last commit, or once the log time (simulated)
/// moved on by [`COMMIT_SIM_NS`]: a lockstep run faster than the wall clock loses at most
/// that much of its log to a full disk. In real time both come after [`FLUSH_AFTER`].
const COMMIT_BYTES: u64 = 1 << 20;
/// See [`COMMIT_BYTES`]: 2 s of simulated time, ns.
const COMMIT_SIM_NS: u64 = 2_000_000_000;
/// A chunk ends when its uncompressed messages pass this size: above what the plant logs in
/// [`FLUSH_AFTER`] in real time (1 MB/s), so that chunks end by time there. The writer holds
/// the chunk being built, and its compressed copy, in memory.
const CHUNK_BYTES: usize = 4 << 20;
/// The zstd level of the chunks: -1, the first of zstd's fast levels. On this project's
/// per-period records it compresses 1.5 times as fast as level 1 for a file 2 % larger
/// (benches/logging.rs measures what the log costs the loop).
pub const ZSTD_LEVEL: i32 = -1;

/// The writer thread's work: batches in, the file out.
struct Writer {
    file: file::McapFile<sink::Sink>,
    /// Channel id of each raw topic.
    raw: Vec<u16>,
    events: u16,
    tf: u16,
    links: Vec<String>,
    name: String,
    scratch: Vec<u8>,
    poses: Vec<[f64; 7]>,
    messages: u64,
    /// Log time (ns) of the newest message handed to the file.
    t_last: u64,
}

impl Writer {
    /// Writes the messages of `b`.
    fn batch(&mut self, b: &Batch) -> std::io::Result<()> {
        let bytes = &b.bytes[..];
        let mut at = 0;
        while at + RECORD_HEAD <= bytes.len() {
            let head = &bytes[at..at + RECORD_HEAD];
            let kind = head[0];
            let tag = u16::from_le_bytes([head[2], head[3]]);
            let len = u32::from_le_bytes([head[4], head[5], head[6], head[7]]) as usize;
            let mut t = [0u8; 8];
            t.copy_from_slice(&head[8..16]);
            let time_ns = u64::from_le_bytes(t);
            let body = &bytes[at + RECORD_HEAD..at + RECORD_HEAD + len];
            at += RECORD_HEAD + len;
            self.messages += 1;
            self.t_last = self.t_last.max(time_ns);
            match kind {
                KIND_RAW => {
                    let channel = self.raw[usize::from(tag)];
                    self.file.message(channel, time_ns, body)?;
                }
                KIND_EVENT => {
                    let log = Log {
                        timestamp: Some(stamp(time_ns)),
                        level: Level::foxglove(tag) as i32,
                        message: String::from_utf8_lossy(body).into_owned(),
                        name: self.name.clone(),
                        ..Default::default()
                    };
                    self.scratch.clear();
                    log.encode(&mut self.scratch)
                        .map_err(std::io::Error::other)?;
                    self.file.message(self.events, time_ns, &self.scratch)?;
                }
                _ => {
                    self.poses.clear();
                    for p in body.chunks_exact(56) {
                        let mut pose = [0.0; 7];
                        for (x, b) in pose.iter_mut().zip(p.chunks_exact(8)) {
                            let mut a = [0u8; 8];
                            a.copy_from_slice(b);
                            *x = f64::from_le_bytes(a);
                        }
                        self.poses.push(pose);
                    }
                    self.scratch.clear();
                    frame_transforms(time_ns, &self.poses, &self.links)
                        .encode(&mut self.scratch)
                        .map_err(std::io::Error::other)?;
                    self.file.message(self.tf, time_ns, &self.scratch)?;
                }
            }
        }
        Ok(())
    }
}

impl Logbook {
    /// Creates (truncates) `path` with the channels of `spec` and starts the writer thread.
    pub fn create(path: &Path, spec: LogbookSpec) -> Result<Self, LogError> {
        // A rerun into the same directory replaces its log.
        let file = std::fs::File::create(path).map_err(|e| io(path, e))?;
        let mut tail = sink::Tail::new(file.try_clone().map_err(|e| io(path, e))?);
        let shared = Arc::new(sink::Shared::default());
        let library = format!("biped logbook, wire v{}", common::contract::WIRE_VERSION);
        let mut out = file::McapFile::new(
            sink::Sink::new(file, shared.clone()),
            &library,
            ZSTD_LEVEL,
            CHUNK_BYTES,
        )
        .map_err(|e| io(path, e))?;
        let e = |e| io(path, e);
        let mut raw = Vec::with_capacity(spec.raw.len());
        for t in &spec.raw {
            let schema = out
                .add_schema(&t.type_name, SCHEMA_ENCODING, t.layout.as_bytes())
                .map_err(e)?;
            raw.push(out.add_channel(schema, &t.topic, RAW_ENCODING).map_err(e)?);
        }
        let mut foxglove_channel = |topic: &str, schema: Option<Schema>, encoding: String| {
            let schema = match schema {
                Some(s) => out.add_schema(&s.name, &s.encoding, &s.data)?,
                None => 0,
            };
            out.add_channel(schema, topic, &encoding)
        };
        let events = foxglove_channel("/events", Log::get_schema(), Log::get_message_encoding())
            .map_err(e)?;
        let tf = foxglove_channel(
            "/tf",
            FrameTransforms::get_schema(),
            FrameTransforms::get_message_encoding(),
        )
        .map_err(e)?;
        if let Some(urdf) = &spec.urdf {
            out.attach("robot.urdf", "application/xml", urdf.as_bytes())
                .map_err(e)?;
            let (name, encoding, data) = ROBOT_DESCRIPTION_SCHEMA;
            let schema = out.add_schema(name, encoding, data).map_err(e)?;
            let desc = out
                .add_channel(schema, "/robot_description", "json")
                .map_err(e)?;
            out.message(desc, 0, robot_description(urdf).as_bytes())
                .map_err(e)?;
        }
        if !spec.metadata.is_empty() {
            out.metadata("run", &spec.metadata).map_err(e)?;
        }
        let topics = spec.raw.iter().map(|t| t.topic.clone()).collect();
        // The queue: `queue` largest messages' bytes in batches of at most BATCH_BYTES, at
        // least 4 of them (the open one, the writer's spare, two in flight).
        let bytes = spec.queue.max(1) * ENTRY_BYTES;
        let batch_bytes = (bytes / 4).clamp(RECORD_HEAD + RAW_MAX, BATCH_BYTES);
        let batches = bytes.div_ceil(batch_bytes).max(4);
        let (full_tx, full_rx) = bounded::<Batch>(batches);
        let (free_tx, free_rx) = bounded::<Batch>(batches);
        for _ in 2..batches {
            let _ = free_tx.send(Batch::new(batch_bytes));
        }
        let open = Arc::new(Mutex::new(Batch::new(batch_bytes)));
        let shared_open = open.clone();
        let mut spare = Some(Batch::new(batch_bytes));
        let mut w = Writer {
            file: out,
            raw,
            events,
            tf,
            links: spec.links.clone(),
            name: spec.name.clone(),
            scratch: Vec::new(),
            poses: Vec::new(),
            messages: 0,
            t_last: 0,
        };
        let file = path.to_path_buf();
        let (tid_tx, tid_rx) = bounded::<libc::pid_t>(1);
        let handle = std::thread::Builder::new()
            .name("logbook".into())
            .spawn(move || {
                // SAFETY: gettid on the calling thread, no memory involved.
                let _ = tid_tx.send(unsafe { libc::syscall(libc::SYS_gettid) } as libc::pid_t);
                // Below the loop that feeds it: a logger never takes a core from the loop (the
                // queue holds what it has not written yet).
                lower_priority();
                let name = w.name.clone();
                let mut max_backlog = 0u64;
                let (mut pending, mut flushed) = (0u64, std::time::Instant::now());
                // Log time (ns) of the newest message in a committed chunk.
                let mut t_kept = 0u64;
                let mut stopped = None;
                // A write that failed other than in the file (the compressor).
                let mut broken: Option<std::io::Error> = None;
                // What was written before the first message (header, attachment, metadata)
                // is the first commit.
                if let Err(e) = w.file.flush() {
                    broken = Some(e);
                }
                // A commit the disk has no room to reserve the end of.
                let mut no_room = tail.commit(shared.pos()).err().map(|e| e.0);
                let mut open = no_room.is_none() && shared.failure().is_none() && broken.is_none();
                let mut got = std::collections::VecDeque::with_capacity(batches);
                while open {
                    // Every full batch and, with the loop's lock, the open one after them.
                    let take = |got: &mut std::collections::VecDeque<Batch>| loop {
                        match full_rx.try_recv() {
                            Ok(b) => got.push_back(b),
                            Err(TryRecvError::Empty) => return true,
                            Err(TryRecvError::Disconnected) => return false,
                        }
                    };
                    match shared_open.try_lock() {
                        Ok(mut o) => {
                            open = take(&mut got);
                            if o.messages > 0 {
                                if let Some(s) = spare.take() {
                                    got.push_back(std::mem::replace(&mut *o, s));
                                }
                            }
                        }
                        // The loop holds it (perhaps waiting for an empty batch): the full
                        // ones only.
                        Err(_) => open = take(&mut got),
                    }
                    let mut backlog = 0;
                    // After every batch (a writer behind by many takes several at once), and
                    // once with none (a quiet loop): what was logged reaches the file (a
                    // finished chunk) every FLUSH_AFTER, so a killed process leaves a readable
                    // log, and is committed by bytes and by simulated time, so a full disk
                    // loses at most COMMIT_SIM_NS of it.
                    let mut taken = false;
                    while !taken {
                        match got.pop_front() {
                            Some(mut b) => {
                                backlog += b.messages;
                                pending += b.messages;
                                let r = w.batch(&b);
                                b.clear();
                                if spare.is_none() {
                                    spare = Some(b);
                                } else {
                                    let _ = free_tx.try_send(b);
                                }
                                if let Err(e) = r {
                                    broken = Some(e);
                                    break;
                                }
                            }
                            None => taken = true,
                        }
                        let due = flushed.elapsed() >= FLUSH_AFTER
                            || shared.pos().saturating_sub(tail.committed) >= COMMIT_BYTES
                            || w.t_last.saturating_sub(t_kept) >= COMMIT_SIM_NS;
                        if open && pending > 0 && due {
                            if let Err(e) = w.file.flush() {
                                broken = Some(e);
                                break;
                            }
                            if shared.failure().is_none() {
                                match tail.commit(shared.pos()) {
                                    Ok(()) => t_kept = w.t_last,
                                    Err(e) => no_room = Some(e.0),
                                }
                            }
                            (pending, flushed) = (0, std::time::Instant::now());
                            if no_room.is_some() {
                                break;
                            }
                        }
                    }
                    max_backlog = max_backlog.max(backlog);
                    if broken.is_some() {
                        break;
                    }
                    if shared.failure().is_some() || no_room.is_some() {
                        break;
                    }
                    if open {
                        // Woken early by a loop that filled half the queue, or at its end.
                        std::thread::park_timeout(BATCH_EVERY);
                    }
                }
                // The loop's messages from now on are not logged (a closed queue).
                drop(full_rx);
                drop(free_tx);
                if shared.failure().is_none() && no_room.is_none() && broken.is_none() {
                    if let Err(e) = w.file.close() {
                        broken = Some(e);
                    }
                }
                let failure = shared
                    .failure()
                    .or_else(|| no_room.map(|e| (e.to_string(), e.raw_os_error())))
                    .or_else(|| broken.map(|e| (e.to_string(), e.raw_os_error())));
                let t_last = w.t_last;
                if let Some((text, errno)) = failure {
                    let kept = match tail.finish_at_commit() {
                        Ok(end) => format!(
                            "the file keeps what was logged up to t = {:.3} s ({end} bytes, \
                             a valid MCAP file)",
                            t_kept as f64 * 1e-9
                        ),
                        Err(e) => format!("its end could not be written ({e}): it may not read"),
                    };
                    eprintln!(
                        "{name}: log {} stopped at t = {:.3} s: {text}; {kept}; the run goes on \
                         without it",
                        file.display(),
                        t_last as f64 * 1e-9
                    );
                    stopped = Some(Stopped {
                        at_ns: t_last,
                        kept_ns: t_kept,
                        errno,
                    });
                } else {
                    tail.release(shared.pos());
                }
                let bytes = std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0);
                Ok(LogStats {
                    messages: w.messages,
                    bytes,
                    max_backlog,
                    stopped,
                    ..LogStats::default()
                })
            })
            .map_err(|e| io(path, e))?;
        let feed = Feed {
            open,
            full: full_tx,
            free: free_rx,
            writer: handle.thread().clone(),
            wake_at: batches.div_ceil(2),
        };
        Ok(Self {
            feed: Some(feed),
            handle: Some(handle),
            topics,
            path: path.to_path_buf(),
            waits: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            realtime: AtomicBool::new(false),
            writer_tid: tid_rx.recv().unwrap_or(0),
        })
    }

    /// A logbook that writes nothing (a process whose log is switched off): every call is a
    /// no-op and [`finish`](Self::finish) reports nothing written.
    pub fn off() -> Self {
        Self {
            feed: None,
            handle: None,
            topics: vec![],
            path: PathBuf::new(),
            waits: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            realtime: AtomicBool::new(false),
            writer_tid: 0,
        }
    }

    /// The loop that feeds this logbook runs in real time from now on: a full queue drops the
    /// message (counted, [`LogStats::dropped`]) instead of making the loop wait for a thread of
    /// lower priority, and the writer asks for SCHED_FIFO 1, above every ordinary process (a
    /// loaded machine does not starve it) and below every loop. Returns what the writer got.
    pub fn realtime(&self) -> String {
        if !self.is_on() || self.writer_tid == 0 {
            return "no log".into();
        }
        self.realtime.store(true, Ordering::Relaxed);
        let param = libc::sched_param { sched_priority: 1 };
        // SAFETY: sched_setscheduler on the writer thread's id with a valid parameter.
        match unsafe { libc::sched_setscheduler(self.writer_tid, libc::SCHED_FIFO, &param) } {
            0 => "writer at SCHED_FIFO 1".into(),
            _ => format!(
                "writer at its own priority (SCHED_FIFO 1 refused: {})",
                std::io::Error::last_os_error()
            ),
        }
    }

    /// Whether it writes a file (not [`off`](Self::off)).
    pub fn is_on(&self) -> bool {
        self.feed.is_some()
    }

    /// The file (empty when [`off`](Self::off)).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Logs the bytes of a message on raw channel `topic` at `time_ns` (simulated ns).
    pub fn raw(&self, topic: usize, time_ns: u64, bytes: &[u8]) -> Result<(), LogError> {
        if !self.is_on() {
            return Ok(());
        }
        if bytes.len() > RAW_MAX || topic >= self.topics.len() {
            return Err(LogError::TooLarge {
                topic: self.topics.get(topic).cloned().unwrap_or_default(),
                len: bytes.len(),
            });
        }
        self.push(KIND_RAW, topic as u16, time_ns, bytes.len(), |b| {
            b.extend_from_slice(bytes)
        });
        Ok(())
    }

    /// Logs a wire message on raw channel `topic`.
    pub fn message<M: common::contract::Described + Copy>(
        &self,
        topic: usize,
        time_ns: u64,
        m: &M,
    ) -> Result<(), LogError> {
        self.raw(topic, time_ns, common::contract::as_bytes(m))
    }

    /// Logs an event.
    pub fn event(&self, time_ns: u64, level: Level, text: impl Into<String>) {
        let text = text.into();
        self.push(KIND_EVENT, level.tag(), time_ns, text.len(), |b| {
            b.extend_from_slice(text.as_bytes())
        });
    }

    /// Logs the world poses of the spec's links, each `[x, y, z, qw, qx, qy, qz]` (m; unit
    /// quaternion).
    pub fn poses(&self, time_ns: u64, poses: Vec<[f64; 7]>) {
        self.push(KIND_POSES, 0, time_ns, 56 * poses.len(), |b| {
            for x in poses.iter().flatten() {
                b.extend_from_slice(&x.to_le_bytes());
            }
        });
    }

    /// Packs a message (its header, then `len` bytes `fill` appends) into the open batch,
    /// handing the batch over first if the message does not fit.
    fn push(&self, kind: u8, tag: u16, time_ns: u64, len: usize, fill: impl FnOnce(&mut Vec<u8>)) {
        let Some(f) = &self.feed else { return };
        let mut open = f.open.lock().unwrap_or_else(|e| e.into_inner());
        let need = RECORD_HEAD + len;
        if !open.bytes.is_empty()
            && open.bytes.len() + need > open.bytes.capacity()
            && !self.hand_over(f, &mut open)
        {
            self.dropped.fetch_add(1, Ordering::Relaxed);
            return;
        }
        let mut head = [0u8; RECORD_HEAD];
        head[0] = kind;
        head[2..4].copy_from_slice(&tag.to_le_bytes());
        head[4..8].copy_from_slice(&(len as u32).to_le_bytes());
        head[8..16].copy_from_slice(&time_ns.to_le_bytes());
        open.bytes.extend_from_slice(&head);
        fill(&mut open.bytes);
        open.messages += 1;
    }

    /// Hands the open batch to the writer for an empty one. Without an empty batch, waits
    /// for one (or, in real time, returns false: the message is dropped). A writer that
    /// stopped (a full disk) takes no more: the open batch is emptied and its messages are
    /// not logged.
    fn hand_over(&self, f: &Feed, open: &mut Batch) -> bool {
        let fresh = match f.free.try_recv() {
            Ok(b) => b,
            // In real time the writer (SCHED_FIFO) is never woken by the loop: a wake-up is a
            // system call in the loop, and the queue holds a second of logging.
            Err(TryRecvError::Empty) if self.realtime.load(Ordering::Relaxed) => return false,
            Err(TryRecvError::Empty) => {
                f.writer.unpark();
                self.waits.fetch_add(1, Ordering::Relaxed);
                match f.free.recv() {
                    Ok(b) => b,
                    Err(_) => {
                        open.clear();
                        return true;
                    }
                }
            }
            Err(TryRecvError::Disconnected) => {
                open.clear();
                return true;
            }
        };
        let full = std::mem::replace(open, fresh);
        let _ = f.full.try_send(full);
        if f.full.len() >= f.wake_at && !self.realtime.load(Ordering::Relaxed) {
            f.writer.unpark();
        }
        true
    }

    /// Writes what is queued, closes the file and reports what was written.
    pub fn finish(mut self) -> Result<LogStats, LogError> {
        self.close()
    }

    fn close(&mut self) -> Result<LogStats, LogError> {
        if let Some(f) = self.feed.take() {
            {
                let mut open = f.open.lock().unwrap_or_else(|e| e.into_inner());
                if open.messages > 0 {
                    let last = std::mem::replace(&mut *open, Batch::new(0));
                    let _ = f.full.try_send(last);
                }
            }
            drop(f.full);
            f.writer.unpark();
        }
        let stats = match self.handle.take() {
            Some(h) => h
                .join()
                .map_err(|_| io(&self.path, "the log writer panicked"))??,
            None => LogStats::default(),
        };
        Ok(LogStats {
            waits: self.waits.load(Ordering::Relaxed),
            dropped: self.dropped.load(Ordering::Relaxed),
            ..stats
        })
    }
}

impl Drop for Logbook {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

/// The schema of [`robot_description_channel`]: name, encoding, data.
const ROBOT_DESCRIPTION_SCHEMA: (&str, &str, &[u8]) = (
    "robot_description",
    "jsonschema",
    br#"{"type":"object","properties":{"urdf":{"type":"string"}}}"#,
);

/// The `/robot_description` channel of `ctx`: JSON `{"urdf": "<robot>…"}`, the robot model
/// Foxglove's 3-D panel draws the `/tf` frames with.
pub fn robot_description_channel(
    ctx: &Arc<Context>,
) -> Result<Arc<foxglove::RawChannel>, foxglove::FoxgloveError> {
    ctx.channel_builder("/robot_description")
        .message_encoding("json")
        .schema(Schema::new(
            ROBOT_DESCRIPTION_SCHEMA.0,
            ROBOT_DESCRIPTION_SCHEMA.1,
            ROBOT_DESCRIPTION_SCHEMA.2.to_vec(),
        ))
        .build_raw()
}

/// The message of [`robot_description_channel`] for `urdf`.
pub fn robot_description(urdf: &str) -> String {
    serde_json::json!({ "urdf": urdf }).to_string()
}

/// The `/tf` message at `time_ns`: `world` → link `links[i]` at `poses[i]`, each
/// `[x, y, z, qw, qx, qy, qz]` (m; unit quaternion).
pub fn frame_transforms(time_ns: u64, poses: &[[f64; 7]], links: &[String]) -> FrameTransforms {
    FrameTransforms {
        transforms: poses
            .iter()
            .zip(links)
            .map(|(p, name)| FrameTransform {
                timestamp: Some(stamp(time_ns)),
                parent_frame_id: "world".into(),
                child_frame_id: name.clone(),
                translation: Some(Vector3 {
                    x: p[0],
                    y: p[1],
                    z: p[2],
                }),
                rotation: Some(Quaternion {
                    w: p[3],
                    x: p[4],
                    y: p[5],
                    z: p[6],
                }),
            })
            .collect(),
    }
}

/// Log time `ns` as a Foxglove timestamp.
pub fn stamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

/// Simulated time `t` s as log-time ns.
pub fn time_ns(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

/// A log file read back: its messages, in file order.
#[derive(Debug, Default)]
pub struct Recording {
    /// (topic, log time ns, data) of every message.
    pub messages: Vec<(Arc<str>, u64, Vec<u8>)>,
    /// The run's metadata.
    pub metadata: BTreeMap<String, String>,
    /// The file ends before its footer (its writer was killed or is still writing): the
    /// messages are those of the chunks written until then.
    pub truncated: bool,
}

impl Recording {
    /// Reads `path`. A file cut short (its writer killed, or still writing) is read up to its
    /// last complete chunk and marked [`truncated`](Self::truncated); a file ended early by a
    /// full disk (a footer without summary section) is complete, its metadata read from its
    /// records in order; a file that is damaged elsewhere is an error.
    pub fn read(path: &Path) -> Result<Self, LogError> {
        let bytes = std::fs::read(path).map_err(|e| io(path, e))?;
        let mut messages = Vec::new();
        let mut names: BTreeMap<String, Arc<str>> = BTreeMap::new();
        // A complete file ends in the magic after its footer; one without it was cut short, and
        // its last chunk may be half written (the writer patches a chunk's header when it
        // finishes it), so reading stops at the first record that does not parse.
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(io(path, "not an MCAP file (no MCAP magic at its start)"));
        }
        let complete = bytes.len() > 16 && bytes.ends_with(mcap::MAGIC);
        let mut truncated = !complete;
        for m in mcap::MessageStream::new(&bytes).map_err(|e| io(path, e))? {
            let m = match m {
                Ok(m) => m,
                Err(_) if !complete => break,
                Err(mcap::McapError::UnexpectedEof) => {
                    truncated = true;
                    break;
                }
                Err(e) => return Err(io(path, e)),
            };
            let topic = names
                .entry(m.channel.topic.clone())
                .or_insert_with(|| Arc::from(m.channel.topic.as_str()))
                .clone();
            messages.push((topic, m.log_time, m.data.into_owned()));
        }
        let mut metadata = BTreeMap::new();
        match mcap::Summary::read(&bytes) {
            Ok(Some(summary)) => {
                for idx in &summary.metadata_indexes {
                    if let Ok(md) = mcap::read::metadata(&bytes, idx) {
                        metadata.extend(md.metadata);
                    }
                }
            }
            // No summary (a file cut short, or ended by a full disk): the metadata records
            // are found by reading the file's records in order.
            _ => {
                if let Ok(records) = mcap::read::LinearReader::new_with_options(
                    &bytes,
                    mcap::read::Options::IgnoreEndMagic.into(),
                ) {
                    for r in records {
                        match r {
                            Ok(mcap::records::Record::Metadata(md)) => metadata.extend(md.metadata),
                            Ok(_) => {}
                            Err(_) => break,
                        }
                    }
                }
            }
        }
        Ok(Self {
            messages,
            metadata,
            truncated,
        })
    }

    /// The payloads on `topic`, in order.
    pub fn topic<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = (u64, &'a [u8])> + 'a {
        self.messages
            .iter()
            .filter(move |(t, _, _)| &**t == topic)
            .map(|(_, time, d)| (*time, d.as_slice()))
    }

    /// The wire messages `M` on `topic`, in order (payloads of another length skipped).
    pub fn messages<'a, M: common::contract::Described + Copy + Default + 'a>(
        &'a self,
        topic: &'a str,
    ) -> impl Iterator<Item = M> + 'a {
        self.topic(topic)
            .filter_map(|(_, d)| common::contract::from_bytes::<M>(d))
    }
}
