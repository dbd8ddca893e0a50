"""A DDS participant for the two-host test, run as a script inside a network namespace.

  python dds_peer.py watch OUT.json     # on the robot: who publishes /cmd_vel
  python dds_peer.py intrude OUT.json   # elsewhere: try to see the graph and drive it

Runs until SIGINT, then writes what it saw as JSON.
"""

from __future__ import annotations

import json
import signal
import sys
import time

import rclpy
from geometry_msgs.msg import Twist
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState


def main() -> int:
    role, out = sys.argv[1], sys.argv[2]
    rclpy.init()
    node = rclpy.create_node("intruder" if role == "intrude" else "cmd_vel_watcher")
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    seen: dict = {"topics": set(), "cmd_vel_publishers": set(), "joint_states": 0,
                  "joint_states_publishers": 0, "nodes": set()}

    def on_state(_msg: JointState) -> None:
        seen["joint_states"] += 1

    node.create_subscription(JointState, "/joint_states", on_state, qos_profile_sensor_data)
    pub = node.create_publisher(Twist, "/cmd_vel", 10) if role == "intrude" else None
    spin = Twist()
    spin.angular.z = 1.0
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.1)
        if pub is not None:
            pub.publish(spin)
        seen["topics"] |= {name for name, _ in node.get_topic_names_and_types()}
        seen["cmd_vel_publishers"] |= {i.node_name for i in node.get_publishers_info_by_topic(
            "/cmd_vel")}
        seen["joint_states_publishers"] = max(seen["joint_states_publishers"],
                                              node.count_publishers("/joint_states"))
        seen["nodes"] |= set(node.get_node_names()) - {node.get_name()}
        time.sleep(0.05)
    with open(out, "w") as f:
        json.dump({k: sorted(v) if isinstance(v, set) else v for k, v in seen.items()}, f)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
