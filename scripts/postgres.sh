#!/usr/bin/env bash
# Throw-away PostgreSQL clusters for the service's scale-out tests (issue 15, the server's
# `--database postgres://…`; tests/service/common/postgres.rs drives it). `install` and `stop`
# are idempotent; root or sudo is needed only when the server binaries are missing.
#
#   postgres.sh install          installs Debian's `postgresql` unless an `initdb` is found
#                                (newest /usr/lib/postgresql/*/bin first; HP_PG_BINDIR points
#                                at another bindir instead); prints the bindir on stdout's
#                                last line
#   postgres.sh start DIR        a new cluster with its data, unix socket and log inside DIR
#                                (created if missing), trusting user `hp`, on a free
#                                127.0.0.1 port; prints `postgres://hp@127.0.0.1:PORT/postgres`
#                                on stdout's last line and writes it to DIR/url
#   postgres.sh stop DIR         stops DIR's cluster and removes DIR (nothing to do when it is
#                                already stopped or missing)
#   postgres.sh pause DIR        stops DIR's server, keeping its data (a database outage)
#   postgres.sh resume DIR       starts DIR's server again on the port of DIR/url
#   postgres.sh run -- CMD ...   install, start in a fresh temporary DIR, run CMD with
#                                HP_TEST_POSTGRES_URL set to the URL, stop; exits with CMD's
#                                status
#
# The server refuses to run as root: as root, the cluster belongs to the `postgres` system
# user (Debian's package creates it; `nobody` when it is missing), which DIR is chowned to,
# so DIR's parents must be searchable by it (mktemp -d under /tmp is).
set -euo pipefail

me="$(basename "$0")"

die() {
    echo "$me: $*" >&2
    exit 1
}

# The bindir holding initdb, pg_ctl and pg_isready, or nothing (status 1) when none is found.
find_bindir() {
    if [ -n "${HP_PG_BINDIR:-}" ]; then
        [ -x "$HP_PG_BINDIR/initdb" ] || return 1
        echo "$HP_PG_BINDIR"
        return 0
    fi
    local dir
    # Newest major version first (sort -V: 9.6 < 10 < 15 < 16).
    while IFS= read -r dir; do
        if [ -x "$dir/initdb" ] && [ -x "$dir/pg_ctl" ]; then
            echo "$dir"
            return 0
        fi
    done < <(compgen -G '/usr/lib/postgresql/*/bin' | sort -rV)
    return 1
}

do_install() {
    local bindir
    if bindir="$(find_bindir)"; then
        echo "$bindir"
        return 0
    fi
    [ -z "${HP_PG_BINDIR:-}" ] || die "HP_PG_BINDIR names a directory without initdb: $HP_PG_BINDIR"
    echo "installing Debian's postgresql (the service's scale-out tests)..." >&2
    # Several test processes may get here at once: apt-install.sh lets them take turns.
    bash "$(dirname "${BASH_SOURCE[0]}")/apt-install.sh" postgresql
    bindir="$(find_bindir)" || die "postgresql is installed but no initdb is under /usr/lib/postgresql/*/bin"
    echo "$bindir"
}

