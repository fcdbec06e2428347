#!/usr/bin/env bash
# Prints the path of a `patchelf` executable on stdout's last line, for the container test
# (tests/container.rs rewrites a binary's rpath with it). Uses the one on PATH if any, else
# installs PyPI's patchelf wheel into a cached venv (no root needed, like torch and
# schemathesis). Override the venv with HP_PATCHELF_VENV=/some/dir.
set -euo pipefail

if command -v patchelf >/dev/null 2>&1; then
    command -v patchelf
    exit 0
fi
VERSION="0.17.2.4"
cache_root="${XDG_CACHE_HOME:-${HOME:-/tmp}/.cache}/human-perspective"
venv="${HP_PATCHELF_VENV:-$cache_root/patchelf-$VERSION}"
source "$(dirname "${BASH_SOURCE[0]}")/cached-venv.sh"
hp_cached_venv "$venv" "patchelf==$VERSION" "$venv/bin/patchelf" --version
echo "$venv/bin/patchelf"
