#!/usr/bin/env bash
# rollguard's cargo fuzz targets (fuzz/, README "Fuzzing").
#
#   scripts/fuzz.sh ci [RUNS]            the six targets without the simulator and the node,
#                                        RUNS inputs each (default 20000), starting from its
#                                        committed corpus (left unchanged); the other three's
#                                        corpora are replayed by `cargo test` (fuzz/Cargo.toml)
#   scripts/fuzz.sh all [RUNS]           the same for all nine targets
#   scripts/fuzz.sh long TARGET [RUNS] [SECONDS]
#                                        fuzz TARGET under nice -n 19 until RUNS executions
#                                        (default 1e7) or SECONDS (default 86400); the corpus
#                                        grows in fuzz/work/TARGET, crashes go to
#                                        fuzz/artifacts/TARGET
#   scripts/fuzz.sh cmin TARGET          merge fuzz/work/TARGET into the committed
#                                        corpus, minimised (cargo fuzz cmin)
#   scripts/fuzz.sh list                 the targets
#
# Built with --sanitizer none: the project is safe Rust (so are the decoders it
# fuzzes through), where AddressSanitizer finds nothing a panic or the
# allocation limit does not, at about half the executions per second on 2 cores.
# Uses the nightly toolchain when rustup has one, else the default toolchain
# with RUSTC_BOOTSTRAP=1 (cargo fuzz needs nightly's flags).
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
LIGHT=(cdr_bag_msgs mcap_bag platform_toml monitor_toml calibrate_csv monitor_step)
HEAVY=(cdr_node_msgs node_toml scenario_toml)
TARGETS=("${LIGHT[@]}" "${HEAVY[@]}")
if rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
    FUZZ=(cargo +nightly fuzz)
else
    export RUSTC_BOOTSTRAP=1
    FUZZ=(cargo fuzz)
fi
FLAGS=(--sanitizer none)
ALL=(--features sim-node)
bin() { echo "target/x86_64-unknown-linux-gnu/release/$1"; }

short_runs() {
    runs="$1"; shift
    for t in "$@"; do
        scratch=$(mktemp -d)
        start=$(date +%s%N)
        # New inputs go to the scratch directory (listed first), not the corpus.
        "$(bin "$t")" "$scratch" "corpus/$t" -runs="$runs" -timeout=10 -rss_limit_mb=2048 \
            -artifact_prefix="$scratch/" -print_final_stats=1 >"$scratch/log" 2>&1 || {
            echo "fuzz target $t failed:"; tail -n 60 "$scratch/log"; ls "$scratch"; exit 1; }
        ms=$(( ($(date +%s%N) - start) / 1000000 ))
        printf '%-14s %8s runs  %4d.%03d s  %s\n' "$t" "$(sed -n 's/^stat::number_of_executed_units: *//p' "$scratch/log")" \
            $((ms / 1000)) $((ms % 1000)) "$(grep -o 'cov: [0-9]*' "$scratch/log" | tail -n 1)"
        rm -rf "$scratch"
    done
}

case "${1:-}" in
ci)
    "${FUZZ[@]}" build "${FLAGS[@]}"
    short_runs "${2:-20000}" "${LIGHT[@]}"
    ;;
all)
    "${FUZZ[@]}" build "${FLAGS[@]}" "${ALL[@]}"
    short_runs "${2:-20000}" "${TARGETS[@]}"
    ;;
long)
    t="$2"; runs="${3:-10000000}"; secs="${4:-86400}"
    "${FUZZ[@]}" build "${FLAGS[@]}" "${ALL[@]}" "$t"
    mkdir -p "work/$t" "artifacts/$t"
    nice -n 19 "$(bin "$t")" "work/$t" "corpus/$t" -runs="$runs" -max_total_time="$secs" -timeout=10 \
        -rss_limit_mb=2048 -artifact_prefix="artifacts/$t/" -print_final_stats=1
    ;;
cmin)
    t="$2"
    # Everything found goes into the corpus, then cargo fuzz cmin keeps the
    # smallest set with the same coverage.
    if [ -d "work/$t" ]; then cp -n "work/$t"/* "corpus/$t"/ 2>/dev/null || true; fi
    nice -n 19 "${FUZZ[@]}" cmin "${FLAGS[@]}" "${ALL[@]}" "$t" "corpus/$t"
    ;;
list)
    printf '%s\n' "${TARGETS[@]}"
    ;;
*)
    sed -n '2,24p' "$0"; exit 2
    ;;
esac
