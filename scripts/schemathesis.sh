#!/usr/bin/env bash
# Installs schemathesis (PyPI) for the service's contract test into a cached venv, unless
# it is there already; prints the path of its `schemathesis` executable on stdout's last
# line. Override the venv with HP_SCHEMATHESIS_VENV=/some/dir.
set -euo pipefail

VERSION="4.32.5"
cache_root="${XDG_CACHE_HOME:-${HOME:-/tmp}/.cache}/human-perspective"
venv="${HP_SCHEMATHESIS_VENV:-$cache_root/schemathesis-$VERSION}"
stamp="$venv/.hp-schemathesis-$VERSION-ok"

if [ ! -f "$stamp" ]; then
    python="$(command -v python3 || true)"
    if [ -z "$python" ]; then
        echo "schemathesis.sh: python3 is required to install schemathesis==$VERSION" >&2
        exit 1
    fi
    echo "schemathesis.sh: installing schemathesis==$VERSION into $venv (first run only)" >&2
    mkdir -p "$(dirname "$venv")"
    "$python" -m venv "$venv"
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "schemathesis==$VERSION" >&2
    "$venv/bin/schemathesis" --version >&2
    touch "$stamp"
fi
echo "$venv/bin/schemathesis"
