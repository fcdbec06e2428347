#!/usr/bin/env bash
# Installs schemathesis (PyPI) for the service's contract test into a cached venv, unless
# it is there already; prints the path of its `schemathesis` executable on stdout's last
# line. Override the venv with HP_SCHEMATHESIS_VENV=/some/dir.
set -euo pipefail

VERSION="4.32.5"
cache_root="${XDG_CACHE_HOME:-${HOME:-/tmp}/.cache}/human-perspective"
venv="${HP_SCHEMATHESIS_VENV:-$cache_root/schemathesis-$VERSION}"
source "$(dirname "${BASH_SOURCE[0]}")/cached-venv.sh"
hp_cached_venv "$venv" "schemathesis==$VERSION" "$venv/bin/schemathesis" --version
echo "$venv/bin/schemathesis"
