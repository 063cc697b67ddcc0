#!/usr/bin/env bash
# pipesnake bench beside the MuJoCo model of the same scene (scripts/mujoco/), in one
# run on one machine: MuJoCo's real-time factor with contacts at a 1 ms step, then pipesnake's
# (default: the geared servo, rotor joints; then the ideal servo on impulse joints, and the
# geared servo on multibody joints).
# Makes .venv-mujoco (pip: mujoco numpy scipy matplotlib) the first time. Not part of CI.
set -euo pipefail
cd "$(dirname "$0")/.."
anchor=scripts/mujoco/bench.py
[ -f "$anchor" ] || { echo "bench_vs_mujoco: $anchor not found" >&2; exit 2; }
if ! .venv-mujoco/bin/python -c "import mujoco" >/dev/null 2>&1; then
    python3 -m venv .venv-mujoco
    .venv-mujoco/bin/pip install --quiet --disable-pip-version-check mujoco numpy scipy matplotlib
fi
cargo build --release --locked --quiet
out=$(mktemp -d)
.venv-mujoco/bin/python "$anchor" --perf --rr 0.051 --perf-reps 3 --no-plots --out "$out/mj.json" \
    | grep "dt=0.001 contacts=True  rollout(C)"
for i in 1 2 3; do target/release/pipesnake bench --seed 1 | head -1; done
target/release/pipesnake bench --seed 1 --set servo.model=Ideal --set sim.joints=Impulse | head -1
target/release/pipesnake bench --seed 1 --set servo.model=Geared --set sim.joints=Multibody | head -1
rm -rf "$out"
