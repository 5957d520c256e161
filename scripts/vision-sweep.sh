#!/usr/bin/env bash
# Regenerates docs/vision-sweep/: the walk with ψ from the camera over estimator seeds, each
# sweep's table as `biped sweep` writes it (`<out>/<condition>.md` and `.json`), under the
# command that made it. The sweeps run at nice 10, two runs at a time; on 2 shared cores they
# take hours, so each is run alone and kept in out/sweep/<name>/. Each table also gets a
# picture (`biped sweep --redraw <table>.json` draws it):
#
#   bash scripts/vision-sweep.sh                 # build, run every sweep, write the README
#   bash scripts/vision-sweep.sh d50 untuned     # only these sweeps; the others keep their output
#   bash scripts/vision-sweep.sh --assemble      # only rewrite docs/vision-sweep/ from out/sweep/
#   bash scripts/vision-sweep.sh --list          # the sweeps
#
# A sweep cut short keeps the runs it finished in out/sweep/<name>/<condition>.runs.jsonl (one
# JSON line per run, as it ends); the README lists them as such, under the command.
set -euo pipefail
cd "$(dirname "$0")/.."

NAMES=()
declare -A ARGS
sweep() { NAMES+=("$1"); ARGS[$1]="$2"; }
sweep d25 '--seeds 1-12 --d 25'
sweep d50 '--seeds 1-12 --d 50'
sweep untuned '--seeds 101-112'
sweep hard '--seeds 1-6 --condition noise6,mount,missing'

assemble=0
chosen=()
for a in "$@"; do
  case "$a" in
    --assemble) assemble=1 ;;
    --list) for n in "${NAMES[@]}"; do echo "$n: biped sweep ${ARGS[$n]}"; done; exit 0 ;;
    *) [[ -n "${ARGS[$a]+x}" ]] || { echo "unknown sweep $a (see --list)" >&2; exit 2; }; chosen+=("$a") ;;
  esac
done
[[ ${#chosen[@]} -gt 0 ]] || chosen=("${NAMES[@]}")

if [[ $assemble == 0 ]]; then
  cargo build --release -p biped
  for n in "${chosen[@]}"; do
    mkdir -p "out/sweep/$n"
    git rev-parse --short HEAD > "out/sweep/$n/.commit"
    # shellcheck disable=SC2086
    nice -n 10 target/release/biped sweep ${ARGS[$n]} --threads 2 --out "out/sweep/$n"
  done
fi

doc=docs/vision-sweep
mkdir -p "$doc"
readme=$doc/README.md
{
  echo "# The walk with vision in the loop over estimator seeds"
  echo
  echo "Written by \`bash scripts/vision-sweep.sh\` from the tables \`biped sweep\` wrote (the"
  echo "\`walk\` preset, ψ from the camera at 200 Hz, 100 steps), each under its command, run at"
  echo "\`nice -n 10\` with \`--threads 2\`. \`camera.seed\` and \`estimator.seed\`, set together, seed the camera noise and the estimator;"
  echo "seeds 1–12 are the ones tried before, 101–112 were never tuned on. The per-run files are"
  echo "beside this one (\`<sweep>-<condition>.md\`, \`.json\`). The speed line under each table is"
  echo "wall-clock of two runs at once at nice 10 on a shared machine: not a speed measurement"
  echo "(\`cargo bench -p biped --bench vision_loop\` is). Under each table its picture, the ψ error"
  echo "of every run, drawn from the table's JSON by \`biped sweep --redraw\`."
  for n in "${NAMES[@]}"; do
    out=out/sweep/$n
    echo
    echo "## \`biped sweep ${ARGS[$n]} --threads 2 --out $out\`"
    echo
    found=0
    # Every condition a sweep started has its runs.jsonl; a finished one also its table.
    for j in "$out"/*.runs.jsonl; do
      [[ -e "$j" ]] || continue
      found=1
      c=$(basename "$j" .runs.jsonl)
      commit=$(cat "$out/.commit" 2>/dev/null || echo unknown)
      if [[ -e "$out/$c.md" ]]; then
        cp "$out/$c.md" "$doc/$n-$c.md"
        cp "$out/$c.json" "$doc/$n-$c.json"
        rm -f "$doc/$n-$c.runs.jsonl"
        # The table's picture, drawn from its JSON (the same as the sweep's own .svg).
        target/release/biped sweep --redraw "$doc/$n-$c.json" > /dev/null
        echo "(run at commit $commit)"
        echo
        sed 's/^## /### /' "$out/$c.md"
        echo
        echo "![ψ error per run, $n $c]($n-$c.svg)"
        echo
        continue
      fi
      cp "$j" "$doc/$n-$c.runs.jsonl"
      echo "Not finished (run at commit $commit). The runs of condition $c it had ended, one JSON line each as the command wrote them (\`$n-$c.runs.jsonl\`), in a table made from those lines:"
      echo
      python3 - "$j" <<'EOF'
import json, sys
runs = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
print("| D | seed | steps | stopped | valid ψ | lost (nv / occ / nc) | implausible | refused | held / τh = 0 | error mean / p95 mm |")
print("|---|---|---|---|---|---|---|---|---|---|")
for r in sorted(runs, key=lambda r: (r["d"], r["seed"])):
    print(f"| {r['d']:g} | {r['seed']} | {r['steps']} | {r['stopped'] or 'no'} | {r['valid']} / {r['frames']} | "
          f"{r['lost']} ({r['not_visible']} / {r['occluded']} / {r['not_converged']}) | {r['implausible']} | "
          f"{r['refused']} | {r['held']} / {r['dropped']} | {r['error_mean_mm']:.2f} / {r['error_p95_mm']:.2f} |")
print(f"\n{len(runs)} runs ended, {sum(1 for r in runs if not r['stopped'])} of them without a stop.")
EOF
      echo
    done
    [[ $found == 1 ]] || { echo "Not run yet."; echo; }
  done
} > "$readme"
echo "wrote $readme"
