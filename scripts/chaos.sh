#!/usr/bin/env bash
# Chaos: plant, vision and controller walking in real time for DURATION seconds (default 300,
# the head camera and the estimator in the loop) while KILLS (default 50) SIGKILLs land on the
# controller or the vision process, chosen at random, at random instants spread over the run;
# each killed process is restarted after a random 0-5 s (same config and domain; with `--once`
# it leaves at the plant's last state). Checks, printing each figure:
#   - no fall and the run reaches its end;
#   - every fallback counted: the plant's fallback_entries equals the fallbacks its log
#     announces, and each kill of a controller in charge (one that took the robot back from
#     the fallback, plant.log) is one of them (a controller killed before it did is printed;
#     other silences longer than plant.fallback_after, e.g. a stalled process, count too and
#     are printed);
#   - every vision process started again that lived 3 s or more re-acquired: its first valid
#     ψ came within 2 s of its first frame (vision-K/vision.log), from the ψ its predecessor
#     saved;
#   - nothing of the run's domain left in /dev/shm after the stop.
# Exit status 0 only if every bar holds. Usage: bash scripts/chaos.sh [DURATION] [KILLS]
# Environment: OUT (default out/chaos), BIN (default target/release), SEED (for $RANDOM).
set -euo pipefail
cd "$(dirname "$0")/.."
DURATION=${1:-300}
KILLS=${2:-50}
OUT=${OUT:-out/chaos}
BIN=${BIN:-target/release}
RANDOM=${SEED:-1}
[ -x "$BIN/biped" ] || cargo build --release --workspace --bins
rm -rf "$OUT"; mkdir -p "$OUT"
# Markers far enough for the head to reach in DURATION at the walk's ψd speed (0.28 m/s, a pair
# every 1.5 m), at least 200: the launcher refuses a course shorter than the run can walk.
COURSE=$(( DURATION * 2 / 5 + 20 )); (( COURSE >= 200 )) || COURSE=200
"$BIN/biped" run --mode realtime --source vision --max-time "$DURATION" --steps 1000000 --set course.count="$COURSE" \
  --out "$OUT" > "$OUT/biped.out" 2>&1 &
BPID=$!
DOMAIN="run-$BPID"
declare -A PID
cleanup() {
  kill -TERM "$BPID" 2>/dev/null || true
  for r in controller vision; do [ -n "${PID[$r]:-}" ] && kill -TERM "${PID[$r]}" 2>/dev/null || true; done
}
trap cleanup EXIT
# The launcher's own children first.
for _ in $(seq 100); do
  for pid in $(pgrep -P "$BPID" || true); do
    name=$(cat "/proc/$pid/comm" 2>/dev/null || true)
    case "$name" in controller|vision) PID[$name]=$pid ;; esac
  done
  [ -n "${PID[controller]:-}" ] && [ -n "${PID[vision]:-}" ] && break
  sleep 0.1
done
until grep -q "controller answered" "$OUT/plant.log" 2>/dev/null; do sleep 0.1; done
START=$(date +%s.%N)
echo "t_s,killed,pid,restart_after_s" > "$OUT/kills.csv"
CTL_KILLS=0; VIS_KILLS=0
# Kill k at a random instant of its slot of DURATION/KILLS s, restart after 0-5 s; the last
# 10 s of the run stay calm so that the last restart is up before the end.
SLOT=$(echo "($DURATION - 10) / $KILLS" | bc -l)
for k in $(seq 0 $((KILLS - 1))); do
  at=$(echo "$k * $SLOT + $SLOT * ($RANDOM / 32768)" | bc -l)
  now=$(echo "$(date +%s.%N) - $START" | bc -l)
  wait_s=$(echo "$at - $now" | bc -l)
  if (( $(echo "$wait_s > 0" | bc -l) )); then sleep "$wait_s"; fi
  kill -0 "$BPID" 2>/dev/null || break
  if (( RANDOM % 2 )); then role=controller; else role=vision; fi
  victim=${PID[$role]:-}
  [ -n "$victim" ] && kill -KILL "$victim" 2>/dev/null || true
  [ -n "$victim" ] && wait "$victim" 2>/dev/null || true
  delay=$(echo "5 * $RANDOM / 32768" | bc -l)
  t=$(echo "$(date +%s.%N) - $START" | bc -l)
  printf "%.3f,%s,%s,%.3f\n" "$t" "$role" "$victim" "$delay" >> "$OUT/kills.csv"
  if [ "$role" = controller ]; then CTL_KILLS=$((CTL_KILLS + 1)); else VIS_KILLS=$((VIS_KILLS + 1)); fi
  sleep "$delay"
  dir="$OUT/$role-$k"; mkdir -p "$dir"
  case $role in
    controller) prio=45 ;;
    vision) prio=40 ;;
  esac
  "$BIN/$role" run --config "$OUT/config.toml" --domain "$DOMAIN" --out "$dir" --once \
    --rt-priority "$prio" > "$dir/$role.log" 2>&1 &
  PID[$role]=$!
