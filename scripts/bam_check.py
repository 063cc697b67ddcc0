#!/usr/bin/env python3
"""pipesnake's servo joint against BAM's own simulator, on BAM's pendulum.

Runs `pipesnake servo-bench --trajectory lift-and-drop` with an actuator from a BAM params file
and rolls the same pendulum out with BAM (`better-actuator-models` 1.0.2: `bam.simulate.Simulator`,
its firmware model `compute_control` and its DC-motor torque), with the same parameters: BAM's
MX firmware gain (kp 32 × error gain 0.158, duty limit 0.9625) becomes pipesnake's position-mode
P gain in N·m/rad, D gain 0. Compares the arm's angle over the torque-off part (t = 2 … 6 s, the
arm falling through the gear's friction) and prints one JSON line; exits 1 when its RMS exceeds
--max-rms (0.03 rad), 2 on bad input.

usage: bam_check.py PIPESNAKE PARAMS.json [--mass KG] [--arm-mass KG] [--length M] [--max-rms RAD]
"""

import argparse
import json
import math
import subprocess
import sys
import tempfile


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pipesnake")
    ap.add_argument("params")
    ap.add_argument("--mass", type=float, default=0.5)
    ap.add_argument("--arm-mass", type=float, default=0.1)
    ap.add_argument("--length", type=float, default=0.15)
    ap.add_argument("--max-rms", type=float, default=0.03)
    a = ap.parse_args()

    try:
        import numpy as np
        from bam.model import load_model
        from bam.simulate import Simulator
        from bam.trajectory import trajectories
    except ImportError as e:
        print(f"bam_check: BAM is not installed ({e}); see scripts/test.sh", file=sys.stderr)
        return 2

    with open(a.params) as f:
        params = json.load(f)
    model = load_model(a.params)
    act = model.actuator
    log = {"mass": a.mass, "arm_mass": a.arm_mass, "length": a.length, "kp": act.kp}
    act.load_log(log)
    dt = 0.001
    traj = trajectories["lift_and_drop"]
    sim = Simulator(model)
    sim.reset(0.0, 0.0)
    bam_q = []
    for k in range(int(round(traj.duration / dt))):
        t = k * dt
        goal, enable = traj(t)
        bam_q.append(float(sim.q))
        control = act.compute_control(goal, sim.q, sim.dq, dt)
        sim.step(control, enable, dt)

    # BAM's firmware: duty = error_gain·kp·Δq, torque = kt·V·duty/R: N·m per rad at stall.
    kt, r = params["kt"], params["R"]
    kp_si = act.error_gain * act.kp * kt * act.vin / r
    with tempfile.TemporaryDirectory() as out:
        cmd = [
            a.pipesnake, "servo-bench", "--trajectory", "lift-and-drop", "--mode", "position",
            "--params", a.params, "--mass", str(a.mass), "--arm-mass", str(a.arm_mass),
            "--length", str(a.length), "--out", out,
            "--set", f"servo.position_mode_kp_nm_per_rad={kp_si}",
            "--set", "servo.position_mode_kd_nms_per_rad=0",
            "--set", f"servo.supply_voltage_v={act.vin}",
            "--set", "randomize.actuator_spread=0",
        ]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0:
            print(f"bam_check: pipesnake failed: {run.stderr.strip()}", file=sys.stderr)
            return 2
        rows = []
        with open(f"{out}/servo.csv") as f:
            header = f.readline().strip().split(",")
            for line in f:
                rows.append(dict(zip(header, line.strip().split(","))))
    ours = np.array([float(r["q_rad"]) for r in rows])
    t = np.array([float(r["t"]) for r in rows])
    bam = np.array(bam_q[: len(ours)])
    off = t >= 2.0
    on = ~off
    rms_off = float(np.sqrt(np.mean((ours[off] - bam[off]) ** 2)))
    rms_on = float(np.sqrt(np.mean((ours[on] - bam[on]) ** 2)))
    result = {
        "params": a.params,
        "model": params.get("model"),
        "actuator": params.get("actuator"),
        "kp_nm_per_rad": kp_si,
        "rms_torque_off_rad": rms_off,
        "rms_torque_on_rad": rms_on,
        "final_q_ours_rad": float(ours[-1]),
        "final_q_bam_rad": float(bam[-1]),
        "max_rms_rad": a.max_rms,
        "ok": bool(rms_off <= a.max_rms and math.isfinite(rms_off)),
    }
    print(json.dumps(result))
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
