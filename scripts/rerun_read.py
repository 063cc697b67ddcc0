#!/usr/bin/env python3
"""A recording, converted by Rerun's command line and read back (an independent MCAP reader).

Runs `rerun mcap convert FILE -o OUT.rrd` (the `rerun` of PyPI's rerun-sdk, beside this
Python), then reads OUT.rrd's chunks with `rerun.chunk.RrdReader` and prints one JSON object:
per entity path the component columns Rerun decoded it into (`McapMessage:data` alone: left
as opaque bytes), the rows of `/joint_states/position`, the first row's scalars, and the
child frames of every `/tf` row. Exit 2 when the conversion or the read fails.

usage: rerun_read.py FILE.mcap OUT.rrd
"""

import json
import os
import subprocess
import sys
from pathlib import Path

from rerun.chunk import RrdReader

from peer_json import clean  # scripts/peer_json.py, beside this file

SKIP = ("rerun.controls", "message_log_time", "message_publish_time", "ros2_timestamp")


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    src, rrd = sys.argv[1], sys.argv[2]
    rerun = Path(sys.executable).with_name("rerun")
    env = dict(os.environ, RERUN_ANALYTICS="0")
    conv = subprocess.run(
        [str(rerun), "mcap", "convert", src, "-o", rrd], capture_output=True, text=True, env=env
    )
    if conv.returncode != 0:
        print(f"rerun_read.py: rerun mcap convert {src}: {conv.stderr.strip()[-2000:]}", file=sys.stderr)
        return 2
    entities: dict[str, set[str]] = {}
    position_rows, position_first, children = 0, None, set()
    try:
        for ch in RrdReader(rrd).stream():
            b = ch.to_record_batch()
            cols = [f.name for f in b.schema if not f.name.startswith(SKIP)]
            # A channel's description row (McapChannel/McapSchema) is not its data.
            data = [c for c in cols if not c.startswith(("McapChannel:", "McapSchema:"))]
            if data:
                entities.setdefault(ch.entity_path, set()).update(data)
            if ch.entity_path == "/joint_states/position" and "Scalars:scalars" in data:
                col = b.column("Scalars:scalars")
                position_rows += len(col)
                if position_first is None and len(col):
                    position_first = [float(x) for x in col[0].as_py()]
            if ch.entity_path == "/tf" and "Transform3D:child_frame" in data:
                for row in b.column("Transform3D:child_frame").to_pylist():
                    children.update(row or [])
    except Exception as e:  # noqa: BLE001 - any failure to read is the answer
        print(f"rerun_read.py: {rrd}: {type(e).__name__}: {e}", file=sys.stderr)
        return 2
    print(
        json.dumps(
            clean(
                {
                    "entities": {k: sorted(v) for k, v in sorted(entities.items())},
                    "joint_position_rows": position_rows,
                    "joint_position_first": position_first,
                    "tf_children": sorted(children),
                }
            ),
            allow_nan=False,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
