#!/usr/bin/env bash
# The Python client's checks (clients/python): installs the client into a cached venv of
# its pinned test environment (clients/python/requirements-test.txt) as a user would,
# with `pip install`, then runs mypy --strict and its pytest suite, which starts the
# release build's server (HP_BINARY, default target/release/human-perspective: build it
# first, as scripts/test.sh does). Extra arguments go to pytest.
#
# The venv is ~/.cache/human-perspective/python-client-<hash of the requirements>, shared
# by every clone; HP_PYTHON_CLIENT_VENV=/some/dir overrides it.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
source "$hp_root/scripts/cached-venv.sh"
cd "$hp_root"

client="clients/python"
requirements="$client/requirements-test.txt"
venv="${HP_PYTHON_CLIENT_VENV:-$hp_cache_root/python-client-$(sha256sum "$requirements" | cut -c1-12)}"
# The stamp names pytest's pin; the venv's name changes with any pin of the file.
hp_cached_venv "$venv" "$(grep '^pytest==' "$requirements")" \
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$requirements"

# Runs of several clones on one machine share the venv: each holds it while it reinstalls
# the client and tests it.
exec {run_lock}>"$venv.run.lock"
flock "$run_lock"
# Anew on every run: the client as this checkout has it. --no-build-isolation builds with
# the venv's pinned setuptools (no download); `pip check` then fails if the client needs a
# package the pinned environment lacks.
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-build-isolation \
    --force-reinstall --no-deps "./$client"
"$venv/bin/python" -m pip check >/dev/null

cd "$client"
"$venv/bin/python" -m mypy --strict --no-error-summary src tests examples
HP_BINARY="${HP_BINARY:-$hp_root/target/release/human-perspective}" \
    "$venv/bin/python" -m pytest -p no:cacheprovider "$@"
