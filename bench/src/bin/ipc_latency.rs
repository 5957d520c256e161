//! IPC round-trip latency, in one run, between two real processes (this binary re-executes
//! itself as the child with `--role`), with the same payload sizes in every case:
//! `size_of::<PlantState>()` (424 B) there, `size_of::<TorqueCmd>()` (184 B) back.
//!
//! Cases:
//! - `floor`: an atomic sequence flag plus the payload bytes in a shared `mmap` of a
//!   `/dev/shm` file, both sides spinning: the physical floor (cache-line transfers).
//! - `iceoryx2 bare`: iceoryx2 0.10 publish-subscribe on raw byte arrays, no wrapper,
//!   with the settings of iceoryx2's own benchmark (history 0, buffer 1, safe overflow);
//!   busy-poll, and event-woken (Notifier/Listener). The sender writes the whole payload
//!   and the receiver copies the whole payload out, exactly the data work `common::ipc`
//!   does, so the ratio isolates the wrapper (Qos, stamps, notifier, wait loop).
//! - `ours`: `common::ipc` with the real `PlantState` → `TorqueCmd`; busy-poll, blocking
//!   (event-woken) and hybrid (spin, then block).
//! - `unix socket`: a `std::os::unix::net::UnixStream` ping-pong (blocking reads).
//!
//! Both processes are pinned to different cores unless `--no-pin`. Prints a table of
//! p50/p90/p99/p99.9/max in µs, the ratios the issue asks for, and the `/dev/shm` and
//! iceoryx2 directory listings before/after (nothing may be left behind).

use std::collections::BTreeSet;
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::{Parser, ValueEnum};
use common::ipc::{self, Ipc, Participant, WaitStrategy};
use common::msg::{state_flags, PlantState, TorqueCmd};
use common::service::Domain;
use hdrhistogram::Histogram;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;

const PING: usize = core::mem::size_of::<PlantState>();
const PONG: usize = core::mem::size_of::<TorqueCmd>();
const STOP: u64 = u64::MAX;
/// A child that hears nothing for this long assumes the parent is gone and exits.
const CHILD_IDLE: Duration = Duration::from_secs(10);

#[derive(Parser, Debug)]
#[command(about = "Cross-process IPC round-trip latency (see module docs)")]
struct Args {
    /// Measured round trips per case.
    #[arg(long, default_value_t = 100_000)]
    iters: u64,
    /// Unrecorded round trips before measuring.
    #[arg(long, default_value_t = 5_000)]
    warmup: u64,
    /// Spin time of the hybrid strategy, µs.
    #[arg(long, default_value_t = 50)]
    hybrid_spin_us: u64,
    /// Run only these cases (comma separated), e.g. `--only bare-busy,ours-busy`.
    #[arg(long, value_enum, value_delimiter = ',')]
    only: Vec<Case>,
    /// Do not pin parent and child to different cores.
    #[arg(long)]
    no_pin: bool,
    /// Internal: run as the child of a case.
    #[arg(long, value_enum, hide = true)]
    role: Option<Case>,
    /// Internal: the child's rendezvous (domain, socket or shm path).
    #[arg(long, hide = true)]
    peer: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Case {
    Floor,
    BareBusy,
    BareEvent,
    OursBusy,
    OursEvent,
    OursHybrid,
    Unix,
}

impl Case {
    fn label(self) -> &'static str {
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

