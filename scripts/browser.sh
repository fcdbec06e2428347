#!/usr/bin/env bash
# Installs Debian's Chromium and ChromeDriver for the studio's browser tests
# (tests/studio_browser.rs) when they are missing, and prints their paths on stdout's last
# line as `CHROMIUM CHROMEDRIVER`. Idempotent; needs root or sudo only on the first run.
# HP_CHROMIUM / HP_CHROMEDRIVER point at other binaries instead.
set -euo pipefail

chromium="${HP_CHROMIUM:-/usr/bin/chromium}"
chromedriver="${HP_CHROMEDRIVER:-/usr/bin/chromedriver}"
if [ ! -x "$chromium" ] || [ ! -x "$chromedriver" ]; then
    if [ -n "${HP_CHROMIUM:-}${HP_CHROMEDRIVER:-}" ]; then
        echo "HP_CHROMIUM/HP_CHROMEDRIVER name a missing binary: $chromium $chromedriver" >&2
        exit 1
    fi
    echo "installing Debian's chromium and chromium-driver (the studio's browser tests)..." >&2
    bash "$(dirname "${BASH_SOURCE[0]}")/apt-install.sh" chromium chromium-driver
fi
"$chromium" --version >&2
echo "$chromium $chromedriver"
