#!/usr/bin/env bash
# Installs what the build needs and is missing: a Python venv holding PyPI's torch wheel
# (which carries libtorch). Idempotent; prints the venv's path on stdout's last line.
#
# The venv lives in a per-user cache keyed by the torch version, so every clone of the
# project shares one 5 GB install. Override with HP_TORCH_VENV=/some/dir.
set -euo pipefail

TORCH_VERSION="2.15.0"
cache_root="${XDG_CACHE_HOME:-${HOME:-/tmp}/.cache}/human-perspective"
venv="${HP_TORCH_VENV:-$cache_root/torch-$TORCH_VERSION}"
stamp="$venv/.hp-torch-$TORCH_VERSION-ok"

if [ ! -f "$stamp" ]; then
    python="$(command -v python3 || true)"
    if [ -z "$python" ]; then
        echo "bootstrap: python3 is required to install libtorch (PyPI torch==$TORCH_VERSION)" >&2
        exit 1
    fi
    echo "bootstrap: installing torch==$TORCH_VERSION into $venv (first run only, ~5 GB)" >&2
    mkdir -p "$(dirname "$venv")"
    "$python" -m venv "$venv"
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --upgrade pip >&2
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "torch==$TORCH_VERSION" >&2
    "$venv/bin/python" -c "import torch; assert torch.__version__.startswith('$TORCH_VERSION'), torch.__version__" >&2
    touch "$stamp"
fi
echo "$venv"
