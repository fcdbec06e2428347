#!/usr/bin/env bash
# Runs every gate and every test. On a fresh machine it first installs libtorch (PyPI torch
# into a cached venv) and builds; later runs reuse both. The tests install what else they
# need when it is missing (Debian's chromium and postgresql). Extra arguments go to
# `cargo test`.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$hp_root"
bash scripts/lint.sh
# The book (docs/, mdBook) into target/book; tests/docs.rs builds it again and follows its links.
bash scripts/book.sh
# The installers the tests call take turns when run at once (a fresh machine's first run).
bash scripts/check-installers.sh
# Release profile: the real-mesh tests and libtorch run at useful speed, and the run
# command (scripts/run.sh) shares the same build.
cargo test --release --all-targets "$@"
# The Python client (clients/python): its pytest suite against this build's server.
bash scripts/python-client.sh
cargo test --release --doc "$@"
# The service's suites again, on PostgreSQL (issue 15): a throw-away cluster that
# scripts/postgres.sh starts (installing Debian's server when it is missing) and stops, each
# test server on a database of its own. The scale-out suite ran on PostgreSQL above (it
# starts its own cluster), and the browser's drive the same routes as the studio suite.
bash scripts/postgres.sh run -- cargo test --release --test service "$@" -- \
    --skip scale_out:: --skip studio_browser::
# scripts/run.sh must find this build ready: the binary the tests used is the one it runs.
stale="$(cargo build --release --message-format=json 2>/dev/null | grep -c '"fresh":false' || true)"
if [ "$stale" != "0" ]; then
    echo "cargo build --release recompiled $stale crates after the tests: scripts/run.sh would" \
        "not share the test build (do the dev-dependencies' features differ? see Cargo.toml)" >&2
    exit 1
fi
