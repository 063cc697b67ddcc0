#!/usr/bin/env bash
# The virtual bench's round trip: record BAM's four trajectories at two P gains on
# `virtual-bus --bench` (a servo of known parameters), fit them with `servo-fit`, and print
# the known and the recovered parameters side by side (docs/servo-replay.md, "Identifiability").
#
#   scripts/bench_roundtrip.sh [PARAMS.json] [MODEL] [TRIALS] [OUT_DIR]
#
# Defaults: assets/bam/xl330/m1.json, m1, 1600, out/roundtrip. Uses target/release/pipesnake
# when it exists, else target/debug/pipesnake (set PIPESNAKE to choose).
set -euo pipefail
cd "$(dirname "$0")/.."
params=${1:-assets/bam/xl330/m1.json}
model=${2:-m1}
trials=${3:-1600}
out=${4:-out/roundtrip}
bin=${PIPESNAKE:-}
if [ -z "$bin" ]; then
  if [ -x target/release/pipesnake ]; then bin=target/release/pipesnake; else bin=target/debug/pipesnake; fi
fi
mkdir -p "$out/logs"
link="$out/bench.pty"
"$bin" virtual-bus --bench --mass 0.49 --length 0.1 --params "$params" --vin 7.4 \
  --link "$link" --json > "$out/bench.json" &
bench=$!
trap 'kill -INT $bench 2>/dev/null || true' EXIT
for _ in $(seq 50); do [ -e "$link" ] && break; sleep 0.1; done
for kp in 100 400; do
  for traj in lift-and-drop sin-sin sin-time-square up-and-down; do
    "$bin" servo-record --port "$link" --mass 0.49 --length 0.1 --kp $kp --trajectory $traj \
      --vin 7.4 --out "$out/logs/bench_kp${kp}_${traj}.json"
  done
done
kill -INT $bench; wait $bench || true
trap - EXIT
echo "replayed with the bench's own parameters:"
"$bin" servo-bench --replay "$out/logs" --params "$params" --json > "$out/replay-known.json"
python3 -c "import json,sys; print('  mean', round(json.load(open(sys.argv[1]))['mean_mae_rad']*1e3,2), 'mrad')" "$out/replay-known.json"
time "$bin" servo-fit --logs "$out/logs" --model "$model" --trials "$trials" --out "$out/fit-$model.json" --json > "$out/fit.json"
python3 - "$params" "$out/fit-$model.json" <<'PY'
import json, sys
known, fit = (json.load(open(p)) for p in sys.argv[1:3])
print(f"{'parameter':28} {'known':>12} {'recovered':>12} {'ratio':>8}")
for k, v in known.items():
    if isinstance(v, (int, float)) and not isinstance(v, bool) and k in fit:
        r = fit[k] / v if v else float('nan')
        print(f"{k:28} {v:12.5g} {fit[k]:12.5g} {r:8.3f}")
PY
