#!/usr/bin/env bash
# Real-time quality: cyclictest (Debian rt-tests; installed if missing) measures this
# machine's own wake-up latency (SCHED_FIFO 80, 1 kHz, one thread) beside a `biped run --mode
# realtime` of SECONDS s (default 60; plant, vision and controller, the camera in the loop).
# Prints both distributions (the plant's period error against cyclictest's latency: p50, p99,
# p99.9, max), the plant's deadline misses and its drift against the wall clock, and whether
# the goals hold: the plant's period-error p99 at most 2× cyclictest's, misses at most 0.5 %.
# Usage: bash scripts/rt-quality.sh [SECONDS]. Environment: OUT (default out/rt-quality), BIN.
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_RUN=${1:-60}
OUT=${OUT:-out/rt-quality}
BIN=${BIN:-target/release}
if ! command -v cyclictest > /dev/null; then
  echo "rt-quality: installing rt-tests (cyclictest)"
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
  $SUDO apt-get install -y rt-tests > /dev/null || { $SUDO apt-get update > /dev/null && $SUDO apt-get install -y rt-tests > /dev/null; }
fi
[ -x "$BIN/biped" ] || cargo build --release --workspace --bins
rm -rf "$OUT"; mkdir -p "$OUT"
"$BIN/biped" run --mode realtime --max-time "$SECONDS_RUN" --set course.count=200 \
  --out "$OUT/run" > "$OUT/biped.out" 2>&1 &
BPID=$!
until grep -q "controller answered" "$OUT/run/plant.log" 2>/dev/null; do
  kill -0 "$BPID" 2>/dev/null || { cat "$OUT/biped.out"; exit 1; }
  sleep 0.1
done
cyclictest -m -q -t 1 -p 80 -i 1000 -h 20000 -D "$SECONDS_RUN" > "$OUT/cyclictest.txt" &
CPID=$!
wait "$CPID"
wait "$BPID" || true
python3 - "$OUT" <<'PY'
import json, sys
out = sys.argv[1]
hist, overflow = {}, 0
for line in open(f"{out}/cyclictest.txt"):
    if line.startswith("# Histogram Overflows"):
        overflow = int(line.split(":")[1].split()[0])
    elif line[:1].isdigit():
        us, n = line.split()[:2]
        if int(n):
            hist[int(us)] = int(n)
total = sum(hist.values()) + overflow
def pct(p):
    need, run = p * total, 0
    for us in sorted(hist):
        run += hist[us]
        if run >= need:
            return float(us)
    return float("inf")
cmax = max(hist) if not overflow else float("inf")
s = json.load(open(f"{out}/run/summary.json"))
pe = json.load(open(f"{out}/run/timing_plant.json"))["period_error"]
print(f"rt-quality: {s['sim_time_s']:.0f} s of `biped run --mode realtime` beside cyclictest (SCHED_FIFO 80, 1 kHz)")
print("| µs | p50 | p99 | p99.9 | max | samples |")
print("|---|---|---|---|---|---|")
print(f"| plant period error | {pe['p50_us']:.1f} | {pe['p99_us']:.1f} | {pe['p999_us']:.1f} | {pe['max_us']:.1f} | {pe['count']} |")
print(f"| cyclictest latency | {pct(0.5):.0f} | {pct(0.99):.0f} | {pct(0.999):.0f} | {cmax:.0f} | {total} |")
misses = s["deadline_misses"] / max(s["periods"], 1)
print(f"plant: {s['periods']} periods, {s['deadline_misses']} deadline misses ({100 * misses:.3f} %), "
      f"{s['overruns']} overruns, drift {1e3 * s['drift_s']:.2f} ms ({s['drift_s'] / 1e-3:.1f} periods of 1 ms); "
      f"scheduling: {s['scheduling']}")
ratio = pe["p99_us"] / max(pct(0.99), 1e-9)
print(f"goal p99 ≤ 2× cyclictest's: {ratio:.2f}× {'holds' if ratio <= 2 else 'not reached'}; "
      f"goal misses ≤ 0.5 %: {'holds' if misses <= 0.005 else 'not reached'}")
PY
