#!/usr/bin/env bash
# Runs the main job: the HTTP service with its embedded defaults — SQLite under ./data,
# listening on 127.0.0.1:8080 — and prints where it listens and where the API description
# is. On a fresh machine it first installs libtorch and builds; later runs start at once.
# Extra arguments go to `serve` (see `human-perspective serve --help`; HP_* env works too).
# The command-line drawing of the example is `human-perspective contours` (README).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$hp_root"
# Cargo's own progress says what it is doing: on a fresh clone it compiles for several
# minutes (hundreds of crates), later runs print one line.
echo "run.sh: building the release binary (cargo build --release; the first build takes minutes)" >&2
cargo build --release
exec ./target/release/human-perspective serve "$@"
