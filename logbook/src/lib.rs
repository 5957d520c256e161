//! Run logs as MCAP, the log format Foxglove, PlotJuggler and rerun open.
//!
//! A [`Logbook`] is fed by the process loop over a queue and written by a thread of its own
//! (through the `foxglove` SDK's MCAP writer, zstd-compressed chunks), so logging does not
//! block the loop. The queue is of a fixed size, allocated at the start
//! ([`LogbookSpec::queue`]): a writer falling behind costs no memory, and a loop that finds it
//! full waits, or in real time ([`Logbook::realtime`]) drops the message (both counted). It
//! flushes as it goes and is finished on every exit path, so what was logged up to a failure
//! is kept. Three kinds of channel:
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

mod sink;

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::thread::JoinHandle;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use crossbeam_channel::{bounded, Sender, TryRecvError, TrySendError};
use foxglove::messages::log::Level as LogLevel;
use foxglove::messages::{FrameTransform, FrameTransforms, Log, Quaternion, Timestamp, Vector3};
use foxglove::{Context, McapCompression, McapWriteOptions, PartialMetadata, Schema};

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
    /// on, [`ENTRY_BYTES`] an entry, so that a writer falling behind costs no memory. A loop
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

/// Bytes an entry of the queue takes ([`LogbookSpec::queue`]).
pub const ENTRY_BYTES: usize = std::mem::size_of::<Entry>();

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

// The raw payload travels inline: a control loop logging a message never allocates.
#[allow(clippy::large_enum_variant)]
enum Entry {
    Raw {
        topic: usize,
        time_ns: u64,
        len: u16,
        data: [u8; RAW_MAX],
    },
    Event {
        time_ns: u64,
        level: Level,
        text: String,
    },
    Poses {
        time_ns: u64,
        poses: Vec<[f64; 7]>,
    },
}

/// What was logged.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LogStats {
    /// Messages written.
    pub messages: u64,
    /// File size, bytes.
    pub bytes: u64,
    /// The most messages queued when the writer woke: how far it fell behind the loop
    /// (at most [`LogbookSpec::queue`]).
    pub max_backlog: u64,
    /// Messages the loop had to wait to queue, the queue being full.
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
    tx: Option<Sender<Entry>>,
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

/// Gives the calling thread nice 10 (Linux: per thread). Failure is harmless: it then runs at
/// the process's priority.
fn lower_priority() {
    // SAFETY: gettid and setpriority on the calling thread, no memory involved.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, 10);
    }
}

/// The writer wakes this often (wall clock) and writes everything queued meanwhile: a loop
/// that logs never wakes it (no system call per message), and it takes a core in short
/// bursts instead of once per message.
const BATCH_EVERY: std::time::Duration = std::time::Duration::from_millis(20);
/// At most this long (wall clock) passes before what was written reaches the file as a
/// finished chunk (or [`CHUNK_BYTES`] end it first). Each chunk stays in the writer's memory
/// until the file is closed, as its entry in the chunk index of MCAP's summary (kept by the
/// `mcap` writer: a map of message-index offsets and a slot of a vector that doubles, 0.23 kB
/// live, more of the writer's heap with the allocator's fragmentation), so a log grows its
/// process with the run's length: chunks every 250 ms grew each process of a 10-minute soak
/// by 0.8-1 MB, every 2 s by 180-300 kB (docs/fallback.md, soak).
const FLUSH_AFTER: std::time::Duration = std::time::Duration::from_secs(2);
/// A finished chunk is also committed (the point a full disk ends the file at, `sink`) once
/// this many bytes reached the file since the last commit, or once the log time (simulated)
/// moved on by [`COMMIT_SIM_NS`]: a lockstep run faster than the wall clock loses at most
/// that much of its log to a full disk. In real time both come after [`FLUSH_AFTER`].
const COMMIT_BYTES: u64 = 1 << 20;
/// See [`COMMIT_BYTES`]: 2 s of simulated time, ns.
const COMMIT_SIM_NS: u64 = 2_000_000_000;
/// A chunk ends when its uncompressed messages pass this size: above what the plant logs in
/// [`FLUSH_AFTER`] in real time (1 MB/s), so that chunks end by time there.
const CHUNK_BYTES: u64 = 4 << 20;

