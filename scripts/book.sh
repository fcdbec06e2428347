#!/usr/bin/env bash
# Builds the documentation book (docs/, an mdBook: docs/SUMMARY.md lists its chapters) into
# target/book, or the directory given: open target/book/index.html.
#
#   scripts/book.sh              # target/book
#   scripts/book.sh /tmp/book    # elsewhere (tests/docs.rs builds into a temporary one)
#
# A pinned mdBook is installed first when missing (cargo install, about 90 s on 2 cores)
# into the per-user cache, ~/.cache/human-perspective/mdbook-VERSION, shared by every
# clone; HP_MDBOOK=/path/to/mdbook uses another.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
version="0.5.4"
source "$root/scripts/cached-venv.sh" # hp_cache_root
mdbook="${HP_MDBOOK:-}"
if [ -z "$mdbook" ]; then
    dir="$hp_cache_root/mdbook-$version"
    mdbook="$dir/bin/mdbook"
    mkdir -p "$dir"
    # Test processes that need it at once (a fresh machine) take turns; the later ones find
    # the stamp the first wrote.
    exec {lock}>"$dir.lock"
    flock "$lock"
    if [ ! -f "$dir/.hp-ok" ]; then
        echo "installing mdbook $version into $dir (first run only)" >&2
        # Its own target dir: not the project's (CARGO_TARGET_DIR may point there).
        build="$(mktemp -d)"
        CARGO_TARGET_DIR="$build" cargo install --quiet --locked mdbook --version "$version" \
            --no-default-features --features search --root "$dir" >&2
        rm -rf "$build"
        "$mdbook" --version >&2
        touch "$dir/.hp-ok"
    fi
    exec {lock}>&-
fi
out="${1:-$root/target/book}"
"$mdbook" build "$root/docs" --dest-dir "$(realpath -m "$out")"
