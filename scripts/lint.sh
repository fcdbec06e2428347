#!/usr/bin/env bash
# The tidiness gates (scripts/test.sh runs them first, so CI does): rustfmt, a 120-column
# ceiling for what rustfmt cannot wrap (strings, comments), clippy with warnings denied, and
# rustdoc with broken intra-doc links denied. Each failure names the file and line.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$hp_root"

cargo fmt --all --check

too_long="$(git ls-files '*.rs' | xargs awk 'length > 120 { printf "%s:%d: %d columns\n", FILENAME, FNR, length }')"
if [ -n "$too_long" ]; then
    echo "lines over 120 columns (rustfmt keeps code within 100; split the string or comment):" >&2
    echo "$too_long" >&2
    exit 1
fi

# --release: the test build's profile, so build scripts (torch-sys) are not built twice.
cargo clippy --release --all-targets --quiet -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc --release --no-deps --quiet
