#!/usr/bin/env bash
# The main job of README.md: `bash scripts/run.sh`.
# Builds the workspace, then walks the robot with plant, vision and controller as three
# processes over iceoryx2 shared memory (lockstep), for D = 25 and D = 50, and writes the
# reports, logs, pictures and timing reports under out/run/d25 and out/run/d50 (BIPED_OUT
# changes out/run). Extra arguments go to `biped run` (e.g. --mode realtime, --source truth).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --workspace --bins
out="${BIPED_OUT:-out/run}"
for d in 25 50; do
  target/release/biped run --d "$d" --out "$out/d$d" "$@"
done
target/release/biped compare "$out/d25" "$out/d50" --out "$out"
