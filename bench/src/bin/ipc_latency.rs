//! IPC round-trip latency between two real processes, one case per transport: the
//! command line and the dispatch. The cases, the protocol and the table are described in
//! the `bench` library's docs.

use std::time::Duration;

use anyhow::{Context, Result};
use bench::table::{self, Row};
use bench::{bare, floor, ours, process, unix, Case};
use clap::Parser;
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;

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
    /// Also draw the round trips (p50 and p99 per case) as a bar chart (SVG) here.
    #[arg(long)]
    figure: Option<std::path::PathBuf>,
    /// Internal: run as the child of a case.
    #[arg(long, value_enum, hide = true)]
    role: Option<Case>,
    /// Internal: the child's rendezvous (domain, socket or shm path).
    #[arg(long, hide = true)]
    peer: Option<String>,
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
                process::pin_to_core(1);
            }
            run_child(case, &peer, &args)
        }
        None => run_parent(&args),
    }
}

fn run_parent(args: &Args) -> Result<()> {
    if !args.no_pin {
        process::pin_to_core(0);
    }
    let before = process::resource_listing();
    table::print_header(args.iters, args.warmup, args.no_pin);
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
    let cases: Vec<Case> = cases
        .into_iter()
        .filter(|c| args.only.is_empty() || args.only.contains(c))
        .collect();
    let bar = measure::progress::runs(cases.len() as u64, "ipc-latency");
    for case in cases {
        bar.set_message(case.label());
        let hist = run_case(case, args).with_context(|| format!("case {}", case.label()))?;
        let row = Row { case, hist };
        measure::progress::note(&bar, table::done(&row));
        rows.push(row);
        bar.inc(1);
    }
    bar.finish_and_clear();
    table::print_table(&rows, args.iters, args.hybrid_spin_us);
    if let Some(path) = &args.figure {
        std::fs::write(path, table::figure(&rows, args.iters))
            .with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    process::check_left_behind(&before)
}

fn run_case(case: Case, args: &Args) -> Result<Histogram<u64>> {
    let mut hist = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)?;
    let total = args.warmup + args.iters;
    let spawn = |peer: &str| process::spawn_child(case, peer, args.hybrid_spin_us, args.no_pin);
    let h = &mut hist;
    match case {
        Case::Floor => floor::parent(spawn, total, args.warmup, h)?,
        Case::BareBusy | Case::BareEvent => {
            bare::parent(case == Case::BareEvent, spawn, total, args.warmup, h)?;
        }
        Case::OursBusy | Case::OursEvent | Case::OursHybrid => {
            ours::parent(strategy(case, args), spawn, total, args.warmup, h)?;
        }
        Case::Unix => unix::parent(spawn, total, args.warmup, h)?,
    }
    Ok(hist)
}

fn run_child(case: Case, peer: &str, args: &Args) -> Result<()> {
    match case {
        Case::Floor => floor::child(peer),
        Case::BareBusy | Case::BareEvent => bare::child(peer, case == Case::BareEvent),
        Case::OursBusy | Case::OursEvent | Case::OursHybrid => {
            ours::child(peer, strategy(case, args))
        }
        Case::Unix => unix::child(peer),
    }
}

fn strategy(case: Case, args: &Args) -> ::ipc::WaitStrategy {
    ours::strategy_of(case, Duration::from_micros(args.hybrid_spin_us))
}
