"""The hw node over real DDS against emulated devices on ptys: the twin's topics, the
watchdog, diagnostics, and a clean SIGINT (wheels stopped, torque off)."""

from __future__ import annotations

import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Imu, JointState

from mario_hw import herkulex as hx
from mario_hw.params import HwParams

pytestmark = pytest.mark.slow

NAMES = ["servo1", "servo2", "servo3", "servo4", "motor1", "motor2", "motor3", "motor4"]
STEER = [0.3, -0.3, 0.5, -0.5]
WHEEL = [3.0, 3.0, -3.0, -3.0]


def command(steer, wheel) -> JointState:
    msg = JointState()
    msg.name = NAMES
    msg.position = [*steer, 0.0, 0.0, 0.0, 0.0]
    msg.velocity = [0.0, 0.0, 0.0, 0.0, *wheel]
    return msg


def test_hw_node_drives_emulated_devices_over_dds(rig, start_node, probe):
    ports = [a for k, v in rig.ports().items() for a in ("-p", f"{k}:={v}")]
    node = start_node("mario_hw.hw_node", *ports)
    states: list[tuple[float, JointState]] = []
    imus: list[Imu] = []
    diags: list[DiagnosticArray] = []
    probe.node.create_subscription(JointState, "/joint_states",
                                   lambda m: states.append((time.monotonic(), m)),
                                   qos_profile_sensor_data)
    probe.node.create_subscription(Imu, "/imu/data", imus.append, qos_profile_sensor_data)
    probe.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    pub = probe.node.create_publisher(JointState, "/joint_commands",
                                      QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
    assert probe.spin_until(lambda: len(states) > 5, 30.0), node.output()

    # commands at 50 Hz for 1.5 s: they reach the devices and come back on /joint_states
    t0 = time.monotonic()
    while time.monotonic() - t0 < 1.5:
        pub.publish(command(STEER, WHEEL))
        probe.spin_for(0.02)
    last_command = time.monotonic()
    recent = [t for t, _ in states if t > t0 + 0.5]
    rate = (len(recent) - 1) / (recent[-1] - recent[0])
    # paced at 50 Hz; on a 2-core machine shared by many jobs cycles run late (the figure
    # under load is `mario bench hw`'s, docs/hw.md): this checks the loop keeps running
    assert rate >= 30.0, f"/joint_states at {rate:.1f} Hz"
    msg = states[-1][1]
    assert list(msg.name) == NAMES
    for k in range(4):
        assert msg.position[k] == pytest.approx(STEER[k], abs=hx.TICK_RAD)
        assert msg.velocity[4 + k] == pytest.approx(WHEEL[k], rel=0.02)
    enc = HwParams().wheel_encoders()[0]
    counts = [v for c in rig.motors.controllers.values() for v in c.command_counts_s]
    assert counts == [enc.counts_s(w) for w in WHEEL]
    assert imus and imus[-1].header.frame_id == "imu_link"
    assert imus[-1].linear_acceleration.z == pytest.approx(9.81, abs=0.2)
    assert imus[-1].orientation_covariance[0] == pytest.approx(0.0025)

    # silence: the watchdog stops the wheels after 0.5 s, the steering holds
    assert probe.spin_until(lambda: not any(
        v for c in rig.motors.controllers.values() for v in c.command_counts_s), 2.0)
    stopped_s = time.monotonic() - last_command
    assert 0.45 < stopped_s < 0.8, stopped_s
    assert "wheels stopped: watchdog" in node.output()
    assert all(s.torque == hx.Torque.ON for s in rig.servos.servos.values())
    probe.spin_until(lambda: len(diags) >= 2, 3.0)
    names = {s.name for s in diags[-1].status}
    assert {"mario_hw: servo1 (id 1)", "mario_hw: motor controller 0x80",
            "mario_hw: imu (razor)", "mario_hw: control loop"} <= names
    assert all(s.level == b"\x00" for s in diags[-1].status if "control" not in s.name)

    # a steering command again, then Ctrl-C: wheels stopped, torque off, exit 0
    for _ in range(10):
        pub.publish(command(STEER, WHEEL))
        probe.spin_for(0.02)
    assert node.stop() == 0
    assert rig.wait(lambda: all(s.torque == hx.Torque.FREE for s in rig.servos.servos.values()),
                    2.0)
    assert all(c.command_counts_s == [0, 0] for c in rig.motors.controllers.values())
    assert "wheels stopped, servo torque off" in node.log_path.read_text()
