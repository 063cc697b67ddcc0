#!/usr/bin/env python3
"""A ROS 2 bag directory, read by `rosbags` (an independent rosbag2 reader and CDR decoder).

Opens BAG (its metadata.yaml and MCAP file) with `rosbags.rosbag2.Reader`, registers the
`pipesnake_msgs` types from the package's own `.msg` files in MSG_DIR (not from the bag) on
the ROS 2 Humble type store, deserializes every message and prints one JSON object: per
topic its type, the count metadata.yaml gives and the count read, its offered QoS; `/joint_states`' names,
stamps (ns) and positions; `/controller`'s r and nominal angles; the child frames of the
first `/tf` message and their parent; `/events`' texts and levels; the robot description's
length. NaN (a mirror runs no controller) is null. Exit 2 on a bag it cannot read.

usage: rosbag_read.py BAG_DIR MSG_DIR
"""

import json
import math
import sys
from pathlib import Path

from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore, get_types_from_msg


def num(x) -> float | None:
    """A number for JSON: NaN (nothing to report, as a mirror's controller) is null."""
    x = float(x)
    return x if math.isfinite(x) else None


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    bag, msg_dir = Path(sys.argv[1]), Path(sys.argv[2])
    store = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for f in sorted(msg_dir.glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"pipesnake_msgs/msg/{f.stem}"))
    store.register(types)
    out = {
        "topics": {},
        "joint_states": {"name": None, "stamps_ns": [], "position": []},
        "controller": {"r": [], "nominal_angle": []},
        "tf": {"parents": None, "children": None, "count": 0},
        "events": [],
        "robot_description_len": None,
    }
    try:
        with Reader(bag) as r:
            for c in r.connections:
                qos = [
                    {"durability": q.durability.name, "reliability": q.reliability.name, "depth": q.depth}
                    for q in c.ext.offered_qos_profiles
                ]
                out["topics"][c.topic] = {"type": c.msgtype, "metadata_count": c.msgcount, "read": 0, "qos": qos}
            for c, t, raw in r.messages():
                m = store.deserialize_cdr(raw, c.msgtype)
                out["topics"][c.topic]["read"] += 1
                if c.topic == "/joint_states":
                    js = out["joint_states"]
                    if js["name"] is None:
                        js["name"] = list(m.name)
                    js["stamps_ns"].append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
                    js["position"].append([num(x) for x in m.position])
                elif c.topic == "/controller":
                    out["controller"]["r"].append(num(m.r))
                    out["controller"]["nominal_angle"].append([num(x) for x in m.nominal_angle])
                elif c.topic == "/tf":
                    tf = out["tf"]
                    if tf["children"] is None:
                        tf["children"] = [x.child_frame_id for x in m.transforms]
                        tf["parents"] = sorted({x.header.frame_id for x in m.transforms})
                    tf["count"] += 1
                elif c.topic == "/events":
                    out["events"].append({"level": int(m.level), "msg": m.msg})
                elif c.topic == "/robot_description":
                    out["robot_description_len"] = len(m.data)
    except Exception as e:  # noqa: BLE001 - any failure to read is the answer
        print(f"rosbag_read.py: {bag}: {type(e).__name__}: {e}", file=sys.stderr)
        return 2
    print(json.dumps(out, allow_nan=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
