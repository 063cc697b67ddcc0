#!/usr/bin/env python3
"""A recording's ROS 2 channels, decoded by Foxglove's `mcap-ros2-support` (an independent reader).

Reads an MCAP file's ROS 2 channels with `mcap_ros2.reader.read_ros2_messages` (its own CDR
decoder, driven by the file's ros2msg schemas): `/joint_states` (sensor_msgs/msg/JointState),
`/robot_description` (std_msgs/msg/String), `/controller` (pipesnake_msgs/msg/Controller) and,
in a ROS 2 bag's file, `/tf` (tf2_msgs/msg/TFMessage). Prints one JSON object: for the joint
states, how many, their stamps (ns), the first message's names, and every message's position,
velocity and effort; the robot description's text and how many times it was sent; how many
controller messages and the first one's controller and r; how many /tf messages and the first
one's child frames. NaN is null. Exit 2 on a file it cannot read.

usage: ros2_read.py FILE.mcap
"""

import json
import sys

from mcap_ros2.reader import read_ros2_messages

from peer_json import clean  # scripts/peer_json.py, beside this file


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    states = {"count": 0, "stamps_ns": [], "name": None, "position": [], "velocity": [], "effort": []}
    description = {"count": 0, "data": None}
    controller = {"count": 0, "controller": None, "r": None}
    tf = {"count": 0, "children": None}
    topics = ["/joint_states", "/robot_description", "/controller"]
    try:
        with open(sys.argv[1], "rb") as f:
            from mcap.reader import make_reader

            summary = make_reader(f).get_summary()
            schemas = {c.topic: summary.schemas[c.schema_id].encoding for c in summary.channels.values()}
        if schemas.get("/tf") == "ros2msg":
            topics.append("/tf")
        for m in read_ros2_messages(sys.argv[1], topics=topics):
            msg = m.ros_msg
            if m.channel.topic == "/controller":
                if controller["count"] == 0:
                    controller["controller"] = msg.controller
                    controller["r"] = msg.r
                controller["count"] += 1
            elif m.channel.topic == "/tf":
                if tf["count"] == 0:
                    tf["children"] = [t.child_frame_id for t in msg.transforms]
                tf["count"] += 1
            elif m.channel.topic == "/joint_states":
                states["count"] += 1
                stamp = msg.header.stamp
                states["stamps_ns"].append(stamp.sec * 1_000_000_000 + stamp.nanosec)
                if states["name"] is None:
                    states["name"] = list(msg.name)
                states["position"].append(list(msg.position))
                states["velocity"].append(list(msg.velocity))
                states["effort"].append(list(msg.effort))
            else:
                description["count"] += 1
                description["data"] = msg.data
    except Exception as e:  # noqa: BLE001 - any failure to decode is the answer
        print(f"ros2_read.py: {sys.argv[1]}: {e}", file=sys.stderr)
        return 2
    print(
        json.dumps(
            clean({"joint_states": states, "robot_description": description, "controller": controller, "tf": tf}),
            allow_nan=False,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
