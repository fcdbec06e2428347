#!/usr/bin/env bash
# Installs what the build needs and is missing: a Python venv holding PyPI's torch wheel
# (which carries libtorch). Idempotent; prints the venv's path on stdout's last line.
#
# The venv lives in a per-user cache keyed by the torch version, so every clone of the
# project shares one 5 GB install (the first install takes a while). Override with
# HP_TORCH_VENV=/some/dir.
set -euo pipefail

TORCH_VERSION="2.15.0"
source "$(dirname "${BASH_SOURCE[0]}")/cached-venv.sh"
venv="${HP_TORCH_VENV:-$hp_cache_root/torch-$TORCH_VERSION}"
hp_cached_venv "$venv" "torch==$TORCH_VERSION" \
    "$venv/bin/python" -W ignore -c "import torch; assert torch.__version__.startswith('$TORCH_VERSION'), torch.__version__"
echo "$venv"
