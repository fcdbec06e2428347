# Sourced by scripts that need a Python package from PyPI: `hp_cached_venv DIR SPEC [CHECK...]`
# installs the pip requirement SPEC into the venv DIR unless a stamp says it is there, runs
# the optional CHECK command, and only then writes the stamp. Progress goes to stderr.
# `hp_cache_root` is where the venvs live by default: one per user, shared by every clone.
hp_cache_root="${XDG_CACHE_HOME:-${HOME:-/tmp}/.cache}/human-perspective"
hp_cached_venv() {
    local venv="$1" spec="$2"
    local stamp="$venv/.hp-$(echo "$spec" | tr -c 'A-Za-z0-9.=\n' '-' | sed 's/==/-/')-ok"
    [ -f "$stamp" ] && return 0
    local python
    python="$(command -v python3 || true)"
    if [ -z "$python" ]; then
        echo "python3 is required to install $spec from PyPI" >&2
        return 1
    fi
    mkdir -p "$(dirname "$venv")"
    # One install per venv at a time: test processes that need the same tool at once (on a
    # fresh machine) take turns on a lock file; the second finds the stamp the first wrote.
    local lock
    exec {lock}>"$venv.lock"
    flock "$lock"
    if [ ! -f "$stamp" ]; then
        echo "installing $spec into $venv (first run only)" >&2
        "$python" -m venv "$venv"
        "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --upgrade pip >&2
        "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "$spec" >&2
        if [ "$#" -gt 2 ]; then
            "${@:3}" >&2
        fi
        touch "$stamp"
    fi
    exec {lock}>&-
}