    fn role(self) -> &'static str {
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

fn main() -> Result<()> {
    let args = Args::parse();
    iceoryx2::prelude::set_log_level(LogLevel::Error);
    match args.role {
        Some(case) => {
            let peer = args
                .peer
                .clone()
                .context("--peer is required with --role")?;
            if !args.no_pin {
                pin_to_core(1);
            }
            run_child(case, &peer, &args)
        }
        None => run_parent(&args),
    }
}

// ---------------------------------------------------------------- parent

struct Row {
    case: Case,
    hist: Histogram<u64>,
}

fn run_parent(args: &Args) -> Result<()> {
    if !args.no_pin {
        pin_to_core(0);
    }
    let before = resource_listing();
    println!(
        "ipc-latency: {} round trips per case (+{} warm-up), payload {PING} B out / {PONG} B back, {}",
        args.iters,
        args.warmup,
        if args.no_pin {
            "unpinned".to_owned()
        } else {
            "parent on core 0, child on core 1".to_owned()
        }
    );
    let cases = [
        Case::Floor,
        Case::BareBusy,
        Case::OursBusy,
        Case::BareEvent,
        Case::OursEvent,
        Case::OursHybrid,
        Case::Unix,
    ];
    let mut rows = Vec::new();
    for case in cases
        .into_iter()
        .filter(|c| args.only.is_empty() || args.only.contains(c))
    {
        let hist = run_case(case, args).with_context(|| format!("case {}", case.label()))?;
        eprintln!(
            "  {:<34} done: p50 {:.2} µs",
            case.label(),
            us(hist.value_at_quantile(0.5))
        );
        rows.push(Row { case, hist });
    }
    print_table(&rows, args);

    let after = resource_listing();
    let leaked: Vec<_> = after.difference(&before).collect();
    let removed: Vec<_> = before.difference(&after).collect();
    println!(
        "\nshared memory: {} entries in /dev/shm + iceoryx2 root before, {} after",
        before.len(),
        after.len()
    );
    if leaked.is_empty() {
        println!("  nothing left behind");
    } else {
        println!("  LEFT BEHIND:");
        for p in &leaked {
            println!("    {}", p.display());
        }
    }
    for p in &removed {
        println!("  (disappeared meanwhile, not ours: {})", p.display());
    }
    if !leaked.is_empty() {
        bail!("{} resources left behind", leaked.len());
    }
    Ok(())
}

fn run_case(case: Case, args: &Args) -> Result<Histogram<u64>> {
    let mut hist = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)?;
    let total = args.warmup + args.iters;
    match case {
        Case::Floor => {
            let path = PathBuf::from(format!("/dev/shm/biped-bench-floor-{}", std::process::id()));
            let shm = SharedFlag::create(&path)?;
            let mut child = spawn_child(case, path.to_str().unwrap_or_default(), args)?;
            let result = floor_parent(&shm, total, args.warmup, &mut hist);
            shm.stop();
            finish_child(&mut child)?;
            drop(shm);
            std::fs::remove_file(&path).with_context(|| format!("removing {}", path.display()))?;
            result?;
        }
        Case::BareBusy | Case::BareEvent => {
            let domain = Domain::unique("bench-bare");
            {
                let bare = Bare::open(&domain, "bare-parent", case == Case::BareEvent, true)?;
                let mut child = spawn_child(case, domain.as_str(), args)?;
                let result = bare_parent(&bare, total, args.warmup, &mut hist);
                bare.send(STOP, &bare.ping_out);
                finish_child(&mut child)?;
                result?;
            }
            // Raw iceoryx2 leaves its persistent per-prefix segment; see ipc::release_domain.
            ipc::release_domain(&ipc::iceoryx2_config(&domain)?);
        }
        Case::OursBusy | Case::OursEvent | Case::OursHybrid => {
            let domain = Domain::unique("bench-ours");
            {
                let p = Participant::new(&domain, "bench-plant")?;
                let strategy = strategy_of(case, args);
                let tx = p.publisher::<PlantState>()?;
                let rx = p.subscriber::<TorqueCmd>(strategy)?;
                let mut child = spawn_child(case, domain.as_str(), args)?;
                let result = ours_parent(&tx, &rx, total, args.warmup, &mut hist);
                let stop = PlantState {
                    seq: STOP,
                    flags: state_flags::SHUTDOWN,
                    ..Default::default()
                };
                tx.publish(&stop)?;
                finish_child(&mut child)?;
                result?;
            }
        }
        Case::Unix => {
            let path =
                std::env::temp_dir().join(format!("biped-bench-{}.sock", std::process::id()));
            let _ = std::fs::remove_file(&path);
            let listener =
                UnixListener::bind(&path).with_context(|| format!("binding {}", path.display()))?;
            let mut child = spawn_child(case, path.to_str().unwrap_or_default(), args)?;
            let (mut stream, _) = listener.accept()?;
            let result = unix_parent(&mut stream, total, args.warmup, &mut hist);
            drop(stream); // EOF stops the child
            finish_child(&mut child)?;
            std::fs::remove_file(&path)?;
            result?;
        }
    }
    Ok(hist)
}

fn strategy_of(case: Case, args: &Args) -> WaitStrategy {
    match case {
        Case::OursEvent => WaitStrategy::Blocking,
        Case::OursHybrid => WaitStrategy::Hybrid {
            spin: Duration::from_micros(args.hybrid_spin_us),
        },
        _ => WaitStrategy::BusyPoll,
    }
}

fn spawn_child(case: Case, peer: &str, args: &Args) -> Result<Child> {
    let exe = std::env::current_exe()?;
    let mut cmd = Command::new(exe);
    cmd.args(["--role", case.role(), "--peer", peer]);
    cmd.args(["--hybrid-spin-us", &args.hybrid_spin_us.to_string()]);
    if args.no_pin {
        cmd.arg("--no-pin");
    }
    cmd.spawn().context("spawning the child process")
}

/// Waits for the child to exit by itself after the stop message; kills it by PID if it
/// does not within 5 s.
fn finish_child(child: &mut Child) -> Result<()> {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        if let Some(status) = child.try_wait()? {
            if !status.success() {
                bail!("child {} exited with {status}", child.id());
            }
            return Ok(());
        }
        if Instant::now() > deadline {
            eprintln!("child {} did not stop, killing it", child.id());
            child.kill()?;
            child.wait()?;
            bail!("child had to be killed");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn record(hist: &mut Histogram<u64>, i: u64, warmup: u64, t0: Instant) -> Result<()> {
    if i > warmup {
        hist.record(t0.elapsed().as_nanos().max(1) as u64)?;
    }
    Ok(())
}

fn floor_parent(
    shm: &SharedFlag,
    total: u64,
    warmup: u64,
    hist: &mut Histogram<u64>,
) -> Result<()> {
    let payload = [7u8; PING];
    let mut back = [0u8; PONG];
    // The child may not have mapped the file yet: the first round trip waits for it.
    for i in 1..=total {
        let t0 = Instant::now();
        shm.write_ping(&payload, i);
        let spin_start = Instant::now();
        while shm.pong.load(Ordering::Acquire) != i {
            core::hint::spin_loop();
            if spin_start.elapsed() > Duration::from_secs(10) {
                bail!("floor: no answer to {i}");
            }
        }
        shm.read_pong(&mut back);
        record(hist, i, warmup, t0)?;
    }
    Ok(())
}

fn bare_parent(bare: &Bare, total: u64, warmup: u64, hist: &mut Histogram<u64>) -> Result<()> {
    // Handshake: repeat seq 0 until the child answers (it may not be subscribed yet).
    let start = Instant::now();
    loop {
        bare.send(0, &bare.ping_out);
        if bare.wait(0, Duration::from_millis(10))? {
            break;
        }
        if start.elapsed() > Duration::from_secs(10) {
            bail!("bare iceoryx2: child never answered");
        }
    }
    for i in 1..=total {
        let t0 = Instant::now();
        bare.send(i, &bare.ping_out);
        if !bare.wait(i, Duration::from_secs(10))? {
            bail!("bare iceoryx2: no answer to {i}");
        }
        record(hist, i, warmup, t0)?;
    }
    Ok(())
}

fn ours_parent(
    tx: &ipc::Publisher<PlantState>,
    rx: &ipc::Subscriber<TorqueCmd>,
    total: u64,
    warmup: u64,
    hist: &mut Histogram<u64>,
) -> Result<()> {
    let mut state = PlantState::default();
    for (i, q) in state.q.iter_mut().enumerate() {
        *q = 0.01 * i as f64;
    }
    let start = Instant::now();
    loop {
        state.seq = 0;
        tx.publish(&state)?;
        if rx
            .wait_for(Duration::from_millis(10), |t| t.state_seq == 0)?
            .is_some()
        {
            break;
        }
        if start.elapsed() > Duration::from_secs(10) {
            bail!("ours: controller child never answered");
        }
    }
    for i in 1..=total {
        let t0 = Instant::now();
        state.seq = i;
        tx.publish(&state)?;
        if rx
            .wait_for(Duration::from_secs(10), |t| t.state_seq == i)?
            .is_none()
        {
            bail!("ours: no torque answering state {i}");
        }
        record(hist, i, warmup, t0)?;
    }
    Ok(())
}

fn unix_parent(
    stream: &mut UnixStream,
    total: u64,
    warmup: u64,
    hist: &mut Histogram<u64>,
) -> Result<()> {
    let mut ping = [7u8; PING];
    let mut pong = [0u8; PONG];
    for i in 1..=total {
        let t0 = Instant::now();
        ping[..8].copy_from_slice(&i.to_ne_bytes());
        stream.write_all(&ping)?;
        stream.read_exact(&mut pong)?;
        if pong[..8] != i.to_ne_bytes() {
            bail!("unix: answer out of order at {i}");
        }
        record(hist, i, warmup, t0)?;
    }
    Ok(())
}

// ---------------------------------------------------------------- children

fn run_child(case: Case, peer: &str, args: &Args) -> Result<()> {
    match case {
        Case::Floor => {
            let shm = SharedFlag::open(Path::new(peer))?;
            let mut ping = [0u8; PING];
            let back = [3u8; PONG];
            let mut last = 0u64;
            let mut idle = Instant::now();
            loop {
                let seq = shm.ping.load(Ordering::Acquire);
                if seq == STOP {
                    return Ok(());
                }
                if seq != last {
                    shm.read_ping(&mut ping);
                    shm.write_pong(&back, seq);
                    last = seq;
                    idle = Instant::now();
                } else {
                    core::hint::spin_loop();
                    if idle.elapsed() > CHILD_IDLE {
                        bail!("floor child: parent silent");
                    }
                }
            }
        }
        Case::BareBusy | Case::BareEvent => {
            let domain = Domain::new(peer)?;
            let bare = Bare::open(&domain, "bare-child", case == Case::BareEvent, false)?;
            let mut idle = Instant::now();
            loop {
                match bare.receive_seq()? {
                    Some(STOP) => return Ok(()),
                    Some(seq) => {
                        bare.send(seq, &bare.pong_out);
                        idle = Instant::now();
                    }
                    None => {
                        if let Some(l) = &bare.listener {
                            l.timed_wait(|_| {}, Duration::from_millis(100))
                                .map_err(|e| anyhow::anyhow!("listener: {e:?}"))?;
                        }
                        if idle.elapsed() > CHILD_IDLE {
                            bail!("bare child: parent silent");
                        }
                    }
                }
            }
        }
        Case::OursBusy | Case::OursEvent | Case::OursHybrid => {
            let domain = Domain::new(peer)?;
            let p = Participant::new(&domain, "bench-controller")?;
            let rx = p.subscriber::<PlantState>(strategy_of(case, args))?;
            let tx = p.publisher::<TorqueCmd>()?;
            let mut cmd = TorqueCmd {
                controller_id: std::process::id(),
                ..Default::default()
            };
            let mut idle = Instant::now();
            loop {
                let Some(state) = rx.wait(Duration::from_millis(100))? else {
                    if idle.elapsed() > CHILD_IDLE || p.termination_requested() {
                        bail!("ours child: plant silent");
                    }
                    continue;
                };
                if state.flags & state_flags::SHUTDOWN != 0 {
                    return Ok(());
                }
                let received = ipc::monotonic_ns();
                cmd.seq = cmd.seq.wrapping_add(1);
                cmd.state_seq = state.seq;
                cmd.stamp_state_received_ns = received;
                // A stand-in for the control law: touch the state like a controller would.
                for (t, q) in cmd.tau.iter_mut().zip(state.q.iter()).skip(1) {
                    *t = -q;
                }
                cmd.compute_ns = ipc::monotonic_ns() - received;
                tx.publish(&cmd)?;
                idle = Instant::now();
            }
        }
        Case::Unix => {
            let mut stream = UnixStream::connect(peer)?;
            let mut ping = [0u8; PING];
            let mut pong = [3u8; PONG];
            loop {
                match stream.read_exact(&mut ping) {
                    Ok(()) => {}
                    Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(()),
                    Err(e) => return Err(e.into()),
                }
                pong[..8].copy_from_slice(&ping[..8]);
                stream.write_all(&pong)?;
            }
        }
    }
}

// ---------------------------------------------------------------- bare iceoryx2

type PingPayload = [u8; PING];
type PongPayload = [u8; PONG];

/// Raw iceoryx2: two pub-sub services on byte arrays (history 0, buffer 1, safe
/// overflow, as iceoryx2's own benchmark), optional event services for wake-ups.
struct Bare {
    _node: Node<Ipc>,
    ping_out: Out,
    pong_out: Out,
    ping_in: Option<iceoryx2::port::subscriber::Subscriber<Ipc, PingPayload, ()>>,
    pong_in: Option<iceoryx2::port::subscriber::Subscriber<Ipc, PongPayload, ()>>,
    listener: Option<Listener<Ipc>>,
}

enum Out {
    Ping(
        iceoryx2::port::publisher::Publisher<Ipc, PingPayload, ()>,
        Option<Notifier<Ipc>>,
    ),
    Pong(
        iceoryx2::port::publisher::Publisher<Ipc, PongPayload, ()>,
        Option<Notifier<Ipc>>,
    ),
    None,
}

impl Bare {
    fn open(domain: &Domain, name: &str, events: bool, is_parent: bool) -> Result<Self> {
        let config = ipc::iceoryx2_config(domain)?;
        let node = NodeBuilder::new()
            .name(&NodeName::new(name)?)
            .config(&config)
            .create::<Ipc>()
            .map_err(|e| anyhow::anyhow!("node: {e:?}"))?;
        let svc = |s: &str| ServiceName::new(&format!("{domain}/bare/{s}"));
        let ping = node
            .service_builder(&svc("ping")?)
            .publish_subscribe::<PingPayload>()
            .history_size(0)
            .subscriber_max_buffer_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| anyhow::anyhow!("ping service: {e:?}"))?;
        let pong = node
            .service_builder(&svc("pong")?)
            .publish_subscribe::<PongPayload>()
            .history_size(0)
            .subscriber_max_buffer_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| anyhow::anyhow!("pong service: {e:?}"))?;
        let event = |s: &str| -> Result<_> {
            node.service_builder(&svc(s)?)
                .event()
                .open_or_create()
                .map_err(|e| anyhow::anyhow!("event service {s}: {e:?}"))
        };
        let err = |e: &dyn core::fmt::Debug| anyhow::anyhow!("port: {e:?}");
        let (out_event, in_event) = if is_parent {
            ("ping-ev", "pong-ev")
        } else {
            ("pong-ev", "ping-ev")
        };
        let notifier = if events {
            Some(
                event(out_event)?
                    .notifier_builder()
                    .create()
                    .map_err(|e| err(&e))?,
            )
        } else {
            None
        };
        let listener = if events {
            Some(
                event(in_event)?
                    .listener_builder()
                    .create()
                    .map_err(|e| err(&e))?,
            )
        } else {
            None
        };
        let (ping_out, pong_out, ping_in, pong_in) = if is_parent {
            (
                Out::Ping(
                    ping.publisher_builder().create().map_err(|e| err(&e))?,
                    notifier,
                ),
                Out::None,
                None,
                Some(pong.subscriber_builder().create().map_err(|e| err(&e))?),
            )
        } else {
            (
                Out::None,
                Out::Pong(
                    pong.publisher_builder().create().map_err(|e| err(&e))?,
                    notifier,
                ),
                Some(ping.subscriber_builder().create().map_err(|e| err(&e))?),
                None,
            )
        };
        Ok(Self {
            _node: node,
            ping_out,
            pong_out,
            ping_in,
            pong_in,
            listener,
        })
    }

    fn send(&self, seq: u64, out: &Out) {
        // Errors here would be bugs of the benchmark; the round trip then times out.
        match out {
            Out::Ping(p, n) => {
                if let Ok(mut s) = p.loan_uninit().map(|s| s.write_payload([7u8; PING])) {
                    s.payload_mut()[..8].copy_from_slice(&seq.to_ne_bytes());
                    let _ = s.send();
                }
                if let Some(n) = n {
                    let _ = n.notify();
                }
            }
            Out::Pong(p, n) => {
                if let Ok(mut s) = p.loan_uninit().map(|s| s.write_payload([3u8; PONG])) {
                    s.payload_mut()[..8].copy_from_slice(&seq.to_ne_bytes());
                    let _ = s.send();
                }
                if let Some(n) = n {
                    let _ = n.notify();
                }
            }
            Out::None => {}
        }
    }

    /// Child side: the seq of the next ping, if any.
    fn receive_seq(&self) -> Result<Option<u64>> {
        let Some(sub) = &self.ping_in else {
            return Ok(None);
        };
        let sample = sub
            .receive()
            .map_err(|e| anyhow::anyhow!("receive: {e:?}"))?;
        // Copy the payload out, as `common::ipc` does, so both read the same bytes.
        Ok(sample.map(|s| {
            let data: PingPayload = *s.payload();
            seq_of(&data[..8])
        }))
    }

    /// Parent side: waits (spinning, or on the listener) for the pong carrying `seq`.
    fn wait(&self, seq: u64, timeout: Duration) -> Result<bool> {
        let Some(sub) = &self.pong_in else {
            return Ok(false);
        };
        let start = Instant::now();
        loop {
            while let Some(s) = sub
                .receive()
                .map_err(|e| anyhow::anyhow!("receive: {e:?}"))?
            {
                let data: PongPayload = *s.payload();
                if seq_of(&data[..8]) == seq {
                    return Ok(true);
                }
            }
            let elapsed = start.elapsed();
            if elapsed > timeout {
                return Ok(false);
            }
            match &self.listener {
                Some(l) => {
                    l.timed_wait(|_| {}, timeout - elapsed)
                        .map_err(|e| anyhow::anyhow!("listener: {e:?}"))?;
                }
                None => core::hint::spin_loop(),
            }
        }
    }
}

fn seq_of(bytes: &[u8]) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(bytes);
    u64::from_ne_bytes(b)
}

