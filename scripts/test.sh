#!/usr/bin/env bash
# The test command of README.md: `bash scripts/test.sh`.
# 1. A Python venv with Pinocchio (PyPI `pin`), the independent dynamics reference, in target/pyenv.
#    It also holds `websockets`, the Foxglove client of the live-view test.
# 2. iceoryx2's CLI (`iox2`) in target/tools, which a test drives against a live run.
# 3. Chromium (Debian) and playwright-core (npm, into target/node) for the browser test of
#    gait.html.
# 4. The whole workspace's tests, release build (the dynamics tests integrate seconds of motion).
#    One cargo command builds everything the tests run (every member's binaries included) with
#    one feature set, so no dependency is compiled twice; the benches are compiled by
#    `cargo clippy --all-targets` in .ci/run and built when they are run.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
source scripts/pyenv.sh
source scripts/tools.sh
source scripts/browser.sh
cargo test --release --workspace --no-fail-fast
echo "tests: $(($(date +%s) - start)) s wall"
