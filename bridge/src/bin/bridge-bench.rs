//! `bridge-bench`: the state → torque round trip, three ways, in one run:
//!
//! - `local`: a pinger publishes a `PlantState` in one iceoryx2 domain, an echo process
//!   answers with a `TorqueCmd` (the controller's part, no law), over shared memory;
//! - `bridge`: the pinger on domain A, the echo on domain B, two `bridge` processes between
//!   them over Zenoh TCP on loopback;
//! - `udp`: the same message bytes over a plain UDP socket pair on loopback (the pinger sends
//!   the state's bytes, an echo process answers with a torque's bytes): the baseline.
//!
//! The pinger paces at `--rate-hz` (1 kHz: the plant's period) and waits as the lockstep plant
//! does; the three ways alternate in rounds, so the machine's noise is shared. Reports p50,
//! p99 and max of each, the ratios to UDP, and the CPU time the two bridges used per second of
//! wall time while carrying the 1 kHz exchange (`/proc/PID/stat`).
//!
//! `bridge-bench [--samples 2000] [--rounds 5] [--rate-hz 1000] [--out FILE.json]`

use std::net::UdpSocket;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use clap::{Parser, Subcommand};
use common::contract::{as_bytes, from_bytes};
use common::msg::{PlantState, TorqueCmd};
use hdrhistogram::Histogram;
use ipc::node::{Next, Node};
use ipc::service::Domain;
use ipc::{monotonic_ns, WaitStrategy};