// ---------------------------------------------------------------- the floor

/// A 4 KiB `mmap` of a `/dev/shm` file: ping seq at 0, pong seq at 64 (own cache lines),
/// ping payload at 128, pong payload at 640.
struct SharedFlag {
    base: *mut u8,
    ping: &'static AtomicU64,
    pong: &'static AtomicU64,
}

const SHM_LEN: usize = 4096;
const PING_AT: usize = 128;
const PONG_AT: usize = 640;

impl SharedFlag {
    fn create(path: &Path) -> Result<Self> {
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(path)
            .with_context(|| format!("creating {}", path.display()))?;
        file.set_len(SHM_LEN as u64)?;
        Self::map(&file)
    }

    fn open(path: &Path) -> Result<Self> {
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        Self::map(&file)
    }

    fn map(file: &std::fs::File) -> Result<Self> {
        use std::os::fd::AsRawFd;
        // SAFETY: mapping a regular file we opened read-write, of length SHM_LEN.
        let base = unsafe {
            libc::mmap(
                core::ptr::null_mut(),
                SHM_LEN,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if base == libc::MAP_FAILED {
            bail!("mmap failed: {}", std::io::Error::last_os_error());
        }
        let base = base.cast::<u8>();
        // SAFETY: the mapping is page aligned, zero-filled (a fresh file), lives until
        // `drop` (we never hand the references out beyond `self`), and AtomicU64 has the
        // layout of u64.
        let (ping, pong) = unsafe {
            (
                &*base.cast::<AtomicU64>(),
                &*base.add(64).cast::<AtomicU64>(),
            )
        };
        Ok(Self { base, ping, pong })
    }

    fn write_ping(&self, payload: &[u8; PING], seq: u64) {
        // SAFETY: in bounds of the mapping; the peer reads only after the Release below.
        unsafe { core::ptr::copy_nonoverlapping(payload.as_ptr(), self.base.add(PING_AT), PING) };
        self.ping.store(seq, Ordering::Release);
    }

    fn read_ping(&self, out: &mut [u8; PING]) {
        // SAFETY: in bounds; called after an Acquire load saw the new seq.
        unsafe { core::ptr::copy_nonoverlapping(self.base.add(PING_AT), out.as_mut_ptr(), PING) };
    }

    fn write_pong(&self, payload: &[u8; PONG], seq: u64) {
        // SAFETY: as write_ping.
        unsafe { core::ptr::copy_nonoverlapping(payload.as_ptr(), self.base.add(PONG_AT), PONG) };
        self.pong.store(seq, Ordering::Release);
    }

    fn read_pong(&self, out: &mut [u8; PONG]) {
        // SAFETY: as read_ping.
        unsafe { core::ptr::copy_nonoverlapping(self.base.add(PONG_AT), out.as_mut_ptr(), PONG) };
    }

    fn stop(&self) {
        self.ping.store(STOP, Ordering::Release);
    }
}

impl Drop for SharedFlag {
    fn drop(&mut self) {
        // SAFETY: unmapping what `map` mapped; the atomics are not used afterwards.
        unsafe { libc::munmap(self.base.cast(), SHM_LEN) };
    }
}

// ---------------------------------------------------------------- helpers

fn pin_to_core(core: usize) {
    // SAFETY: a zeroed cpu_set_t is valid; CPU_SET writes within it.
    unsafe {
        let mut set: libc::cpu_set_t = core::mem::zeroed();
        libc::CPU_SET(core, &mut set);
        libc::sched_setaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &set);
    }
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1000.0
}

fn print_table(rows: &[Row], args: &Args) {
    println!(
        "\nround trip, µs (n = {} per case; hybrid spins {} µs)",
        args.iters, args.hybrid_spin_us
    );
    println!(
        "{:<36} {:>8} {:>8} {:>8} {:>8} {:>9}",
        "case", "p50", "p90", "p99", "p99.9", "max"
    );
    for r in rows {
        let h = &r.hist;
        println!(
            "{:<36} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>9.1}",
            r.case.label(),
            us(h.value_at_quantile(0.5)),
            us(h.value_at_quantile(0.9)),
            us(h.value_at_quantile(0.99)),
            us(h.value_at_quantile(0.999)),
            us(h.max())
        );
    }
    let p50 = |c: Case| {
        rows.iter()
            .find(|r| r.case == c)
            .map(|r| r.hist.value_at_quantile(0.5) as f64)
            .unwrap_or(f64::NAN)
    };
    let p99 = |c: Case| {
        rows.iter()
            .find(|r| r.case == c)
            .map(|r| r.hist.value_at_quantile(0.99) as f64)
            .unwrap_or(f64::NAN)
    };
    println!("\nratios at p50 (p99 in brackets):");
    let line = |name: &str, a: Case, b: Case, target: &str| {
        println!(
            "  {:<40} {:>6.2}x  ({:.2}x)  {}",
            name,
            p50(a) / p50(b),
            p99(a) / p99(b),
            target
        );
    };
    line(
        "ours / bare iceoryx2, busy-poll",
        Case::OursBusy,
        Case::BareBusy,
        "target <= 1.5x, goal <= 1.2x",
    );
    line(
        "ours / bare iceoryx2, event-woken",
        Case::OursEvent,
        Case::BareEvent,
        "target <= 1.5x",
    );
    line(
        "unix socket / ours busy-poll",
        Case::Unix,
        Case::OursBusy,
        "target >= 6x",
    );
    line(
        "unix socket / ours blocking",
        Case::Unix,
        Case::OursEvent,
        "",
    );
    line("ours busy-poll / floor", Case::OursBusy, Case::Floor, "");
    line(
        "bare iceoryx2 busy-poll / floor",
        Case::BareBusy,
        Case::Floor,
        "",
    );
}

/// Every entry of `/dev/shm` and iceoryx2's root directory (recursively), to compare
/// before and after the run.
fn resource_listing() -> BTreeSet<PathBuf> {
    ipc::resource_entries().into_iter().collect()
}
