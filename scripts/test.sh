#!/usr/bin/env bash
# Runs every gate and every test. On a fresh machine it first installs libtorch (PyPI torch
# into a cached venv) and builds; later runs reuse both. Extra arguments go to `cargo test`.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$hp_root"
bash scripts/lint.sh
# Release profile: the real-mesh tests and libtorch run at useful speed, and the run
# command (scripts/run.sh) shares the same build.
cargo test --release --all-targets "$@"
cargo test --release --doc "$@"
