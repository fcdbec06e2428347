#!/usr/bin/env bash
# Installs a pinned PyPI tool the tests use into a cached venv, unless it is there already,
# and prints the path of its executable on stdout's last line:
#
#   scripts/pypi-tool.sh schemathesis            # the service's contract test
#   scripts/pypi-tool.sh openapi-spec-validator  # the committed openapi.yaml's validity
#   scripts/pypi-tool.sh patchelf                # the container test (one on PATH wins)
#
# The venv is ~/.cache/human-perspective/NAME-VERSION (shared by every clone, like torch's);
# HP_<NAME>_VENV=/some/dir overrides it (e.g. HP_SCHEMATHESIS_VENV).
set -euo pipefail

name="${1:-}"
case "$name" in
    schemathesis) version="4.32.5" check="--version" ;;
    openapi-spec-validator) version="0.7.2" check="--help" ;;
    patchelf)
        version="0.17.2.4" check="--version"
        if command -v patchelf >/dev/null 2>&1; then
            command -v patchelf
            exit 0
        fi
        ;;
    *)
        echo "usage: $0 schemathesis|openapi-spec-validator|patchelf" >&2
        exit 2
        ;;
esac
source "$(dirname "${BASH_SOURCE[0]}")/cached-venv.sh"
override="HP_$(echo "$name" | tr 'a-z-' 'A-Z_')_VENV"
venv="${!override:-$hp_cache_root/$name-$version}"
hp_cached_venv "$venv" "$name==$version" "$venv/bin/$name" "$check"
echo "$venv/bin/$name"
