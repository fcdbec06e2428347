#!/usr/bin/env bash
# A bounded soak of the service: a server on a scratch database, a mix of renders, training
# jobs (an SVG and a PNG sketch of the shipped examples/ scene, in turn), event streams of
# those jobs, bursts of concurrent camera fits (SVG and PNG sketches), a kill -9 plus restart
# of the server every --restart-every seconds, and faults of the environment:
#   - SQLite (the default): a full-disk episode every --fault-every seconds when the soak can
#     mount a filesystem of its own (root, or user namespaces: it re-runs itself in a private
#     mount namespace with the data directory on a 512 MiB tmpfs): the disk is filled for
#     --fault-secs, then freed;
#   - --database postgres: a throw-away cluster (scripts/postgres.sh) stopped for
#     --fault-secs every --fault-every seconds, then started again.
# At the end it prints the jobs submitted and lost (a job the server no longer knows: must be
# 0), the jobs by status, the answers by status, the 5xx answers outside a fault (must be 0;
# a 507 while the disk is full and a 503 while the database is stopped, or within 10 s
# after, are the documented answers and counted apart), and the server's peak resident
# memory (VmHWM over every run of it, must stay under --max-rss-mib) and its VmRSS samples;
# it exits 1 if a job was lost, a 5xx came outside a fault, a job submitted after the last
# fault did not succeed, or the peak passed the bound.
#
#   scripts/soak.sh [--minutes 20] [--database sqlite|postgres] [--restart-every 120]
#                   [--job-every 15] [--fit-every 30] [--fault-every 300] [--fault-secs 20]
#                   [--max-rss-mib 2000] [--binary target/release/human-perspective]
#
# Needs a release build (cargo build --release) and curl. Scratch files go to a temporary
# directory, kept when the soak fails (its path is printed).
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
minutes=20
database=sqlite
restart_every=120
job_every=15
fit_every=30
fault_every=300
fault_secs=20
max_rss_mib=2000
binary="$root/target/release/human-perspective"
args=("$@")
while [ $# -gt 0 ]; do
    case "$1" in
        --minutes) minutes="$2"; shift 2 ;;
        --database) database="$2"; shift 2 ;;
        --restart-every) restart_every="$2"; shift 2 ;;
        --job-every) job_every="$2"; shift 2 ;;
        --fit-every) fit_every="$2"; shift 2 ;;
        --fault-every) fault_every="$2"; shift 2 ;;
        --fault-secs) fault_secs="$2"; shift 2 ;;
        --max-rss-mib) max_rss_mib="$2"; shift 2 ;;
        --binary) binary="$2"; shift 2 ;;
        -h | --help) sed -n '2,25p' "$0"; exit 0 ;;
        *) echo "soak.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
case "$database" in sqlite | postgres) ;; *) echo "soak.sh: --database sqlite or postgres" >&2; exit 2 ;; esac
[ -x "$binary" ] || { echo "soak.sh: no $binary; run cargo build --release first" >&2; exit 2; }
command -v curl >/dev/null || { echo "soak.sh: needs curl" >&2; exit 2; }

# SQLite: the full-disk episode needs a filesystem of the soak's own. Re-run inside a private
# mount namespace (as root, or as a user through a user namespace) unless already there.
if [ "$database" = sqlite ] && [ -z "${HP_SOAK_NAMESPACE:-}" ]; then
    ns=()
    if [ "$(id -u)" = 0 ]; then ns=(unshare -m); else ns=(unshare -m -r); fi
    if "${ns[@]}" true 2>/dev/null; then
        exec env HP_SOAK_NAMESPACE=1 "${ns[@]}" bash "$0" "${args[@]}"
    fi
    echo "soak: cannot make a mount namespace here: no full-disk episode"
fi

scratch="$(mktemp -d "${TMPDIR:-/tmp}/hp-soak.XXXXXX")"
chmod 755 "$scratch"
data="$scratch/data"
mkdir -p "$data"
disk_fault=0
if [ "$database" = sqlite ] && [ -n "${HP_SOAK_NAMESPACE:-}" ]; then
    mount --make-rprivate / 2>/dev/null || true
    if mount -t tmpfs -o size=512m hp-soak "$data"; then disk_fault=1; fi
fi
pg_dir="$scratch/pg"
database_url=""
if [ "$database" = postgres ]; then
    database_url="$("$root/scripts/postgres.sh" start "$pg_dir" | tail -n 1)"
