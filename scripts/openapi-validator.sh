#!/usr/bin/env bash
# Installs openapi-spec-validator (PyPI) into a cached venv, unless it is there already;
# prints the path of its executable on stdout's last line. The contract test runs it on the
# committed openapi.yaml. Override the venv with HP_OPENAPI_VALIDATOR_VENV=/some/dir.
set -euo pipefail

VERSION="0.7.2"
cache_root="${XDG_CACHE_HOME:-${HOME:-/tmp}/.cache}/human-perspective"
venv="${HP_OPENAPI_VALIDATOR_VENV:-$cache_root/openapi-spec-validator-$VERSION}"
source "$(dirname "${BASH_SOURCE[0]}")/cached-venv.sh"
hp_cached_venv "$venv" "openapi-spec-validator==$VERSION" "$venv/bin/openapi-spec-validator" --help
echo "$venv/bin/openapi-spec-validator"
