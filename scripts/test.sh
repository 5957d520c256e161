#!/usr/bin/env bash
# The test command of README.md: `bash scripts/test.sh`.
# 1. A Python venv with Pinocchio (PyPI `pin`), the independent dynamics reference, in target/pyenv.
# 2. The whole workspace's tests, release build (the dynamics tests integrate seconds of motion).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/pyenv.sh
cargo build --release --workspace --all-targets
cargo test --release --workspace
