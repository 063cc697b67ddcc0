#!/usr/bin/env python3
"""BAM's own simulator on bench logs: the peer `pipesnake servo-bench --replay` is held to.

Rolls every log of LOGS (a file or a folder of BAM processed logs) out with BAM
(`better-actuator-models` 1.0.2: `bam.model.load_model`, `bam.simulate.Simulator.rollout_log`
with the firmware simulated on the simulated state, as its `mae` does) and prints one JSON line:
{"logs": [{"file", "mae_rad"}], "mean_mae_rad"}. Exit 2 on bad input.

usage: bam_replay.py PARAMS.json LOGS [--trace FILE]
"""

import json
import os
import sys


def main() -> int:
    if len(sys.argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    params, logs_path = sys.argv[1], sys.argv[2]
    try:
        import numpy as np
        from bam.model import load_model
        from bam.simulate import Simulator
    except ImportError as e:
        print(f"bam_replay: BAM is not installed ({e}); see scripts/test.sh", file=sys.stderr)
        return 2
    if os.path.isdir(logs_path):
        files = sorted(
            os.path.join(logs_path, f) for f in os.listdir(logs_path) if f.endswith(".json")
        )
    else:
        files = [logs_path]
    model = load_model(params)
    out = []
    for f in files:
        with open(f) as fh:
            log = json.load(fh)
        log.setdefault("arm_mass", 0.0)
        sim = Simulator(model)
        q, _, _ = sim.rollout_log(log, simulate_control=True)
        measured = np.array([e["position"] for e in log["entries"]])
        mae = float(np.mean(np.abs(np.array(q) - measured)))
        out.append({"file": f, "mae_rad": mae})
    print(json.dumps({"logs": out, "mean_mae_rad": float(np.mean([o["mae_rad"] for o in out]))}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