#[derive(Debug, Parser)]
#[command(
    name = "bridge-bench",
    about = "State → torque round trip: shm, bridge, UDP"
)]
struct Cli {
    #[command(subcommand)]
    role: Option<Role>,
    /// Round trips per way per round.
    #[arg(long, default_value_t = 2000)]
    samples: usize,
    /// Rounds (each runs every way once).
    #[arg(long, default_value_t = 5)]
    rounds: usize,
    /// Pings per second.
    #[arg(long, default_value_t = 1000.0)]
    rate_hz: f64,
    /// Write the results as JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
enum Role {
    /// Answer every state on `--domain` with a torque (internal).
    Echo {
        #[arg(long)]
        domain: String,
    },
    /// Answer every datagram on 127.0.0.1:`--port` with a torque's bytes (internal).
    UdpEcho {
        #[arg(long)]
        port: u16,
    },
}

fn answer(state: &PlantState) -> TorqueCmd {
    TorqueCmd {
        run_id: state.run_id,
        seq: state.seq,
        state_seq: state.seq,
        stamp_state_received_ns: monotonic_ns(),
        ..Default::default()
    }
}

fn echo(domain: &str) -> Result<()> {
    let mut node = Node::join(&Domain::new(domain)?, "bench-echo")?;
    let states = node.input::<PlantState>()?;
    let torques = node.output::<TorqueCmd>()?;
    while let Next::Input(state) = node.next(&states)? {
        torques.publish(&answer(&state))?;
    }
    Ok(())
}

fn udp_echo(port: u16) -> Result<()> {
    let socket = UdpSocket::bind(("127.0.0.1", port))?;
    socket.set_read_timeout(Some(Duration::from_millis(100)))?;
    let mut buf = [0u8; 2048];
    loop {
        match socket.recv_from(&mut buf) {
            Ok((n, from)) => {
                let state: PlantState = from_bytes(&buf[..n])
                    .ok_or_else(|| anyhow!("a {n}-byte datagram is not a PlantState"))?;
                socket.send_to(as_bytes(&answer(&state)), from)?;
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                // An orphan (the bench died) ends with its parent.
                // SAFETY: getppid has no preconditions.
                if unsafe { libc::getppid() } == 1 {
                    return Ok(());
                }
            }
            Err(e) => return Err(e.into()),
        }
    }
}

/// A child process, stopped with SIGTERM (then SIGKILL) on drop.
struct Kid(Child, &'static str);

impl Kid {
    fn start(name: &'static str, program: &std::path::Path, args: &[&str]) -> Result<Kid> {
        let child = Command::new(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .with_context(|| format!("cannot start {}", program.display()))?;
        Ok(Kid(child, name))
    }

    /// User + system CPU time so far, s.
    fn cpu_s(&self) -> Result<f64> {
        let stat = std::fs::read_to_string(format!("/proc/{}/stat", self.0.id()))?;
        // Fields after the parenthesised name: state is field 3, utime 14, stime 15.
        let rest = stat
            .rsplit_once(')')
            .map(|(_, r)| r)
            .ok_or_else(|| anyhow!("bad /proc stat"))?;
        let f: Vec<&str> = rest.split_whitespace().collect();
        let field = |i: usize| -> Result<f64> {
            Ok(f.get(i)
                .ok_or_else(|| anyhow!("short /proc stat"))?
                .parse::<f64>()?)
        };
        let ticks = field(11)? + field(12)?;
        // SAFETY: sysconf has no preconditions.
        let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
        Ok(ticks / hz)
    }
}

impl Drop for Kid {
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(5) {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
        eprintln!("bridge-bench: {} had to be killed", self.1);
    }
}

/// One way of carrying a state and its answer.
trait Way {
    /// Sends `state`, waits for its answer; the round trip in ns, or `None` on timeout.
    fn ping(&mut self, state: &mut PlantState) -> Result<Option<u64>>;
}

struct Shm {
    node: Node,
    states: ipc::Publisher<PlantState>,
    torques: ipc::Subscriber<TorqueCmd>,
}

impl Shm {
    fn new(domain: &Domain) -> Result<Self> {
        // As the lockstep plant waits.
        let node = Node::join(domain, "bench-plant")?.with_strategy(WaitStrategy::Hybrid {
            spin: Duration::from_micros(50),
        });
        Ok(Self {
            states: node.output::<PlantState>()?,
            torques: node.input::<TorqueCmd>()?,
            node,
        })
    }
}

impl Way for Shm {
    fn ping(&mut self, state: &mut PlantState) -> Result<Option<u64>> {
        self.states.publish_stamped(state)?;
        let seq = state.seq;
        let got = self
            .torques
            .wait_for(Duration::from_millis(200), |c| c.state_seq == seq)?;
        self.node.refresh_outputs()?;
        Ok(got.map(|_| monotonic_ns() - state.stamp_publish_ns))
    }
}

struct Udp {
    socket: UdpSocket,
}

impl Way for Udp {
    fn ping(&mut self, state: &mut PlantState) -> Result<Option<u64>> {
        state.stamp_publish_ns = monotonic_ns();
        self.socket.send(as_bytes(state))?;
        let mut buf = [0u8; 2048];
        loop {
            match self.socket.recv(&mut buf) {
                Ok(n) => {
                    let c: TorqueCmd = from_bytes(&buf[..n])
                        .ok_or_else(|| anyhow!("a {n}-byte answer is not a TorqueCmd"))?;
                    if c.state_seq == state.seq {
                        return Ok(Some(monotonic_ns() - state.stamp_publish_ns));
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None)
                }
                Err(e) => return Err(e.into()),
            }
        }
    }
}

/// `n` round trips at `rate_hz` into `hist`; returns the timeouts.
fn measure(
    way: &mut dyn Way,
    seq: &mut u64,
    n: usize,
    rate_hz: f64,
    hist: &mut Histogram<u64>,
) -> Result<u64> {
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let mut next = Instant::now();
    let mut lost = 0;
    for _ in 0..n {
        next += period;
        let mut state = PlantState {
            run_id: 1,
            seq: *seq,
            dt: 1e-3,
            ..Default::default()
        };
        *seq += 1;
        match way.ping(&mut state)? {
            Some(ns) => hist.saturating_record(ns.max(1)),
            None => lost += 1,
        }
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        } else {
            next = Instant::now();
        }
    }
    Ok(lost)
}

fn us(h: &Histogram<u64>, q: f64) -> f64 {
    h.value_at_quantile(q) as f64 / 1000.0
}

fn bench(cli: &Cli) -> Result<()> {
    let me = std::env::current_exe()?;
    let bridge_bin = me.with_file_name("bridge");
    if !bridge_bin.is_file() {
        bail!(
            "{} is missing: build it with `cargo build --release -p bridge`",
            bridge_bin.display()
        );
    }
    let tag = format!("bb{}", std::process::id());
    let (local, dom_a, dom_b) = (
        Domain::new(&format!("{tag}-l"))?,
        Domain::new(&format!("{tag}-a"))?,
        Domain::new(&format!("{tag}-b"))?,
    );
    let free = || -> Result<u16> {
        Ok(std::net::TcpListener::bind("127.0.0.1:0")?
            .local_addr()?
            .port())
    };
    let endpoint = format!("tcp/127.0.0.1:{}", free()?);
    let udp_port = free()?;
    let _echo_local = Kid::start("echo", &me, &["echo", "--domain", local.as_str()])?;
    let _echo_b = Kid::start("echo", &me, &["echo", "--domain", dom_b.as_str()])?;
    let _udp_echo = Kid::start(
        "udp echo",
        &me,
        &["udp-echo", "--port", &udp_port.to_string()],
    )?;
    // The bridges write their hop timings here when they stop.
    let hops_dir = std::env::temp_dir().join(format!("bridge-bench-{}", std::process::id()));
    let (hops_a, hops_b) = (hops_dir.join("a"), hops_dir.join("b"));
    let (out_a, out_b) = (hops_a.to_string_lossy(), hops_b.to_string_lossy());
    let mut bridges = vec![
        Kid::start(
            "bridge A",
            &bridge_bin,
            &[
                "run",
                "--domain",
                dom_a.as_str(),
                "--listen",
                &endpoint,
                "--out",
                &out_a,
            ],
        )?,
        Kid::start(
            "bridge B",
            &bridge_bin,
            &[
                "run",
                "--domain",
                dom_b.as_str(),
                "--connect",
                &endpoint,
                "--out",
                &out_b,
            ],
        )?,
    ];
    let mut shm = Shm::new(&local)?;
    let mut across = Shm::new(&dom_a)?;
    let socket = UdpSocket::bind("127.0.0.1:0")?;
    socket.connect(("127.0.0.1", udp_port))?;
    socket.set_read_timeout(Some(Duration::from_millis(200)))?;
    let mut udp = Udp { socket };
    // Warm up: every peer answers (the bridges have connected).
    let mut seq = 0u64;
    let t0 = Instant::now();
    let mut scratch = Histogram::new_with_bounds(1, 60_000_000_000, 3)?;
    for (name, way) in [
        ("local", &mut shm as &mut dyn Way),
        ("bridge", &mut across),
        ("udp", &mut udp),
    ] {
        loop {
            if measure(way, &mut seq, 1, cli.rate_hz, &mut scratch)? == 0 {
                break;
            }
            if t0.elapsed() > Duration::from_secs(30) {
                bail!("the {name} way never answered");
            }
        }
        measure(way, &mut seq, 200, cli.rate_hz, &mut scratch)?;
    }
    let names = ["local", "bridge", "udp"];
    let mut hists: Vec<Histogram<u64>> = (0..3)
        .map(|_| Histogram::new_with_bounds(1, 60_000_000_000, 3))
        .collect::<Result<_, _>>()?;
    let mut lost = [0u64; 3];
    let (mut cpu, mut wall) = ([0.0f64; 2], 0.0f64);
    for round in 0..cli.rounds {
        for (i, hist) in hists.iter_mut().enumerate() {
            let way: &mut dyn Way = match i {
                0 => &mut shm,
                1 => &mut across,
                _ => &mut udp,
            };
            let before = [bridges[0].cpu_s()?, bridges[1].cpu_s()?];
            let t = Instant::now();
            lost[i] += measure(way, &mut seq, cli.samples, cli.rate_hz, hist)?;
            if i == 1 {
                wall += t.elapsed().as_secs_f64();
                for b in 0..2 {
                    cpu[b] += bridges[b].cpu_s()? - before[b];
                }
            }
        }
        eprintln!("bridge-bench: round {}/{} done", round + 1, cli.rounds);
    }
    let udp_p50 = us(&hists[2], 0.5);
    println!(
        "state → torque round trip, {} × {} per way at {} Hz, µs:",
        cli.rounds, cli.samples, cli.rate_hz
    );
    println!(
        "{:<8} {:>9} {:>9} {:>9} {:>8} {:>10}",
        "way", "p50", "p99", "max", "lost", "p50/udp"
    );
    let mut json = serde_json::Map::new();
    for (i, h) in hists.iter().enumerate() {
        let (p50, p99, max) = (us(h, 0.5), us(h, 0.99), h.max() as f64 / 1000.0);
        println!(
            "{:<8} {p50:>9.1} {p99:>9.1} {max:>9.1} {:>8} {:>10.2}",
            names[i],
            lost[i],
            p50 / udp_p50
        );
        json.insert(
            names[i].into(),
            serde_json::json!({"p50_us": p50, "p99_us": p99, "max_us": max,
                "count": h.len(), "lost": lost[i], "p50_over_udp": p50 / udp_p50}),
        );
    }
    let share = |c: f64| 100.0 * c / wall;
    println!(
        "bridge CPU at {} Hz: A {:.1} %, B {:.1} % of one core ({wall:.1} s of wall time)",
        cli.rate_hz,
        share(cpu[0]),
        share(cpu[1])
    );
    json.insert(
        "bridge_cpu_percent".into(),
        serde_json::json!({"a": share(cpu[0]), "b": share(cpu[1]), "rate_hz": cli.rate_hz}),
    );
    // Where the bridge's time goes: the hops each bridge saw (one clock: one machine).
    bridges.clear();
    let mut hops = serde_json::Map::new();
    for (side, dir) in [("a", &hops_a), ("b", &hops_b)] {
        let path = dir.join("timing_bridge.json");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("the bridge wrote no {}", path.display()))?;
        let t: serde_json::Value = serde_json::from_str(&text)?;
        for (hop, s) in t.as_object().into_iter().flatten() {
            if hop.starts_with("state") || hop.starts_with("torque") {
                println!(
                    "bridge {side} {hop:<20} p50 {:>8.1} µs  p99 {:>8.1} µs",
                    s["p50_us"].as_f64().unwrap_or(f64::NAN),
                    s["p99_us"].as_f64().unwrap_or(f64::NAN)
                );
                hops.insert(format!("{side}.{hop}"), s.clone());
            }
        }
    }
    let _ = std::fs::remove_dir_all(&hops_dir);
    json.insert("bridge_hops".into(), serde_json::Value::Object(hops));
    if let Some(path) = &cli.out {
        std::fs::write(
            path,
            serde_json::to_string_pretty(&serde_json::Value::Object(json))? + "\n",
        )
        .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let done = match &cli.role {
        Some(Role::Echo { domain }) => echo(domain),
        Some(Role::UdpEcho { port }) => udp_echo(*port),
        None => bench(&cli),
    };
    match done {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bridge-bench: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
