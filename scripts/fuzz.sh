#!/usr/bin/env bash
# Builds the `cargo fuzz` targets (fuzz/, nightly) and runs each one in turn, then prints per
# target: executions, exec/s, wall time, coverage and features, and the crashes, OOMs and
# timeouts found (saved in fuzz/artifacts/TARGET/; copy each into tests/fuzz-regressions/TARGET/,
# which `cargo test` replays).
#
#   scripts/fuzz.sh [TARGET] [--runs N] [--keep-going] [-- LIBFUZZER_ARGS...]
#
# Defaults: every target, -runs=1000000, -rss_limit_mb=1024 -timeout=5, one worker. Seeds:
# fuzz/seeds/TARGET (committed), the growing corpus fuzz/corpus/TARGET (not committed), and
# HP_FUZZ_DATA/{meshes,sketches} when HP_FUZZ_DATA names a data directory (read in place).
# --keep-going runs libFuzzer's fork mode ignoring crashes, OOMs and timeouts, so a target with
# a known finding still reaches its run count (every finding is still saved).
#
# Built without a sanitizer: the crate forbids unsafe code, and libtorch (C++) is not
# instrumented, so AddressSanitizer would add cost and no checks that matter here; libFuzzer
# still catches panics, aborts, RSS over the limit and timeouts. The binaries find libtorch
# through the rpath fuzz/build.rs embeds.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$hp_root/fuzz"

all_targets=(obj sketch_svg sketch_strokes_json sketch_differ_json sketch_raster camera_json train_config hpm)
targets=()
runs=1000000
keep_going=0
extra=()
while [ $# -gt 0 ]; do
    case "$1" in
        --runs) runs="$2"; shift 2 ;;
        --keep-going) keep_going=1; shift ;;
        --) shift; extra=("$@"); break ;;
        -*) echo "unknown option $1 (usage: scripts/fuzz.sh [TARGET] [--runs N] [--keep-going])" >&2; exit 2 ;;
        *)
            if [[ " ${all_targets[*]} " != *" $1 "* ]]; then
                echo "unknown target $1; targets: ${all_targets[*]}" >&2
                exit 2
            fi
            targets+=("$1"); shift ;;
    esac
done
[ ${#targets[@]} -gt 0 ] || targets=("${all_targets[@]}")

# A new machine has the nightly toolchain but not cargo-fuzz: install it once (crates.io).
if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
    echo "installing cargo-fuzz (first run only)" >&2
    cargo install cargo-fuzz --locked
fi

# Release with the service's settings (no debug assertions), no sanitizer (see above).
cargo +nightly fuzz build -O --sanitizer none "${targets[@]:0:1}" >/dev/null
[ ${#targets[@]} -eq 1 ] || cargo +nightly fuzz build -O --sanitizer none >/dev/null
bin_dir="$hp_root/fuzz/target/x86_64-unknown-linux-gnu/release"

dict_for() {
    case "$1" in
        obj) echo dicts/obj.dict ;;
        sketch_svg) echo dicts/svg.dict ;;
        hpm) echo dicts/hpm.dict ;;
        *) echo dicts/json.dict ;;
    esac
}
data_for() {
    [ -n "${HP_FUZZ_DATA:-}" ] || return 0
    case "$1" in
        obj) [ -d "$HP_FUZZ_DATA/meshes" ] && echo "$HP_FUZZ_DATA/meshes" ;;
        sketch_*) [ -d "$HP_FUZZ_DATA/sketches" ] && echo "$HP_FUZZ_DATA/sketches" ;;
    esac
    return 0
}

summary=()
for target in "${targets[@]}"; do
    corpus="corpus/$target"
    artifacts="artifacts/$target"
    log="runs/$target.log"
    mkdir -p "$corpus" "$artifacts" runs
    before="$(ls "$artifacts")"
    args=(-runs="$runs" -rss_limit_mb=1024 -timeout=5 -max_len=16384 -print_final_stats=1
        -dict="$(dict_for "$target")" -artifact_prefix="$artifacts/")
    if [ "$keep_going" = 1 ]; then
        args+=(-fork=1 -ignore_crashes=1 -ignore_ooms=1 -ignore_timeouts=1)
    fi
    seeds=("$corpus" "seeds/$target")
    data="$(data_for "$target")"
    [ -z "$data" ] || seeds+=("$data")
    echo "== $target: $bin_dir/$target ${args[*]} ${extra[*]} ${seeds[*]}" >&2
    start="$(date +%s.%N)"
    status=0
    "$bin_dir/$target" "${args[@]}" "${extra[@]}" "${seeds[@]}" >"$log" 2>&1 || status=$?
    wall="$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')"
    # Plain mode ends with `stat::` lines and `#N DONE cov: C ft: F`; fork mode's parent
    # prints `#N: cov: C ft: F corp: … exec/s: E oom/timeout/crash: O/T/C`.
    execs="$(grep -oP '^stat::number_of_executed_units: \K[0-9]+' "$log" | tail -1 || true)"
    [ -n "$execs" ] || execs="$(grep -oP '^#\K[0-9]+(?=: cov)' "$log" | tail -1 || echo 0)"
    cov="$(grep -oP 'cov: \K[0-9]+' "$log" | tail -1 || echo '?')"
    ft="$(grep -oP 'ft: \K[0-9]+' "$log" | tail -1 || echo '?')"
    found="$(comm -13 <(sort <<<"$before") <(ls "$artifacts" | sort))"
    crashes="$(grep -c '^crash-' <<<"$found" || true)"
    ooms="$(grep -c '^oom-' <<<"$found" || true)"
    timeouts="$(grep -c '^timeout-' <<<"$found" || true)"
    per_sec="$(awk -v n="$execs" -v t="$wall" 'BEGIN { printf "%d", (t > 0 ? n / t : 0) }')"
    line="$(printf '%-20s execs %9s  exec/s %6s  wall %7.1f s  cov %5s  ft %6s  crashes %s  ooms %s  timeouts %s  (exit %s, log fuzz/%s)' \
        "$target" "$execs" "$per_sec" "$wall" "$cov" "$ft" "$crashes" "$ooms" "$timeouts" "$status" "$log")"
    echo "$line"
    summary+=("$line")
done
echo
echo "summary (findings in fuzz/artifacts/TARGET/):"
printf '%s\n' "${summary[@]}"
