#!/bin/bash
# The cost of `--mcap`: `pipesnake run --seed 1` with and without a recording, alternated
# N times (default 7) on the release binary; prints the fastest and the median wall time of
# each, the slowdown, the recorder's own time, and the bytes per simulated second.
# Then `experiment` with and without `--mcap-dir` (once each, unless EXPERIMENT=0).
# Usage: scripts/bench_mcap.sh [N]
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-7}
bin=target/release/pipesnake
cargo build --release --locked -q
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
calc() { python3 -c "print($1)"; }
plain=() rec=() spent=()
for i in $(seq "$n"); do
  s=$(date +%s.%N); "$bin" run --seed 1 >/dev/null; e=$(date +%s.%N)
  plain+=("$(calc "$e - $s")")
  rm -f "$tmp/t.mcap"
  s=$(date +%s.%N); line=$("$bin" run --seed 1 --json --mcap "$tmp/t.mcap" 2>&1 >"$tmp/r.json"); e=$(date +%s.%N)
  rec+=("$(calc "$e - $s")")
  spent+=("$(echo "$line" | sed -n 's/.* \([0-9.]*\) s spent recording.*/\1/p')")
done
stats() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {printf "min %.3f s, median %.3f s", a[1], a[int((NR+1)/2)]}'; }
sim=$(python3 -c "import json; print(json.load(open('$tmp/r.json'))['sim_seconds'])")
bytes=$(stat -c %s "$tmp/t.mcap")
echo "run --seed 1 ($sim s simulated), $n runs each:"
echo "  without --mcap: $(stats "${plain[@]}")"
echo "  with --mcap:    $(stats "${rec[@]}")"
echo "  recorder's own time: $(stats "${spent[@]}")"
echo "  recording: $bytes bytes, $(calc "$bytes / $sim / 1000" | xargs printf '%.1f') kB per simulated second"
if [ "${EXPERIMENT:-1}" != 0 ]; then
  for flag in "" "--mcap-dir"; do
    s=$(date +%s.%N); "$bin" experiment --out "$tmp/exp" ${flag:+$flag "$tmp/exp/mcap"} >/dev/null 2>&1; e=$(date +%s.%N)
    echo "experiment $flag: $(calc "$e - $s" | xargs printf '%.1f') s$( [ -n "$flag" ] && echo ", $(du -sb "$tmp/exp/mcap" | cut -f1) bytes in $(ls "$tmp/exp/mcap" | wc -l) files")"
    rm -rf "$tmp/exp"
  done
fi