fi
server_pid=""
base=""
cleanup() {
    if [ -n "$server_pid" ]; then kill -9 "$server_pid" 2>/dev/null || true; fi
    # Background requests (fits, streams) end with their --max-time; do not wait for them.
    jobs -p | xargs -r kill 2>/dev/null || true
    if [ "$database" = postgres ]; then "$root/scripts/postgres.sh" stop "$pg_dir" >/dev/null 2>&1 || true; fi
    # A worker process killed with its server may still hold the directory for a moment.
    if [ "$disk_fault" = 1 ]; then umount "$data" 2>/dev/null || umount -l "$data" 2>/dev/null || true; fi
}
trap cleanup EXIT

: >"$scratch/hwm.txt"
# The server's peak resident memory so far (VmHWM, MiB), kept before each kill.
keep_peak() {
    awk '/^VmHWM:/ {print int($2 / 1024)}' "/proc/$server_pid/status" 2>/dev/null >>"$scratch/hwm.txt" || true
}

start_server() {
    local out="$scratch/stdout.$(date +%s%N)" db=()
    [ -z "$database_url" ] || db=(--database "$database_url")
    "$binary" serve --listen 127.0.0.1:0 --data-dir "$data" "${db[@]}" >"$out" 2>>"$scratch/server.log" &
    server_pid=$!
    for _ in $(seq 1 1200); do
        # A server started during a fault waits for the database: the fault still ends.
        end_fault_when_due
        if grep -q 'listening on http://' "$out" 2>/dev/null; then
            base="http://$(sed -n 's/.*listening on http:\/\/\([^ ]*\) .*/\1/p' "$out" | head -n 1)"
            return 0
        fi
        kill -0 "$server_pid" 2>/dev/null || break
        sleep 0.1
    done
    echo "soak.sh: the server did not start; log: $scratch/server.log" >&2
    tail -n 20 "$scratch/server.log" >&2
    exit 1
}

# Synthetic sketches of the example scene (no sketch ships): SVG, and the same drawing as a
# grey picture (vectorized by the server).
"$binary" --quiet synth --mesh "$root/examples/scene.obj" --camera "$root/examples/camera.json" \
    --out "$scratch/sketch.svg"
"$binary" --quiet synth --mesh "$root/examples/scene.obj" --camera "$root/examples/camera.json" \
    --out "$scratch/sketch.png"
config='{"initial":{"iterations":300},"augmentation":{"enabled":false}}'

submitted=0 renders=0 restarts=0 fits=0 streams=0 faults=0 last_fault_end=0 fault_until=0
model=""
: >"$scratch/jobs.txt"
: >"$scratch/rss.txt"
: >"$scratch/answers.txt"
: >"$scratch/faults.txt"

# One request: appends "CODE SECOND WHAT" to answers.txt ("000": no answer, e.g. while the
# server restarts) and prints the code; the body is left in the file given first.
request() {
    local body="$1" what="$2" code
    shift 2
    code=$(curl -sS -o "$body" -w '%{http_code}' --max-time 60 "$@" 2>/dev/null || true)
    [ -n "$code" ] || code=000
    echo "$code $(date +%s) $what" >>"$scratch/answers.txt"
    echo "$code"
}

