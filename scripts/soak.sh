#!/usr/bin/env bash
# Soak: plant, vision and controller as three processes in real time for DURATION seconds
# (default 600), the head camera and the estimator in the loop, the controller standing the
# robot (`--law stand`, so that the run outlasts any walk). Samples every process's resident
# memory (VmRSS) every 2 s into $OUT/rss.csv and checks, printing each figure:
#   - RSS growth per process after the warm-up (the first WARMUP s, default 60 or a tenth of a
#     short run) at most 1 MB;
#   - the plant's deadline misses at most 0.5 % of its periods;
#   - no fall, and nothing of the run's domain left in /dev/shm after the stop.
# Exit status 0 only if every bar holds. Usage: bash scripts/soak.sh [DURATION]
# Environment: OUT (default out/soak), BIN (the built binaries, default target/release),
# WARMUP (s).
set -euo pipefail
cd "$(dirname "$0")/.."
DURATION=${1:-600}
OUT=${OUT:-out/soak}
BIN=${BIN:-target/release}
if [ -z "${WARMUP:-}" ]; then
  WARMUP=$(( DURATION >= 600 ? 60 : DURATION / 10 ))
fi
[ -x "$BIN/biped" ] || cargo build --release --workspace --bins
rm -rf "$OUT"; mkdir -p "$OUT"
# Markers far enough for the head to reach in DURATION at the walk's ψd speed (0.28 m/s, a pair
# every 1.5 m), at least 200: the launcher refuses a course shorter than the run can walk.
COURSE=$(( DURATION * 2 / 5 + 20 )); (( COURSE >= 200 )) || COURSE=200
"$BIN/biped" run --mode realtime --law stand --source vision --max-time "$DURATION" \
  --steps 1000000 --set course.count="$COURSE" --out "$OUT" > "$OUT/biped.out" 2>&1 &
BPID=$!
trap 'kill -TERM $BPID 2>/dev/null || true' EXIT
echo "t_s,process,pid,rss_kb" > "$OUT/rss.csv"
T0=$(date +%s.%N)
while kill -0 "$BPID" 2>/dev/null; do
  now=$(date +%s.%N)
  t=$(echo "$now - $T0" | bc)
  for pid in $(pgrep -P "$BPID" || true); do
    name=$(cat "/proc/$pid/comm" 2>/dev/null || true)
    rss=$(awk '/^VmRSS:/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
    [ -n "$name" ] && [ -n "$rss" ] && echo "$t,$name,$pid,$rss" >> "$OUT/rss.csv"
  done
  sleep 2
done
wait "$BPID" || true
trap - EXIT
LEFT=0
"$BIN/biped" leftovers --domain "run-$BPID" > "$OUT/leftovers.txt" 2>&1 || LEFT=1
python3 - "$OUT" "$WARMUP" "$LEFT" "$DURATION" <<'PY'
import csv, json, sys
out, warmup, left, duration = sys.argv[1], float(sys.argv[2]), sys.argv[3] == "1", float(sys.argv[4])
rows = list(csv.DictReader(open(f"{out}/rss.csv")))
s = json.load(open(f"{out}/summary.json"))
t = json.load(open(f"{out}/timing_plant.json"))
ok = True
print(f"soak: {duration:.0f} s in real time, three processes, the camera and the estimator in the loop")
for name in ("plant", "vision", "controller"):
    r = [(float(x["t_s"]), int(x["rss_kb"])) for x in rows if x["process"] == name]
    after = [kb for ts, kb in r if ts >= warmup]
    if not after:
        print(f"  {name}: no RSS samples after the warm-up"); ok = False; continue
    growth = max(after) - after[0]
    good = growth <= 1024
    ok &= good
    print(f"  {name}: RSS {after[0] / 1024:.1f} MB at {warmup:.0f} s, max {max(after) / 1024:.1f} MB, "
          f"last {after[-1] / 1024:.1f} MB: growth {growth} kB (bar 1024) {'ok' if good else 'FAIL'}")
periods, misses = s["periods"], s["deadline_misses"]
rate = misses / max(periods, 1)
good = rate <= 0.005
ok &= good
pe = t.get("period_error", {})
print(f"  plant: {periods} periods, {misses} deadline misses ({100 * rate:.3f} %, bar 0.5 %) {'ok' if good else 'FAIL'}; "
      f"period error p50 {pe.get('p50_us', float('nan')):.1f} µs, p99 {pe.get('p99_us', float('nan')):.1f} µs, "
      f"p99.9 {pe.get('p999_us', float('nan')):.1f} µs; drift {1e3 * s['drift_s']:.2f} ms, overruns {s['overruns']}")
good = s["fall"] is None and s["error"] is None and s["sim_time_s"] >= duration - 1e-6
ok &= good
print(f"  simulated {s['sim_time_s']:.1f} s, fall {s['fall']}, error {s['error']} {'ok' if good else 'FAIL'}")
print(f"  shared memory left: {'yes (FAIL), see leftovers.txt' if left else 'none ok'}")
ok &= not left
print("soak: " + ("every bar holds" if ok else "FAILED"))
sys.exit(0 if ok else 1)
PY