impl Logbook {
    /// Creates (truncates) `path` with the channels of `spec` and starts the writer thread.
    pub fn create(path: &Path, spec: LogbookSpec) -> Result<Self, LogError> {
        let ctx = Context::new();
        // zstd at level 1 on the writer's own thread (no compression workers): on a 2-core
        // machine the loop and its peers keep the cores (benches/logging.rs measures it).
        let options = McapWriteOptions::new()
            .compression(Some(McapCompression::Zstd))
            .compression_level(1)
            .compression_threads(0)
            .chunk_size(Some(CHUNK_BYTES))
            .library(format!(
                "biped logbook, wire v{}",
                common::contract::WIRE_VERSION
            ));
        // A rerun into the same directory replaces its log (the SDK's own file constructor
        // refuses a file that exists).
        let file = std::fs::File::create(path).map_err(|e| io(path, e))?;
        let mut tail = sink::Tail::new(file.try_clone().map_err(|e| io(path, e))?);
        let shared = Arc::new(sink::Shared::default());
        let writer = ctx
            .mcap_writer_with_options(options)
            .create(sink::Sink::new(file, shared.clone()))
            .map_err(|e| io(path, e))?;
        let raw: Vec<_> = spec
            .raw
            .iter()
            .map(|t| {
                ctx.channel_builder(t.topic.clone())
                    .message_encoding(RAW_ENCODING)
                    .schema(Schema::new(
                        t.type_name.clone(),
                        SCHEMA_ENCODING,
                        t.layout.clone().into_bytes(),
                    ))
                    .build_raw()
                    .map_err(|e| io(path, e))
            })
            .collect::<Result<_, _>>()?;
        let events = ctx.channel_builder("/events").build::<Log>();
        let tf = ctx.channel_builder("/tf").build::<FrameTransforms>();
        if let Some(urdf) = &spec.urdf {
            writer
                .attach(&foxglove::McapAttachment {
                    log_time: 0,
                    create_time: 0,
                    name: "robot.urdf".into(),
                    media_type: "application/xml".into(),
                    data: Cow::Borrowed(urdf.as_bytes()),
                })
                .map_err(|e| io(path, e))?;
            let desc = robot_description_channel(&ctx).map_err(|e| io(path, e))?;
            let body = robot_description(urdf);
            desc.log_with_meta(body.as_bytes(), PartialMetadata::with_log_time(0));
        }
        if !spec.metadata.is_empty() {
            writer
                .write_metadata("run", spec.metadata.clone())
                .map_err(|e| io(path, e))?;
        }
        let topics = spec.raw.iter().map(|t| t.topic.clone()).collect();
        let links = spec.links.clone();
        let name = spec.name.clone();
        let queue = spec.queue.max(1);
        let (tx, rx) = bounded::<Entry>(queue);
        let file = path.to_path_buf();
        let (tid_tx, tid_rx) = bounded::<libc::pid_t>(1);
        let handle = std::thread::Builder::new()
            .name("logbook".into())
            .spawn(move || {
                // SAFETY: gettid on the calling thread, no memory involved.
                let _ = tid_tx.send(unsafe { libc::syscall(libc::SYS_gettid) } as libc::pid_t);
                // The channels log only while their context lives.
                let _ctx = ctx;
                // Below the loop that feeds it: a logger never takes a core from the loop (the
                // queue holds what it has not written yet).
                lower_priority();
                let write = |e: Entry| match e {
                    Entry::Raw {
                        topic,
                        time_ns,
                        len,
                        data,
                    } => raw[topic].log_with_meta(
                        &data[..usize::from(len)],
                        PartialMetadata::with_log_time(time_ns),
                    ),
                    Entry::Event {
                        time_ns,
                        level,
                        text,
                    } => events.log_with_meta(
                        &Log {
                            timestamp: Some(stamp(time_ns)),
                            level: match level {
                                Level::Info => LogLevel::Info,
                                Level::Warning => LogLevel::Warning,
                                Level::Error => LogLevel::Error,
                            } as i32,
                            message: text,
                            name: name.clone(),
                            ..Default::default()
                        },
                        PartialMetadata::with_log_time(time_ns),
                    ),
                    Entry::Poses { time_ns, poses } => tf.log_with_meta(
                        &frame_transforms(time_ns, &poses, &links),
                        PartialMetadata::with_log_time(time_ns),
                    ),
                };
                let (mut messages, mut max_backlog) = (0u64, 0u64);
                let (mut pending, mut flushed) = (0u64, std::time::Instant::now());
                // Log times (ns) of the newest message handed to the file, and of the newest
                // in a committed chunk.
                let (mut t_last, mut t_kept) = (0u64, 0u64);
                let mut stopped = None;
                // What was written before the first message (header, attachment, metadata)
                // is the first commit.
                writer.flush().map_err(|e| io(&file, e))?;
                // A commit the disk has no room to reserve the end of.
                let mut no_room = tail.commit(shared.pos()).err().map(|e| e.0);
                let mut open = no_room.is_none() && shared.failure().is_none();
                // A batch is at most a queue's worth: a loop that refills the queue as fast as
                // it is written (in-process, faster than real time) still gets its chunks
                // committed. A batch cut short is followed by the next at once.
                let (batch, mut cut) = (queue, false);
                while open {
                    if !cut {
                        std::thread::sleep(BATCH_EVERY);
                    }
                    cut = false;
                    max_backlog = max_backlog.max(rx.len() as u64);
                    let mut taken = 0;
                    loop {
                        if taken == batch {
                            cut = true;
                            break;
                        }
                        taken += 1;
                        let e = match rx.try_recv() {
                            Ok(e) => e,
                            Err(TryRecvError::Empty) => break,
                            Err(TryRecvError::Disconnected) => {
                                open = false;
                                break;
                            }
                        };
                        messages += 1;
                        pending += 1;
                        t_last = t_last.max(entry_time(&e));
                        write(e);
                    }
                    // What was logged reaches the file (a finished chunk) every FLUSH_AFTER,
                    // so a killed process leaves a readable log.
                    let due = flushed.elapsed() >= FLUSH_AFTER
                        || shared.pos().saturating_sub(tail.committed) >= COMMIT_BYTES
                        || t_last.saturating_sub(t_kept) >= COMMIT_SIM_NS;
                    if open && pending > 0 && due {
                        writer.flush().map_err(|e| io(&file, e))?;
                        if shared.failure().is_none() {
                            match tail.commit(shared.pos()) {
                                Ok(()) => t_kept = t_last,
                                Err(e) => no_room = Some(e.0),
                            }
                        }
                        (pending, flushed) = (0, std::time::Instant::now());
                    }
                    if shared.failure().is_some() || no_room.is_some() {
                        break;
                    }
                }
                // The loop's messages from now on are not logged (a closed queue).
                drop(rx);
                if shared.failure().is_none() && no_room.is_none() {
                    writer.close().map_err(|e| io(&file, e))?;
                }
                let failure = shared
                    .failure()
                    .or_else(|| no_room.map(|e| (e.to_string(), e.raw_os_error())));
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
                    messages,
                    bytes,
                    max_backlog,
                    stopped,
                    ..LogStats::default()
                })
            })
            .map_err(|e| io(path, e))?;
        Ok(Self {
            tx: Some(tx),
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
            tx: None,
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
        self.tx.is_some()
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
        if bytes.len() > RAW_MAX {
            return Err(LogError::TooLarge {
                topic: self.topics.get(topic).cloned().unwrap_or_default(),
                len: bytes.len(),
            });
        }
        let mut data = [0u8; RAW_MAX];
        data[..bytes.len()].copy_from_slice(bytes);
        self.send(Entry::Raw {
            topic,
            time_ns,
            len: bytes.len() as u16,
            data,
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
        self.send(Entry::Event {
            time_ns,
            level,
            text: text.into(),
        });
    }

    /// Logs the world poses of the spec's links, each `[x, y, z, qw, qx, qy, qz]` (m; unit
    /// quaternion).
    pub fn poses(&self, time_ns: u64, poses: Vec<[f64; 7]>) {
        self.send(Entry::Poses { time_ns, poses });
    }

    fn send(&self, e: Entry) {
        if let Some(tx) = &self.tx {
            // A writer that stopped on an error reports it from `finish`.
            if let Err(TrySendError::Full(e)) = tx.try_send(e) {
                if self.realtime.load(Ordering::Relaxed) {
                    self.dropped.fetch_add(1, Ordering::Relaxed);
                } else {
                    self.waits.fetch_add(1, Ordering::Relaxed);
                    let _ = tx.send(e);
                }
            }
        }
    }

    /// Writes what is queued, closes the file and reports what was written.
    pub fn finish(mut self) -> Result<LogStats, LogError> {
        self.close()
    }

    fn close(&mut self) -> Result<LogStats, LogError> {
        drop(self.tx.take());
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

/// The log time of a queued message, ns.
fn entry_time(e: &Entry) -> u64 {
    match e {
        Entry::Raw { time_ns, .. }
        | Entry::Event { time_ns, .. }
        | Entry::Poses { time_ns, .. } => *time_ns,
    }
}

/// The `/robot_description` channel of `ctx`: JSON `{"urdf": "<robot>…"}`, the robot model
/// Foxglove's 3-D panel draws the `/tf` frames with.
pub fn robot_description_channel(
    ctx: &Arc<Context>,
) -> Result<Arc<foxglove::RawChannel>, foxglove::FoxgloveError> {
    ctx.channel_builder("/robot_description")
        .message_encoding("json")
        .schema(Schema::new(
            "robot_description",
            "jsonschema",
            br#"{"type":"object","properties":{"urdf":{"type":"string"}}}"#.to_vec(),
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
