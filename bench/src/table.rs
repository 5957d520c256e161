//! The output: the header line, a progress line per case, the table of percentiles in µs
//! and the ratios between cases at p50 and p99.

use hdrhistogram::Histogram;

use crate::{Case, PING, PONG};

/// One measured case and its round trips, ns.
pub struct Row {
    /// The case measured.
    pub case: Case,
    /// Its round-trip times, ns.
    pub hist: Histogram<u64>,
}

/// Microseconds from nanoseconds.
pub fn us(ns: u64) -> f64 {
    ns as f64 / 1000.0
}

/// Prints the run's header: round trips per case (`iters` measured, `warmup` not), the
/// payload sizes in bytes, and whether the processes are pinned (`!no_pin`).
pub fn print_header(iters: u64, warmup: u64, no_pin: bool) {
    println!(
        "ipc-latency: {} round trips per case (+{} warm-up), payload {PING} B out / {PONG} B back, {}",
        iters,
        warmup,
        if no_pin {
            "unpinned".to_owned()
        } else {
            "parent on core 0, child on core 1".to_owned()
        }
    );
}

/// The line saying that `row` is done, with its p50 in µs (for stderr).
pub fn done(row: &Row) -> String {
    format!(
        "  {:<34} done: p50 {:.2} µs",
        row.case.label(),
        us(row.hist.value_at_quantile(0.5))
    )
}

/// The round trips of `rows` (p50 and p99, µs, log scale) as a bar chart, one group per case.
pub fn figure(rows: &[Row], iters: u64) -> String {
    use biped::svg;
    let q = |p: f64| {
        rows.iter()
            .map(|r| us(r.hist.value_at_quantile(p)))
            .collect()
    };
    let groups: Vec<String> = rows.iter().map(|r| r.case.role().to_owned()).collect();
    svg::bars(
        &format!("Round trip between two processes (n = {iters} per case)"),
        "µs (log scale)",
        &groups,
        &[
            svg::Bars {
                name: "p50".into(),
                color: svg::PALETTE[0],
                values: q(0.5),
            },
            svg::Bars {
                name: "p99".into(),
                color: svg::PALETTE[1],
                values: q(0.99),
            },
        ],
        true,
    )
}

/// Prints the table of `rows` (p50/p90/p99/p99.9/max in µs; `iters` round trips per case,
/// the hybrid strategy spinning `hybrid_spin_us` µs) and the ratios between cases at p50
/// and p99 (NaN where a case was not run).
pub fn print_table(rows: &[Row], iters: u64, hybrid_spin_us: u64) {
    println!(
        "\nround trip, µs (n = {} per case; hybrid spins {} µs)",
        iters, hybrid_spin_us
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
