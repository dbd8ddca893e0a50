"""The hw node over real DDS against the emulated devices (mario_hw.fake_devices, a process
of their own, on ptys): the twin's topics, the watchdog, diagnostics, and a clean SIGINT
(wheels stopped, torque off), read back from the devices."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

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


def state(folder: Path) -> dict:
    for _ in range(50):
        try:
            return json.loads((folder / "state.json").read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            time.sleep(0.02)
    raise AssertionError("no device state")


def wheel_commands(folder: Path) -> list[int]:
    return [v for c in state(folder)["motors"]["controllers"].values()
            for v in c["command_counts_s"]]


@pytest.fixture
def devices(tmp_path):
    folder = tmp_path / "dev"
    proc = subprocess.Popen([sys.executable, "-m", "mario_hw.fake_devices", "--dir", str(folder),
                             "--state-period-s", "0.02", "--linger-s", "1.0"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 30.0
    while not (folder / "state.json").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    yield folder
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=10)


def test_hw_node_drives_emulated_devices_over_dds(devices, start_node, probe):
    paths = {"servo_port": "servos", "motor_port": "motors", "imu_port": "imu"}
    ports = [a for k, v in paths.items() for a in ("-p", f"{k}:={devices / v}")]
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
    msg = states[-1][1]
    assert list(msg.name) == NAMES
    for k in range(4):
        assert msg.position[k] == pytest.approx(STEER[k], abs=hx.TICK_RAD)
        assert msg.velocity[4 + k] == pytest.approx(WHEEL[k], rel=0.02)
    enc = HwParams().wheel_encoders()[0]
    assert wheel_commands(devices) == [enc.counts_s(w) for w in WHEEL]
    cal = HwParams().servo_calibrations()
    servos = state(devices)["servos"]["servos"]
    assert [servos[str(i)]["goal_ticks"] for i in (1, 2, 3, 4)] == [
        cal[k].rad_to_ticks(STEER[k])[0] for k in range(4)]
    assert imus and imus[-1].header.frame_id == "imu_link"
    assert imus[-1].linear_acceleration.z == pytest.approx(9.81, abs=0.2)
    assert imus[-1].orientation_covariance[0] == pytest.approx(0.0025)

    # silence: the watchdog stops the wheels after 0.5 s, the steering holds (torque on)
    last_command = time.monotonic()
    deadline = last_command + 4.0
    while any(wheel_commands(devices)) and time.monotonic() < deadline:
        probe.spin_for(0.01)
    stopped = state(devices)
    stopped_s = stopped["t_monotonic_s"] - last_command
    # not before the 0.5 s watchdog; the upper bound is loose because a loaded CI machine can
    # stall the node for a while (the tight figure is test_faults' and `mario bench hw`'s)
    assert 0.45 < stopped_s < 2.5, stopped_s
    assert "wheels stopped: watchdog" in node.output()
    assert all(s["torque"] == hx.Torque.ON for s in stopped["servos"]["servos"].values())

    # diagnostics: one status per device, the node's own loop rate
    assert probe.spin_until(lambda: len(diags) >= 2, 5.0)
    by_name = {s.name: s for s in diags[-1].status}
    assert {"mario_hw: servo1 (id 1)", "mario_hw: motor controller 0x80",
            "mario_hw: imu (razor)", "mario_hw: control loop"} <= set(by_name)
    for status in by_name.values():
        values = {kv.key: kv.value for kv in status.values}
        assert status.level != b"\x02", (status.name, status.message)
        if "servo" in status.name or "controller" in status.name:
            assert int(values["answered"]) > 5
    # paced at 50 Hz; on a 2-core machine shared by many jobs cycles run late (at load 44 we
    # saw 230 ms cycles; the figures are `mario bench hw`'s, docs/hw.md): this checks the
    # loop keeps running and reports its rate
    def cycles(d: DiagnosticArray) -> int:
        loop = next(s for s in d.status if s.name == "mario_hw: control loop")
        return int({kv.key: kv.value for kv in loop.values}["cycles"])

    assert cycles(diags[-1]) > cycles(diags[0])

    # a command again, then Ctrl-C: wheels stopped, torque off, exit 0
    for _ in range(10):
        pub.publish(command(STEER, WHEEL))
        probe.spin_for(0.02)
    assert node.stop() == 0
    time.sleep(0.2)
    final = state(devices)
    assert all(s["torque"] == hx.Torque.FREE for s in final["servos"]["servos"].values())
    assert wheel_commands(devices) == [0, 0, 0, 0]
    assert "wheels stopped, servo torque off" in node.log_path.read_text()
