#!/usr/bin/env python3
"""A recording's ROS 2 channels, decoded by Foxglove's `mcap-ros2-support` (an independent reader).

Reads `/joint_states` (sensor_msgs/msg/JointState) and `/robot_description` (std_msgs/msg/String)
of an MCAP file with `mcap_ros2.reader.read_ros2_messages` (its own CDR decoder, driven by the
file's ros2msg schemas) and prints one JSON object: for the joint states, how many, their
stamps (ns), the first message's names, and every message's position, velocity and effort; the
robot description's text and how many times it was sent. Exit 2 on a file it cannot read.

usage: ros2_read.py FILE.mcap
"""

import json
import sys

from mcap_ros2.reader import read_ros2_messages


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    states = {"count": 0, "stamps_ns": [], "name": None, "position": [], "velocity": [], "effort": []}
    description = {"count": 0, "data": None}
    try:
        for m in read_ros2_messages(sys.argv[1], topics=["/joint_states", "/robot_description"]):
            msg = m.ros_msg
            if m.channel.topic == "/joint_states":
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
    print(json.dumps({"joint_states": states, "robot_description": description}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
