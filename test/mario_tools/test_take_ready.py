"""take_ready: the messages already delivered run their callbacks as one executor wait per
pass would take them, without an executor; and the twin's endpoints carry no QoS-event
waitables (each one costs every executor wait on the lockstep's critical path)."""

from __future__ import annotations

import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Int32

from mario_tools.drive_monitor_node import take_ready

_RELIABLE = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE)


def test_take_ready_takes_one_message_per_subscription_per_pass_in_creation_order(ros_domain):
    rclpy.init()
    try:
        node = rclpy.create_node("take_ready_probe", start_parameter_services=False)
        got: list[tuple[str, int]] = []
        node.create_subscription(Int32, "/a", lambda m: got.append(("a", m.data)), _RELIABLE)
        node.create_subscription(Int32, "/b", lambda m: got.append(("b", m.data)), _RELIABLE)
        pub_a = node.create_publisher(Int32, "/a", _RELIABLE)
        pub_b = node.create_publisher(Int32, "/b", _RELIABLE)
        deadline = time.monotonic() + 10.0
        while (pub_a.get_subscription_count() < 1 or pub_b.get_subscription_count() < 1) \
                and time.monotonic() < deadline:
            time.sleep(0.05)
        assert take_ready(node) == 0  # nothing delivered yet: returns at once
        for k in range(3):
            pub_a.publish(Int32(data=k))
        pub_b.publish(Int32(data=10))
        time.sleep(1.0)  # localhost delivery: milliseconds
        assert take_ready(node) == 4
        assert got == [("a", 0), ("b", 10), ("a", 1), ("a", 2)]
        assert take_ready(node) == 0  # each message ran once
        node.destroy_node()
    finally:
        rclpy.shutdown()


def test_the_twins_endpoints_carry_no_qos_event_waitables(ros_domain):
    from mario_sim.twin_node import TwinNode

    rclpy.init()
    try:
        node = TwinNode()
        assert len(list(node.publishers)) >= 5
        assert list(node.waitables) == []  # rclpy's defaults: two per endpoint
        node.twin.close()
        node.destroy_node()
    finally:
        rclpy.shutdown()
