#!/usr/bin/env bash
# The fuzz targets in fuzz/ (libFuzzer through libfuzzer-sys), without cargo-fuzz: this passes
# the coverage flags cargo-fuzz passes (sanitizer coverage, `--cfg fuzzing`; no AddressSanitizer:
# the fuzzed code has no `unsafe`), on the stable toolchain. One build serves every target.
#
#   scripts/fuzz.sh build                      build all targets (target/debug/)
#   scripts/fuzz.sh run TARGET [LIBFUZZER...]   fuzz one target from its seeds in fuzz/seeds/
#                                               (new inputs kept in fuzz/corpus/TARGET), e.g.
#                                               -runs=10000000 or -max_total_time=60
#   scripts/fuzz.sh smoke SECONDS              every target for SECONDS each, from the seeds
#                                               only (what .ci/run does); fails on a finding
#   scripts/fuzz.sh targets                    list the targets
#
# A finding (panic, failed assertion, timeout, out of memory) stops the run with exit != 0 and
# leaves the input in fuzz/artifacts/TARGET/.
set -euo pipefail
cd "$(dirname "$0")/../fuzz"

TARGETS=(packet_parser virtual_chain scene_ron set_override)

# The coverage flags go on the workspace's own crates only (this crate and pipesnake with its
# `fuzz` feature), through a rustc wrapper: the dependencies are the dev profile's that
# `cargo test` built, shared, uninstrumented (libFuzzer's guidance covers pipesnake's code:
# the packet parser, the virtual chain, the scene loader; not serde's or ron's internals).
# The dev profile keeps debug assertions and overflow checks on: a failed invariant is a finding.
BIN=${CARGO_TARGET_DIR:-$PWD/../target}/debug

build() {
    RUSTC_WORKSPACE_WRAPPER="$PWD/../scripts/fuzz_rustc.sh" \
        cargo build --locked -p pipesnake-fuzz --bins
}

known() {
    local t
    for t in "${TARGETS[@]}"; do [[ "$t" == "$1" ]] && return 0; done
    echo "fuzz.sh: unknown target '$1' (targets: ${TARGETS[*]})" >&2
    exit 2
}

# libFuzzer's limits for every run: 2 s per input, 2 GiB of memory.
LIMITS=(-timeout=2 -rss_limit_mb=2048 -print_final_stats=1)

case "${1:-}" in
build)
    build
    ;;
run)
    [[ $# -ge 2 ]] || { echo "usage: fuzz.sh run TARGET [libFuzzer args]" >&2; exit 2; }
    t=$2; shift 2
    known "$t"
    build
    mkdir -p "corpus/$t" "artifacts/$t"
    "$BIN/$t" "${LIMITS[@]}" -artifact_prefix="artifacts/$t/" "$@" \
        "corpus/$t" "seeds/$t"
    ;;
smoke)
    secs=${2:-20}
    build
    for t in "${TARGETS[@]}"; do
        scratch=$(mktemp -d)
        mkdir -p "artifacts/$t"
        echo "== fuzz $t for ${secs} s"
        log=$scratch.log
        set +e
        "$BIN/$t" "${LIMITS[@]}" -artifact_prefix="artifacts/$t/" \
            -max_total_time="$secs" "$scratch" "seeds/$t" >"$log" 2>&1
        status=$?
        set -e
        grep -E "^#[0-9]+ +DONE|^stat::number_of_executed_units|panicked|ERROR|SUMMARY" "$log" || true
        if [[ $status -ne 0 ]]; then tail -40 "$log" >&2; fi
        rm -rf "$scratch" "$log"
        if [[ $status -ne 0 ]]; then
            echo "fuzz.sh: $t found a failing input (exit $status): see fuzz/artifacts/$t/" >&2
            exit 1
        fi
    done
    ;;
targets)
    printf '%s\n' "${TARGETS[@]}"
    ;;
*)
    sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
    ;;
esac
