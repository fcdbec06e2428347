#!/usr/bin/env bash
# Checks that the installers the tests call take turns (issue 26): two concurrent runs of
# scripts/apt-install.sh, and two of hp_cached_venv (scripts/cached-venv.sh) for one venv,
# with stand-ins for apt-get, dpkg-query, sudo and python3 that take a second to "install"
# and record any install that overlaps another. The stand-ins' detector is checked first on
# two installs run without the installers (they must be seen to overlap), so the checks can
# fail. Run by scripts/test.sh; needs only bash and flock.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
fake="$work/bin"
mkdir -p "$fake"
log="$work/log"
: >"$log"

# An install that takes a second and notes whether another was running meanwhile.
cat >"$fake/slow-install" <<'EOF'
#!/usr/bin/env bash
state="$HP_CHECK_STATE"
if ! mkdir "$state/busy" 2>/dev/null; then
    echo overlap >>"$state/log"
    exit 1
fi
sleep 1
for thing in "$@"; do touch "$state/installed-$thing"; echo "install $thing" >>"$state/log"; done
rmdir "$state/busy"
EOF
# apt-get: `install -y -q PACKAGE...` (options skipped), `update` does nothing.
cat >"$fake/apt-get" <<'EOF'
#!/usr/bin/env bash
packages=()
seen_install=0
for a in "$@"; do
    case "$a" in
        install) seen_install=1 ;;
        -*|DPkg::*) ;;
        *) [ "$seen_install" = 1 ] && packages+=("$a") ;;
    esac
done
[ "$seen_install" = 1 ] || exit 0
exec slow-install "${packages[@]}"
EOF
# dpkg-query -W -f=... PACKAGE: installed once slow-install made it.
cat >"$fake/dpkg-query" <<'EOF'
#!/usr/bin/env bash
package="${*: -1}"
[ -f "$HP_CHECK_STATE/installed-$package" ] && printf 'install ok installed'
exit 0
EOF
cat >"$fake/sudo" <<'EOF'
#!/usr/bin/env bash
[ "${1:-}" = "-n" ] && shift
exec "$@"
EOF
# python3 -m venv DIR makes DIR/bin/python, whose `-m pip install ... SPEC` is slow-install.
cat >"$fake/python3" <<'EOF'
#!/usr/bin/env bash
if [ "$1" = "-m" ] && [ "$2" = "venv" ]; then
    mkdir -p "$3/bin"
    cp "$0" "$3/bin/python"
    exit 0
fi
if [ "$1" = "-m" ] && [ "$2" = "pip" ]; then
    spec="${*: -1}"
    [ "$spec" = "pip" ] && exit 0
    exec slow-install "$spec"
fi
exit 0
EOF
chmod +x "$fake"/*
export PATH="$fake:$PATH" HP_CHECK_STATE="$work" TMPDIR="$work"

fail() {
    echo "check-installers: $*" >&2
    cat "$log" >&2
    exit 1
}

# The detector: two bare installs at once overlap.
slow-install a &
slow-install b &
wait || true
grep -q overlap "$log" || fail "two concurrent bare installs were not seen to overlap"
rm -f "$work"/installed-*
: >"$log"

# Two apt-install.sh at once: one installs, the other waits and finds it installed.
bash "$root/scripts/apt-install.sh" pkg-under-test &
bash "$root/scripts/apt-install.sh" pkg-under-test &
wait
! grep -q overlap "$log" || fail "two apt-install.sh runs installed at the same time"
[ "$(grep -c 'install pkg-under-test' "$log")" = 1 ] || fail "apt-install.sh installed more than once"
: >"$log"

# Two hp_cached_venv for one venv at once: one installs, the other finds the stamp.
venv="$work/venv"
(source "$root/scripts/cached-venv.sh" && hp_cached_venv "$venv" "tool==1.0") &
(source "$root/scripts/cached-venv.sh" && hp_cached_venv "$venv" "tool==1.0") &
wait
! grep -q overlap "$log" || fail "two hp_cached_venv runs installed into one venv at once"
[ "$(grep -c 'install tool==1.0' "$log")" = 1 ] || fail "hp_cached_venv installed more than once"
echo "check-installers: concurrent apt-install.sh and hp_cached_venv runs take turns"