# A port nothing listens on now (the kernel's pick when python3 is there, else a random one).
free_port() {
    if command -v python3 >/dev/null 2>&1 &&
        python3 -c 'import socket
s = socket.socket()
s.bind(("127.0.0.1", 0))
print(s.getsockname()[1])' 2>/dev/null; then
        return 0
    fi
    local port
    while :; do
        port=$((20000 + RANDOM % 40000))
        # A connection that succeeds means the port is taken.
        if ! (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null; then
            echo "$port"
            return 0
        fi
    done
}

# Sets `as_user`, the command prefix that runs initdb and pg_ctl for DIR ($1), and `pg_user`:
# nothing when we are not root; else runuser (or setpriv) as the owner of DIR/data when there
# is one, or as `postgres` (`nobody` when it is missing) for a new cluster.
as_user=()
pg_user=""
pick_user() {
    as_user=()
    pg_user=""
    [ "$(id -u)" = "0" ] || return 0
    if [ -e "$1/data" ]; then
        pg_user="$(stat -c %U "$1/data")"
    elif id -u postgres >/dev/null 2>&1; then
        pg_user=postgres
    else
        pg_user=nobody
    fi
    [ "$pg_user" != "root" ] || die "$1/data belongs to root; PostgreSQL does not run as root"
    if command -v runuser >/dev/null 2>&1; then
        as_user=(runuser -u "$pg_user" --)
    else
        as_user=(setpriv "--reuid=$pg_user" "--regid=$(id -g "$pg_user")" --init-groups --)
    fi
}

# Prints the log's tail on stderr and fails.
fail_with_log() {
    echo "$me: $*; the last lines of $log:" >&2
    tail -n 40 "$log" >&2 || true
    exit 1
}

do_start() {
    local dir="$1" bindir
    bindir="$(find_bindir)" || die "no PostgreSQL server binaries; run \`$me install\` first"
    mkdir -p "$dir"
    dir="$(cd "$dir" && pwd -P)"
    case "$dir" in *"'"* | *\\*) die "DIR must not contain quotes or backslashes: $dir" ;; esac
    # A unix socket's path is at most 107 bytes: DIR/.s.PGSQL.PORT.
    [ "${#dir}" -le 80 ] || die "DIR's path is too long for a unix socket (over 80 bytes): $dir"
    [ ! -e "$dir/data" ] || die "$dir already holds a cluster (\`$me stop $dir\` first)"
    # `stop` removes only directories marked as ours.
    touch "$dir/.hp-postgres"
    log="$dir/log"
    : >>"$log"
    pick_user "$dir"
    if [ -n "$pg_user" ]; then
        chown -R "$pg_user:" "$dir"
        "${as_user[@]}" test -w "$dir" ||
            die "$pg_user cannot write $dir (are its parent directories searchable by $pg_user?)"
    fi
    # In DIR: the server's user may not be allowed into the caller's working directory.
    cd "$dir"
    echo "initdb $dir/data" >>"$log"
    "${as_user[@]}" "$bindir/initdb" -D "$dir/data" --auth=trust -U hp --encoding=UTF8 \
        --locale=C --no-sync </dev/null >>"$log" 2>&1 || fail_with_log "initdb failed"
    # A test cluster: loopback only, socket in DIR, room for many test servers' pools, and
    # no durability (fsync off) for speed. The last setting in the file wins over initdb's.
    cat >>"$dir/data/postgresql.conf" <<EOF

# scripts/postgres.sh: a throw-away test cluster.
listen_addresses = '127.0.0.1'
unix_socket_directories = '$dir'
max_connections = 300
shared_buffers = 32MB
fsync = off
synchronous_commit = off
full_page_writes = off
EOF
    local attempt port="" started=""
    for attempt in 1 2 3 4 5; do
        port="$(free_port)"
        echo "pg_ctl start on 127.0.0.1:$port (attempt $attempt)" >>"$log"
        # -w waits until the server accepts connections (or has exited: a taken port). pg_ctl's
        # own messages and the server's (-l) both append to the log.
        # shellcheck disable=SC2094
        if "${as_user[@]}" "$bindir/pg_ctl" -D "$dir/data" -l "$log" -o "-p $port" -w -t 60 \
            start </dev/null >>"$log" 2>&1; then
            started=1
            break
        fi
        # A server that is still starting after the timeout would hold the data dir.
        "${as_user[@]}" "$bindir/pg_ctl" -D "$dir/data" -m immediate -w -t 30 stop \
            </dev/null >>"$log" 2>&1 || true
    done
    [ -n "$started" ] || fail_with_log "the server did not start (5 ports tried)"
    local tries
    for tries in $(seq 1 50); do
        if "$bindir/pg_isready" -q -h 127.0.0.1 -p "$port" -U hp -d postgres </dev/null; then
            local url="postgres://hp@127.0.0.1:$port/postgres"
            echo "$url" >"$dir/url"
            echo "ready: $url" >>"$log"
            echo "$url"
            return 0
        fi
        [ "$tries" = 50 ] || sleep 0.2
    done
    fail_with_log "the server started but does not accept connections on 127.0.0.1:$port"
}

do_stop() {
    local dir="$1"
    [ -e "$dir" ] || return 0
    [ -d "$dir" ] || die "not a directory: $dir"
    if [ ! -e "$dir/.hp-postgres" ]; then
        # An empty directory (a start that failed before it began) goes; anything else is
        # not ours to remove.
        rmdir "$dir" 2>/dev/null || die "$dir was not made by \`$me start\`; not removing it"
        return 0
    fi
    dir="$(cd "$dir" && pwd -P)"
    log="$dir/log"
    if [ -e "$dir/data/postmaster.pid" ]; then
        local bindir pid
        pid="$(head -n 1 "$dir/data/postmaster.pid" 2>/dev/null || true)"
        if bindir="$(find_bindir)"; then
            pick_user "$dir"
            # Fast: disconnect the clients and shut down cleanly; immediate if that hangs.
            (cd "$dir" && "${as_user[@]}" "$bindir/pg_ctl" -D "$dir/data" -m fast -w -t 20 stop \
                </dev/null >>"$log" 2>&1) ||
                (cd "$dir" && "${as_user[@]}" "$bindir/pg_ctl" -D "$dir/data" -m immediate -w \
                    -t 20 stop </dev/null >>"$log" 2>&1) || true
        fi
        # Whatever is left of the postmaster (no binaries, or pg_ctl failed).
        if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null &&
            [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = postgres ]; then
            kill -KILL "$pid" 2>/dev/null || true
        fi
    fi
    rm -rf "$dir"
}