done
wait "$BPID" || true
for r in controller vision; do
  p=${PID[$r]:-}
  if [ -n "$p" ]; then
    for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    kill -TERM "$p" 2>/dev/null || true
    wait "$p" 2>/dev/null || true
  fi
done
trap - EXIT
sleep 0.5
LEFT=0
"$BIN/biped" leftovers --domain "$DOMAIN" > "$OUT/leftovers.txt" 2>&1 || LEFT=1
python3 - "$OUT" "$CTL_KILLS" "$VIS_KILLS" "$LEFT" "$DURATION" <<'PY'
import json, sys
out, ctl, vis, left, duration = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4] == "1", float(sys.argv[5])
s = json.load(open(f"{out}/summary.json"))
ok = True
print(f"chaos: {duration:.0f} s in real time, {ctl + vis} SIGKILLs ({ctl} controller, {vis} vision), each restarted after 0-5 s")
good = s["fall"] is None and s["error"] is None and s["sim_time_s"] >= duration - 1e-6
ok &= good
print(f"  simulated {s['sim_time_s']:.1f} s, {s['steps']} steps, fall {s['fall']}, error {s['error']} {'ok' if good else 'FAIL'}")
announced = sum("the fallback holds the robot" in l for l in open(f"{out}/plant.log"))
n = s["fallback_entries"]
# A controller killed before it took the robot back (still starting, or answering while the
# fallback of the kill before finishes its step) leaves no silence of its own to fall back
# from. In charge: the first controller, and each whose "took over" line in plant.log is
# followed by "fallback ends" before the fallback holds the robot again.
seen = set(s["controllers"])
charge, pending = set(s["controllers"][:1]), None
for line in open(f"{out}/plant.log"):
    if " took over at " in line:
        pending = int(line.split()[2])
    elif "fallback ends" in line and pending is not None:
        charge.add(pending)
        pending = None
    elif "the fallback holds the robot" in line:
        pending = None
victims = [int(r.split(",")[2]) for r in open(f"{out}/kills.csv").read().split()[1:]
           if r.split(",")[1] == "controller" and r.split(",")[2]]
in_charge = sum(v in charge for v in victims)
good = n == announced and n >= in_charge
ok &= good
print(f"  fallbacks counted {n}, announced {announced}, for {in_charge} kills of a controller in "
      f"charge ({ctl - in_charge} killed before they took it back; {n - in_charge} other silences; "
      f"{s['fallback_periods']} periods in all), {len(seen)} controllers seen "
      f"{'ok' if good else 'FAIL'}")
kills = [r.split(",") for r in open(f"{out}/kills.csv").read().split()[1:]]
restarts, lived, quick, resumed = 0, 0, 0, 0
for k, (t, role, _, delay) in enumerate(kills):
    if role != "vision":
        continue
    restarts += 1
    up = float(t) + float(delay)
    later = [float(x[0]) for x in kills[k + 1:] if x[1] == "vision"]
    if (later[0] if later else duration) - up < 3.0:
        continue
    lived += 1
    log = open(f"{out}/vision-{k}/vision.log").read()
    resumed += "the search starts at the ψ saved at" in log
    first = [l for l in log.splitlines() if "first valid ψ at" in l]
    quick += bool(first) and float(first[0].split(", ")[1].split()[0]) <= 2.0
good = quick == lived
ok &= good
print(f"  vision restarts: {restarts}; of the {lived} that lived 3 s or more, {quick} re-acquired "
      f"within 2 s, {resumed} from the ψ saved before {'ok' if good else 'FAIL'}")
print(f"  plant: {s['periods']} periods, {s['deadline_misses']} deadline misses, drift {1e3 * s['drift_s']:.2f} ms")
print(f"  shared memory left: {'yes (FAIL), see leftovers.txt' if left else 'none ok'}")
ok &= not left
print("chaos: " + ("every bar holds" if ok else "FAILED"))
sys.exit(0 if ok else 1)
PY
