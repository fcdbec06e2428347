#!/usr/bin/env bash
# Installs Debian packages for the tests' installers (scripts/browser.sh, scripts/postgres.sh),
# one installer at a time: test processes that need a package at once (the two browser tests
# on a fresh machine) take turns on a lock file, so the second finds the first's install done
# instead of apt's lock held (`Could not get lock /var/lib/apt/lists/lock`). A fresh machine's
# package lists may be empty or stale: an install that fails is retried after an update.
# Usage: apt-install.sh PACKAGE... (as root, or with passwordless sudo).
set -euo pipefail
[ "$#" -gt 0 ] || { echo "usage: $0 PACKAGE..." >&2; exit 2; }
sudo=""
if [ "$(id -u)" != "0" ]; then
    command -v sudo >/dev/null 2>&1 || {
        echo "installing $* needs root: apt-get install $*" >&2
        exit 1
    }
    sudo="sudo -n"
fi
exec 9>"${TMPDIR:-/tmp}/human-perspective-apt.lock"
flock 9
missing=()
for package in "$@"; do
    dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" ||
        missing+=("$package")
done
[ "${#missing[@]}" -gt 0 ] || exit 0
apt=(env DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600)
$sudo "${apt[@]}" install -y -q "${missing[@]}" >&2 ||
    { $sudo "${apt[@]}" update -q >&2 && $sudo "${apt[@]}" install -y -q "${missing[@]}" >&2; }
