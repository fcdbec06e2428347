#!/usr/bin/env bash
# A bounded soak of the service: a server on a scratch database, a mix of renders and
# training-job submissions (the shipped examples/ scene), and a kill -9 plus restart of the
# server every --restart-every seconds. At the end it prints the jobs submitted and lost
# (a job is lost when the server no longer knows it: must be 0), the 5xx answers (must be
# 0) and samples of the server's resident memory (VmRSS), and exits 1 if anything was lost
# or answered 5xx.
#
#   scripts/soak.sh [--minutes 20] [--restart-every 120] [--job-every 15]
#                   [--binary target/release/human-perspective]
#
# Needs a release build (cargo build --release) and curl. Scratch files go to a temporary
# directory, kept when the soak fails (its path is printed).
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
minutes=20
restart_every=120
job_every=15
binary="$root/target/release/human-perspective"
while [ $# -gt 0 ]; do
    case "$1" in
        --minutes) minutes="$2"; shift 2 ;;
        --restart-every) restart_every="$2"; shift 2 ;;
        --job-every) job_every="$2"; shift 2 ;;
        --binary) binary="$2"; shift 2 ;;
        -h | --help) sed -n '2,13p' "$0"; exit 0 ;;
        *) echo "soak.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
[ -x "$binary" ] || { echo "soak.sh: no $binary; run cargo build --release first" >&2; exit 2; }
command -v curl >/dev/null || { echo "soak.sh: needs curl" >&2; exit 2; }

scratch="$(mktemp -d "${TMPDIR:-/tmp}/hp-soak.XXXXXX")"
data="$scratch/data"
mkdir -p "$data"
server_pid=""
base=""
cleanup() {
    if [ -n "$server_pid" ]; then kill -9 "$server_pid" 2>/dev/null || true; fi
}
trap cleanup EXIT

start_server() {
    local out="$scratch/stdout.$(date +%s%N)"
    "$binary" serve --listen 127.0.0.1:0 --data-dir "$data" >"$out" 2>>"$scratch/server.log" &
    server_pid=$!
    for _ in $(seq 1 600); do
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

# A synthetic sketch of the example scene (no sketch ships).
"$binary" --quiet synth --mesh "$root/examples/scene.obj" --camera "$root/examples/camera.json" \
    --out "$scratch/sketch.svg"
config='{"initial":{"iterations":300},"augmentation":{"enabled":false}}'

submitted=0 refused=0 server_errors=0 renders=0 restarts=0
model=""
: >"$scratch/jobs.txt"
: >"$scratch/rss.txt"
: >"$scratch/5xx.txt"

# One request's status code ("000": no answer, e.g. while the server restarts).
code_of() { curl -sS -o "$scratch/body" -w '%{http_code}' --max-time 60 "$@" 2>/dev/null || true; }

count() {
    local code="$1" what="$2"
    case "$code" in
        5*)
            server_errors=$((server_errors + 1))
            echo "$code $what $(head -c 300 "$scratch/body")" >>"$scratch/5xx.txt"
            ;;
        000) refused=$((refused + 1)) ;;
    esac
}

submit_job() {
    local code
    code=$(code_of -F mesh=@"$root/examples/scene.obj" -F sketch=@"$scratch/sketch.svg" \
        -F camera=@"$root/examples/camera.json" -F "config=$config" "$base/v1/training-jobs")
    count "$code" "POST /v1/training-jobs"
    if [ "$code" = 202 ]; then
        # One id a line (the body ends without a newline).
        printf '%s\n' "$(sed 's/.*"id":"\([^"]*\)".*/\1/' "$scratch/body")" >>"$scratch/jobs.txt"
        submitted=$((submitted + 1))
    fi
}

find_model() {
    local code
    code=$(code_of "$base/v1/models?limit=1")
    count "$code" "GET /v1/models"
    if [ "$code" = 200 ]; then
        # The first item's id (`"id"` after a quote: not `mesh_id` nor `job_id`).
        model=$(grep -o '"id":"[0-9a-f-]\{36\}"' "$scratch/body" | head -n 1 | cut -d '"' -f 4 || true)
    fi
}

render() {
    local az=$((RANDOM % 90 - 45)) code
    code=$(code_of "$base/v1/models/$model/render?azimuth_deg=$az&format=json")
    count "$code" "GET /v1/models/{id}/render"
    renders=$((renders + 1))
}

sample_rss() {
    local rss
    rss=$(awk '/^VmRSS:/ {print $2}' "/proc/$server_pid/status" 2>/dev/null || true)
    [ -n "$rss" ] && echo "$(( $(date +%s) - t0 )) $((rss / 1024))" >>"$scratch/rss.txt"
    return 0
}

start_server
t0=$(date +%s)
deadline=$((t0 + minutes * 60))
next_restart=$((t0 + restart_every))
next_job=$t0
next_sample=$t0
echo "soak: $minutes min, kill -9 and restart every $restart_every s; scratch $scratch"
while [ "$(date +%s)" -lt "$deadline" ]; do
    now=$(date +%s)
    if [ "$now" -ge "$next_restart" ]; then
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
    if [ "$now" -ge "$next_sample" ]; then
        sample_rss
        next_sample=$((now + 10))
    fi
    [ -n "$model" ] || find_model
    if [ -n "$model" ]; then render; render; fi
    sleep 0.5
done

# Every submitted job must still be known: ended, or queued/running (the last ones).
declare -A statuses=()
lost=0
while read -r id; do
    code=$(code_of "$base/v1/training-jobs/$id")
    count "$code" "GET /v1/training-jobs/{id}"
    if [ "$code" = 200 ]; then
        s=$(sed 's/.*"status":"\([a-z]*\)".*/\1/' "$scratch/body")
        statuses[$s]=$(( ${statuses[$s]:-0} + 1 ))
        [ "$s" = failed ] && echo "  failed $id: $(sed 's/.*"error":"\([^"]*\)".*/\1/' "$scratch/body")"
    else
        lost=$((lost + 1))
        echo "  lost $id (HTTP $code)"
    fi
done <"$scratch/jobs.txt"

echo "soak finished after $(( $(date +%s) - t0 )) s, $restarts kill -9 restarts"
by_status=$(for s in "${!statuses[@]}"; do printf ' %s %s' "$s" "${statuses[$s]}"; done)
echo "jobs submitted: $submitted, lost: $lost; by status now:$by_status"
echo "renders: $renders; 5xx answers: $server_errors; no answer (server restarting): $refused"
echo "server VmRSS, MiB, by second of the soak (each restart starts afresh):"
awk '{printf "  %5d s %5d MiB\n", $1, $2}' "$scratch/rss.txt"
if [ "$lost" -gt 0 ] || [ "$server_errors" -gt 0 ]; then
    echo "SOAK FAILED (scratch kept: $scratch)"
    cat "$scratch/5xx.txt"
    exit 1
fi
kill -9 "$server_pid" 2>/dev/null || true
server_pid=""
rm -rf "$scratch"
echo "soak OK"
