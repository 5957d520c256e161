#!/usr/bin/env bash
# The main job of README.md: `bash scripts/run.sh`.
# Builds the four binaries it runs (plant, vision, controller and the launcher biped; not the
# bridges), then walks the robot with plant, vision and controller as three processes over
# iceoryx2 shared memory (lockstep), for D = 25 and D = 50, writes the reports, logs, pictures
# and timing reports under out/run/d25 and out/run/d50 (BIPED_OUT changes out/run), and sets
# both runs beside the paper's Section 5 in out/run/section5.md. Extra arguments go to
# `biped run` (e.g. --mode realtime, --source truth).
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
cargo build --release -p plant -p vision -p controller -p biped --bins
built=$(date +%s)
out="${BIPED_OUT:-out/run}"
for d in 25 50; do
  target/release/biped run --d "$d" --out "$out/d$d" "$@"
done
target/release/biped compare "$out/d25" "$out/d50" --out "$out"
end=$(date +%s)
echo "main job: $((end - start)) s wall ($((built - start)) s build, $((end - built)) s the runs)"
