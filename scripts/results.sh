#!/usr/bin/env bash
# Regenerates docs/results.md: every table in it is the output of the command printed above
# it, run here at HEAD. Each section is also kept in docs/results/<name>.md, so one section
# can be rerun alone:
#
#   bash scripts/results.sh                 # every section (about an hour on 2 cores)
#   bash scripts/results.sh ipc stand       # only these; the others keep their last output
#   bash scripts/results.sh --list          # the sections
#   bash scripts/results.sh --no-build ipc  # without building the workspace first (the
#                                           # bridge's Zenoh takes minutes): the binaries
#                                           # the sections run must be built
#
# Benchmarks measure ratios against a baseline taken in the same run; on a shared machine
# rerun when it is quiet.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/pyenv.sh
source scripts/tools.sh

# Each section: a name, a title, the command (run with bash -c; its stdout is the body),
# whether that stdout is markdown (else it is kept as text) and, if the command also draws
# the table as a picture, the picture's path under docs/ (linked under the table).
NAMES=()
declare -A TITLE CMD FORMAT FIGURE
section() { NAMES+=("$1"); TITLE[$1]="$2"; CMD[$1]="$3"; FORMAT[$1]="$4"; FIGURE[$1]="${5:-}"; }
section pinocchio 'Dynamics against Pinocchio' \
  'cargo test -q --release -p biped-tests --test pinocchio -- --nocapture --test-threads=1 2>&1 | grep -E '\''over [0-9]+ states|^  '\'' | sed '\''s/^[.]//'\''' text
section dynamics 'Dynamics speed against Pinocchio'\''s C++' \
  'cargo bench -q -p model --bench dynamics 2>/dev/null' text
section sim_speed 'In-process simulation speed' \
  'cargo bench -q -p biped --bench sim_speed 2>/dev/null' text
section ipc 'IPC round trips between two processes' \
  'target/release/ipc-latency --iters 50000 --figure docs/figures/ipc.svg 2>/dev/null' text figures/ipc.svg
section stand 'Standing with τh alone, K_p sweep' \
  'target/release/biped stand 2>/dev/null' text
section paper 'The printed law on our body (config paper)' \
  'target/release/biped walk --config paper --d 25 --d 50 --out target/results/paper 2>/dev/null' text
section gait 'The gait: ablation and robustness' \
  'target/release/biped gait-table 2>/dev/null' text
section section5 'The paper'\''s Section 5 beside ours' \
  'target/release/biped section5 --source truth --source vision --out docs/figures/section5 2>/dev/null' text
section fallback 'Controller gaps in-process: the plant'\''s fallback holds the robot, a new walk takes over' \
  'target/release/biped fallback-table --gaps 0,0.3,1,2,10,60 --over-steps 1 --hold 0,0.05 --figure docs/figures/fallback/gaps.svg 2>/dev/null' markdown figures/fallback/gaps.svg
section main_job 'The main job: three processes, ψ from the camera, 100 steps at D = 25 and 50' \
  'BIPED_OUT=target/results/run bash scripts/run.sh 2>/dev/null | grep -vE '\''^ *(report|timing|logs|pictures) '\''' text
section processes 'Three processes: lockstep speed and determinism, real time with the camera' \
  'cargo bench -q -p biped --bench processes 2>/dev/null | sed -n '\''/=== results ===/,$p'\''' text
section observers 'What an extra subscriber (iox2 hz) costs the loop' \
  'cargo bench -q -p biped --bench observers -- --figure "$PWD/docs/figures/observers.svg" 2>/dev/null | sed -n '\''/=== results/,$p'\''' markdown figures/observers.svg
section logging 'The MCAP log: cost and size' \
  'BIPED_ROUNDS=11 cargo bench -q -p biped --bench logging -- --figure "$PWD/docs/figures/logging.svg" 2>/dev/null | sed -n '\''/=== results ===/,$p'\''' text figures/logging.svg
section vision 'The estimators per frame, on a recorded walk' \
  'cargo bench -q -p vision 2>/dev/null' text
section estimators 'A walk with each estimator behind the seam (estimator.kind), ψ from the camera, 100 steps at D = 25 and 50, in process' \
  'for k in ga pnp; do echo "estimator.kind = \"$k\":"; target/release/biped walk --d 25 --d 50 --source vision --set "estimator.kind=\"$k\"" --out target/results/estimator-$k 2>/dev/null | grep -E "^D = |ψ"; echo; done' text

mkdir -p docs/results target/results
if [ "${1:-}" = "--list" ]; then
  for name in "${NAMES[@]}"; do echo "$name: ${TITLE[$name]}"; done
  exit 0
fi
if [ "${1:-}" = "--no-build" ]; then
  shift
else
  cargo build --release --workspace --all-targets -q
fi

want=" $* "
for name in "${NAMES[@]}"; do
  title="${TITLE[$name]}" cmd="${CMD[$name]}" format="${FORMAT[$name]}" figure="${FIGURE[$name]}"
  if [ $# -gt 0 ] && [[ "$want" != *" $name "* ]]; then continue; fi
  echo "== $name: $cmd" >&2
  body="$(bash -c "$cmd")"
  {
    echo "## $title"
    echo
    echo '```sh'
    echo "$cmd"
    echo '```'
    echo
    if [ "$format" = markdown ]; then echo "$body"; else echo '```text'; echo "$body"; echo '```'; fi
    echo
    if [ -n "$figure" ]; then echo "The same as a picture (drawn by the command): [$figure]($figure)"; echo; fi
    echo "(run $(date -u +%Y-%m-%d) at $(git rev-parse --short HEAD)$(git diff --quiet HEAD -- . ':!docs' || echo ', with local changes'))"
  } >"docs/results/$name.md"
done

{
  echo "# Results"
  echo
  echo "Generated by \`bash scripts/results.sh\`: each table is the output of the command above it,"
  echo "run on this project's 2-core shared machine. Rerun a section with"
  echo "\`bash scripts/results.sh NAME\` (\`--list\` names them). Further tables, each under its"
  echo "command: [docs/section5.md](section5.md) (the Section 5 study),"
  echo "[docs/vision-sweep/](vision-sweep/README.md) (the walk over estimator seeds),"
  echo "[docs/vision-profile.md](vision-profile.md) (where the estimator's time goes),"
  echo "[docs/estimators.md](estimators.md) (the estimators behind one seam, side by side),"
  echo "[docs/fallback.md](fallback.md) (controller gaps), [docs/bridge.md](bridge.md) (two hosts),"
  echo "[docs/live-view.md](live-view.md) (the live view)."
  echo
  missing=()
  for name in "${NAMES[@]}"; do [ -f "docs/results/$name.md" ] || missing+=("$name"); done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "Sections not generated yet (\`bash scripts/results.sh ${missing[*]}\` makes them): ${missing[*]}."
    echo
  fi
  for name in "${NAMES[@]}"; do
    [ -f "docs/results/$name.md" ] && { cat "docs/results/$name.md"; echo; }
  done
} >docs/results.md
echo "wrote docs/results.md" >&2
