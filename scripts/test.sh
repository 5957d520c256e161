#!/usr/bin/env bash
# The test command of README.md: `bash scripts/test.sh`.
# 1. A Python venv with Pinocchio (PyPI `pin`), the independent dynamics reference, in target/pyenv.
#    It also holds `websockets`, the Foxglove client of the live-view test.
# 2. iceoryx2's CLI (`iox2`) in target/tools, which a test drives against a live run.
# 3. Chromium (Debian) and playwright-core (npm, into target/node) for the browser test of
#    gait.html.
# 4. The whole workspace's tests, release build (the dynamics tests integrate seconds of motion).
#    `cargo build --all-targets` first: `cargo test` alone builds the binaries only of the
#    packages whose tests it runs, and the tests start every member's binaries (the bridge's,
#    the live view's). Both commands select the same targets' dependencies (dev-dependencies
#    included), so they resolve one feature set and the second compiles nothing again.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
source scripts/pyenv.sh
source scripts/tools.sh
source scripts/browser.sh
cargo build --release --workspace --all-targets
cargo test --release --workspace --no-fail-fast
echo "tests: $(($(date +%s) - start)) s wall"
