//! `bridge run`: the threads of one bridge, started and stopped together.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};

use anyhow::{anyhow, Context, Result};
use common::msg::{HeadPose, PlantState, TorqueCmd};
use ipc::node::Node;
use ipc::service::{Domain, Topic};
use ipc::timing::Timings;

use crate::forward::{self, Shared};
use crate::link::{self, Endpoint};

/// `bridge run`.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// The iceoryx2 domain (run prefix) of this side.
    #[arg(long, default_value = ipc::service::DEFAULT_DOMAIN)]
    pub domain: String,
    /// Accept the peer bridge's connection on this Zenoh endpoint (`tcp/127.0.0.1:7447`).
    #[arg(long, conflicts_with = "connect", required_unless_present = "connect")]
    pub listen: Option<String>,
    /// Connect to the peer bridge on this Zenoh endpoint (`tcp/HOST:7447`), retrying until it
    /// answers and whenever the link drops.
    #[arg(long)]
    pub connect: Option<String>,
    /// The first part of every Zenoh key (`{prefix}/v2/plant/state`, …): bridges with the
    /// same prefix exchange samples.
    #[arg(long, default_value = "biped")]
    pub key_prefix: String,
    /// Where to write `timing_bridge.json` (the hops the bridge saw); none if not given.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// What one bridge did.
#[derive(Debug, Default)]
pub struct Outcome {
    /// Every thread's hop timings.
    pub timings: Timings,
}

/// Runs the bridge until SIGINT/SIGTERM (`Ok`) or an error of either side.
pub fn run(args: &RunArgs) -> Result<Outcome> {
    let domain = Domain::new(&args.domain).with_context(|| format!("--domain {}", args.domain))?;
    let endpoint = match (&args.listen, &args.connect) {
        (Some(l), None) => Endpoint::Listen(l.clone()),
        (None, Some(c)) => Endpoint::Connect(c.clone()),
        _ => return Err(anyhow!("give exactly one of --listen and --connect")),
    };
    if args.key_prefix.is_empty() || args.key_prefix.contains(['*', '$', '?', '#']) {
        return Err(anyhow!(
            "--key-prefix {:?}: a Zenoh key without wildcards is required",
            args.key_prefix
        ));
    }
    let session = link::open(&endpoint)?;
    let shared = Shared {
        domain: domain.clone(),
        session,
        prefix: args.key_prefix.clone(),
        stop: Arc::new(AtomicBool::new(false)),
        sent: Arc::default(),
    };
    eprintln!(
        "bridge: domain `{domain}` ⇄ Zenoh {endpoint}, keys {}",
        link::key(&args.key_prefix, Topic::PlantState).replace(Topic::PlantState.spec().path, "…")
    );
    let mut threads = Vec::new();
    // The "in" thread first: its node id is what the "out" threads skip.
    let (tx, rx) = mpsc::channel();
    {
        let shared = shared.clone();
        threads.push(spawn("in", move || {
            let node = Node::join(&shared.domain, "bridge")?;
            let _ = tx.send(node.participant().node_id());
            forward::inbound(&shared, node)
        })?);
    }
    let own = match rx.recv() {
        Ok(id) => id,
        Err(_) => {
            // The thread ended before it joined: its error is the cause.
            return match threads.pop().map(|t| t.join()) {
                Some(Ok(Err(e))) => Err(e),
                _ => Err(anyhow!("the bridge's inbound thread died at start")),
            };
        }
    };
    for topic in Topic::ALL.into_iter().filter(|&t| forward::forwarded(t)) {
        let shared = shared.clone();
        let body: Box<dyn FnOnce() -> Result<Timings> + Send> = match topic {
            Topic::PlantState => Box::new(move || forward::out_fixed::<PlantState>(&shared, own)),
            Topic::Torque => Box::new(move || forward::out_fixed::<TorqueCmd>(&shared, own)),
            Topic::HeadPose => Box::new(move || forward::out_fixed::<HeadPose>(&shared, own)),
            Topic::CameraImage => Box::new(move || forward::out_frames(&shared, own)),
            Topic::EvalTruth => continue,
        };
        threads.push(spawn(topic.spec().short, body)?);
    }
    let mut outcome = Outcome::default();
    let mut first_error = None;
    for t in threads {
        match t.join() {
            Ok(Ok(timings)) => outcome.timings.merge(&timings),
            Ok(Err(e)) => {
                shared.stop.store(true, Ordering::Relaxed);
                first_error.get_or_insert(e);
            }
            Err(_) => {
                shared.stop.store(true, Ordering::Relaxed);
                first_error.get_or_insert(anyhow!("a bridge thread panicked"));
            }
        }
    }
    // Errors of the threads that stopped later are only echoes of the first.
    let summaries = outcome.timings.summaries();
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let path = dir.join("timing_bridge.json");
        std::fs::write(&path, serde_json::to_string_pretty(&summaries)? + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    eprint!("{}", ipc::timing::table(&summaries));
    match first_error {
        Some(e) => Err(e),
        None => Ok(outcome),
    }
}

fn spawn(
    name: &str,
    body: impl FnOnce() -> Result<Timings> + Send + 'static,
) -> Result<std::thread::JoinHandle<Result<Timings>>> {
    std::thread::Builder::new()
        .name(format!("bridge-{name}"))
        .spawn(body)
        .with_context(|| format!("cannot start the bridge's {name} thread"))
}
