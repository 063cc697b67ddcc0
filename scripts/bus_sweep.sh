#!/usr/bin/env bash
# The experiment's sensitivity to the loop's timing (docs/bus.md, "The loop's timing"):
# every controller over control period x the adapter's latency timer, on the default bus
# (Sync Read/Write at 1 Mbit/s, RDT 0), seeds 100.. (not the experiment's 0-9).
#
#   scripts/bus_sweep.sh [TRIALS] [OUT_DIR]        (defaults: 3 per direction, out/bus-sweep)
set -euo pipefail
cd "$(dirname "$0")/.."
trials=${1:-3}
out=${2:-out/bus-sweep}
bin=${PIPESNAKE:-target/release/pipesnake}
for c in hybrid impedance admittance position; do
  "$bin" sweep --controller "$c" --trials "$trials" --seed 100 \
    --set controller.rate_hz=100,50,25 --set bus.latency_timer_ms=1,4,16,32 \
    --out "$out/$c"
done