# Stops DIR's server and keeps its data: the outage a test then recovers from (`resume`).
do_pause() {
    local dir bindir
    dir="$(cd "$1" && pwd -P)"
    log="$dir/log"
    [ -e "$dir/.hp-postgres" ] || die "$dir was not made by \`$me start\`"
    bindir="$(find_bindir)" || die "no PostgreSQL server binaries"
    pick_user "$dir"
    (cd "$dir" && "${as_user[@]}" "$bindir/pg_ctl" -D "$dir/data" -m fast -w -t 20 stop \
        </dev/null >>"$log" 2>&1) || fail_with_log "the server did not stop"
}

# Starts a paused DIR's server again, on the port its URL names.
do_resume() {
    local dir bindir url port tries
    dir="$(cd "$1" && pwd -P)"
    log="$dir/log"
    url="$(cat "$dir/url")" || die "$dir has no url: was it started by \`$me start\`?"
    port="${url##*:}"
    port="${port%%/*}"
    bindir="$(find_bindir)" || die "no PostgreSQL server binaries"
    pick_user "$dir"
    # shellcheck disable=SC2094
    (cd "$dir" && "${as_user[@]}" "$bindir/pg_ctl" -D "$dir/data" -l "$log" -o "-p $port" -w \
        -t 60 start </dev/null >>"$log" 2>&1) || fail_with_log "the server did not start again"
    for tries in $(seq 1 50); do
        if "$bindir/pg_isready" -q -h 127.0.0.1 -p "$port" -U hp -d postgres </dev/null; then
            echo "$url"
            return 0
        fi
        sleep 0.2
    done
    fail_with_log "the server started again but does not accept connections"
}

do_run() {
    [ "${1:-}" != "--" ] || shift
    [ "$#" -gt 0 ] || die "usage: $me run -- CMD [ARGS...]"
    do_install >&2
    run_dir="$(mktemp -d "${TMPDIR:-/tmp}/hp-postgres.XXXXXX")"
    # Stop on every way out, Ctrl-C and kill included.
    trap 'do_stop "$run_dir" >&2 || true' EXIT
    trap 'exit 130' INT
    trap 'exit 143' TERM
    # A subshell: start changes its directory.
    (do_start "$run_dir") >/dev/null
    HP_TEST_POSTGRES_URL="$(cat "$run_dir/url")"
    export HP_TEST_POSTGRES_URL
    echo "$me: HP_TEST_POSTGRES_URL=$HP_TEST_POSTGRES_URL" >&2
    # In the background, so that a TERM or INT runs its trap at once (bash runs traps only
    # between commands), with our standard input (not /dev/null, a background job's default).
    "$@" <&0 &
    run_child=$!
    trap 'kill -TERM "$run_child" 2>/dev/null || true; wait "$run_child" || true; exit 143' TERM
    trap 'kill -INT "$run_child" 2>/dev/null || true; wait "$run_child" || true; exit 130' INT
    local status=0
    wait "$run_child" || status=$?
    exit "$status"
}

log=/dev/null
run_dir=""
run_child=""
case "${1:-}" in
    install)
        [ "$#" = 1 ] || die "usage: $me install"
        do_install
        ;;
    start)
        [ "$#" = 2 ] || die "usage: $me start DIR"
        do_start "$2"
        ;;
    stop)
        [ "$#" = 2 ] || die "usage: $me stop DIR"
        do_stop "$2"
        ;;
    pause)
        [ "$#" = 2 ] || die "usage: $me pause DIR"
        do_pause "$2"
        ;;
    resume)
        [ "$#" = 2 ] || die "usage: $me resume DIR"
        do_resume "$2"
        ;;
    run)
        shift
        do_run "$@"
        ;;
    *)
        die "usage: $me install | start DIR | stop DIR | pause DIR | resume DIR | run -- CMD [ARGS...]"
        ;;
esac