submit_job() {
    local code sketch="$scratch/sketch.svg"
    [ $((submitted % 2)) = 0 ] || sketch="$scratch/sketch.png"
    code=$(request "$scratch/body" "POST /v1/training-jobs" -F mesh=@"$root/examples/scene.obj" \
        -F sketch=@"$sketch" -F camera=@"$root/examples/camera.json" -F "config=$config" \
        "$base/v1/training-jobs")
    if [ "$code" = 202 ]; then
        local id
        id="$(sed 's/.*"id":"\([^"]*\)".*/\1/' "$scratch/body")"
        # One id a line, with the second it was submitted.
        printf '%s %s\n' "$id" "$(date +%s)" >>"$scratch/jobs.txt"
        submitted=$((submitted + 1))
        # Its event stream, held until the job ends (or 120 s), in the background.
        (request /dev/null "GET /v1/training-jobs/{id}/events" -N --max-time 120 \
            "$base/v1/training-jobs/$id/events" >/dev/null) &
        streams=$((streams + 1))
    fi
}

# Three camera fits at once (the scene, its SVG and PNG sketches), in the background.
fit_burst() {
    local k sketch
    for k in 1 2 3; do
        sketch="$scratch/sketch.svg"
        [ "$k" != 2 ] || sketch="$scratch/sketch.png"
        (request "$scratch/fit.$k" "POST /v1/camera-fits" -F mesh=@"$root/examples/scene.obj" \
            -F sketch=@"$sketch" "$base/v1/camera-fits" >/dev/null) &
        fits=$((fits + 1))
    done
}

find_model() {
    local code
    code=$(request "$scratch/body" "GET /v1/models" "$base/v1/models?limit=1")
    if [ "$code" = 200 ]; then
        # The first item's id (`"id"` after a quote: not `mesh_id` nor `job_id`).
        model=$(grep -o '"id":"[0-9a-f-]\{36\}"' "$scratch/body" | head -n 1 | cut -d '"' -f 4 || true)
    fi
}

render() {
    local az=$((RANDOM % 90 - 45))
    request "$scratch/render" "GET /v1/models/{id}/render" \
        "$base/v1/models/$model/render?azimuth_deg=$az&format=json" >/dev/null
    renders=$((renders + 1))
}

sample_rss() {
    local rss
    rss=$(awk '/^VmRSS:/ {print $2}' "/proc/$server_pid/status" 2>/dev/null || true)
    [ -n "$rss" ] && echo "$(( $(date +%s) - t0 )) $((rss / 1024))" >>"$scratch/rss.txt"
    return 0
}

# A fault of the environment for --fault-secs: the disk filled, or the database stopped.
fault_begin() {
    if [ "$disk_fault" = 1 ]; then
        dd if=/dev/zero of="$data/filler" bs=1M 2>/dev/null || true
        echo "$(date +%s) disk-full" >>"$scratch/faults.txt"
    elif [ "$database" = postgres ]; then
        "$root/scripts/postgres.sh" pause "$pg_dir" >/dev/null
        echo "$(date +%s) database-stopped" >>"$scratch/faults.txt"
    else
        return 1
    fi
    faults=$((faults + 1))
}

fault_end() {
    if [ "$disk_fault" = 1 ]; then
        rm -f "$data/filler"
    else
        "$root/scripts/postgres.sh" resume "$pg_dir" >/dev/null
    fi
    last_fault_end=$(date +%s)
    echo "$last_fault_end end" >>"$scratch/faults.txt"
}

# Ends the fault once its time is up.
end_fault_when_due() {
    if [ "$fault_until" -gt 0 ] && [ "$(date +%s)" -ge "$fault_until" ]; then
        fault_end
        fault_until=0
    fi
}

start_server
t0=$(date +%s)
deadline=$((t0 + minutes * 60))
next_restart=$((t0 + restart_every))
next_job=$t0
next_fit=$((t0 + 5))
next_sample=$t0
next_fault=$((t0 + fault_every))
kind="no fault of the environment"
[ "$disk_fault" = 1 ] && kind="a full disk for $fault_secs s every $fault_every s"
[ "$database" = postgres ] && kind="the database stopped for $fault_secs s every $fault_every s"
echo "soak: $minutes min on $database, kill -9 and restart every $restart_every s, $kind; scratch $scratch"
while [ "$(date +%s)" -lt "$deadline" ]; do
    now=$(date +%s)
    end_fault_when_due
    # No fault in the last minute: the end checks that jobs train after it.
    if [ "$fault_until" = 0 ] && [ "$now" -ge "$next_fault" ] && [ "$now" -lt $((deadline - 60 - fault_secs)) ]; then
        if fault_begin; then fault_until=$((now + fault_secs)); fi
        next_fault=$((now + fault_every))
    fi
    if [ "$now" -ge "$next_restart" ]; then
        keep_peak
        kill -9 "$server_pid" 2>/dev/null || true
        wait "$server_pid" 2>/dev/null || true
        start_server
        restarts=$((restarts + 1))
        next_restart=$((now + restart_every))
    fi
    if [ "$now" -ge "$next_job" ]; then
        submit_job
        next_job=$((now + job_every))
    fi
    if [ "$now" -ge "$next_fit" ]; then
        fit_burst
        next_fit=$((now + fit_every))
    fi
    if [ "$now" -ge "$next_sample" ]; then
        sample_rss
        next_sample=$((now + 10))
    fi
    [ -n "$model" ] || find_model
    if [ -n "$model" ]; then render; render; fi
    sleep 0.5
done
[ "$fault_until" = 0 ] || fault_end

# The last jobs finish (at most 3 minutes), then every submitted job must still be known.
wait_until=$(( $(date +%s) + 180 ))
while [ "$(date +%s)" -lt "$wait_until" ]; do
    request "$scratch/body" "GET /v1/training-jobs" "$base/v1/training-jobs?status=queued&limit=1" >/dev/null
    grep -q '"id"' "$scratch/body" || { request "$scratch/body" "GET /v1/training-jobs" \
        "$base/v1/training-jobs?status=running&limit=1" >/dev/null; grep -q '"id"' "$scratch/body"; } || break
    sleep 2
done
keep_peak
declare -A statuses=()
lost=0 not_trained_after_faults=0
while read -r id when; do
    code=$(request "$scratch/body" "GET /v1/training-jobs/{id}" "$base/v1/training-jobs/$id")
    if [ "$code" = 200 ]; then
        s=$(sed 's/.*"status":"\([a-z]*\)".*/\1/' "$scratch/body")
        statuses[$s]=$(( ${statuses[$s]:-0} + 1 ))
        [ "$s" = failed ] && echo "  failed $id: $(sed 's/.*"error":"\([^"]*\)".*/\1/' "$scratch/body")"
        if [ "$when" -gt "$last_fault_end" ] && [ "$faults" -gt 0 ] && [ "$s" != succeeded ]; then
            not_trained_after_faults=$((not_trained_after_faults + 1))
            echo "  $id, submitted after the last fault, is $s"
        fi
    else
        lost=$((lost + 1))
        echo "  lost $id (HTTP $code)"
    fi
done <"$scratch/jobs.txt"

# A 507 while the disk was full, a 503 while the database was stopped or within 10 s after
# (the pool reconnecting), are the documented answers; any other 5xx is a failure.
awk -v faults="$scratch/faults.txt" '
    BEGIN { n = 0; while ((getline line < faults) > 0) { split(line, f, " ");
        if (f[2] == "end") { stop[n] = f[1]; n++ } else { start[n] = f[1]; kind[n] = f[2] } } }
    {
        code = $1; t = $2; by[code]++
        if (code !~ /^5/) next
        during = 0
        for (i = 0; i < n; i++) if (t >= start[i] && t <= stop[i] + 10) during = kind[i]
        if ((code == 507 && during == "disk-full") || (code == 503 && during == "database-stopped")) { expected[code]++ }
        else { print > "/dev/stderr"; bad++ }
    }
    END {
        printf "answers by status:"; for (c in by) printf " %s×%d", c, by[c]; printf "\n"
        printf "5xx during the faults (documented):"; for (c in expected) printf " %s×%d", c, expected[c]; printf "\n"
        printf "%d\n", bad > "'"$scratch"'/bad5xx"
    }' "$scratch/answers.txt" 2>"$scratch/5xx.txt"
bad5xx=$(cat "$scratch/bad5xx")
peak=$(sort -n "$scratch/hwm.txt" | tail -n 1)

echo "soak finished after $(( $(date +%s) - t0 )) s on $database: $restarts kill -9 restarts, $faults faults ($kind)"
by_status=$(for s in "${!statuses[@]}"; do printf ' %s %s' "$s" "${statuses[$s]}"; done)
echo "jobs submitted: $submitted (half with a PNG sketch), lost: $lost; by status now:$by_status"
echo "renders: $renders; camera fits: $fits; event streams: $streams"
echo "5xx outside a fault: $bad5xx; jobs submitted after the last fault that did not succeed: $not_trained_after_faults"
echo "server peak RSS (VmHWM, the largest of its $((restarts + 1)) runs): ${peak:-?} MiB (bound $max_rss_mib)"
echo "server VmRSS, MiB, by second of the soak (each restart starts afresh):"
awk '{printf "  %5d s %5d MiB\n", $1, $2}' "$scratch/rss.txt"
if [ "$lost" -gt 0 ] || [ "$bad5xx" -gt 0 ] || [ "$not_trained_after_faults" -gt 0 ] \
    || [ "${peak:-0}" -ge "$max_rss_mib" ]; then
    echo "SOAK FAILED (scratch kept: $scratch)"
    cat "$scratch/5xx.txt"
    trap - EXIT
    cleanup
    exit 1
fi
cleanup
trap - EXIT
server_pid=""
rm -rf "$scratch" || echo "soak: could not remove $scratch"
echo "soak OK"
