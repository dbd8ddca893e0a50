"""ROS 2 node ``mario_hw``: the robot's servos, motor controllers and IMU behind the twin's
topics (docs/interfaces.md), so the rest of the graph cannot tell the two apart.

Subscribes /joint_commands; publishes /joint_states at ``loop_rate_hz`` (50), /imu/data as
the IMU's lines arrive and /diagnostics (one status per device) at ``diagnostics_rate_hz``.
No /joint_commands for ``command_timeout_s`` (0.5 s): wheels stop, steering holds. A device
failing ``stop_after_failures`` cycles in a row stops the wheels until it answers again.
Ctrl-C or SIGTERM: wheels stopped, servo torque off, then exit 0.
Run: ``python -m mario_hw.hw_node --ros-args --params-file mario_hw/config/hw.yaml``.
"""

from __future__ import annotations

import sys
import time
from dataclasses import fields

import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Imu, JointState

from mario_hw import ros_conversions as conv
from mario_hw.driver import HwDriver
from mario_hw.errors import HwConfigError
from mario_hw.params import HwParams

_LATEST = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)  # as the twin
_RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class HwNode(Node):
    """Thin shell around :class:`mario_hw.driver.HwDriver`."""

    def __init__(self) -> None:
        super().__init__("mario_hw", start_parameter_services=False)
        defaults = HwParams()
        for f in fields(HwParams):
            value = getattr(defaults, f.name)
            self.declare_parameter(f.name, list(value) if isinstance(value, tuple) else value)
        values = {f.name: self.get_parameter(f.name).value for f in fields(HwParams)}
        self.params = HwParams.from_mapping(values)
        self.driver = HwDriver(self.params, log=self._log)
        self._pub_joints = self.create_publisher(JointState, "/joint_states",
                                                 qos_profile_sensor_data)
        self._pub_imu = self.create_publisher(Imu, "/imu/data", qos_profile_sensor_data)
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", _RELIABLE)
        self._sub = self.create_subscription(JointState, "/joint_commands", self._on_command,
                                             _LATEST)
        self.refused = 0
        p = self.params
        self.get_logger().info(
            f"hw up: {p.servo_backend} servos on {p.servo_port} @ {p.servo_baud}, controllers "
            f"{[hex(a) for a in p.motor_addresses]} on {p.motor_port} @ {p.motor_baud}, IMU "
            f"{p.imu_port if p.imu_enabled else 'off'}; loop {p.loop_rate_hz} Hz, watchdog "
            f"{p.command_timeout_s} s, stop after {p.stop_after_failures} failed cycles")

    def _log(self, level: str, text: str) -> None:
        logger = self.get_logger()
        if level == "debug":  # retries: at most one line a second
            logger.info(text, throttle_duration_sec=1.0)
        elif level == "info":
            logger.info(text)
        elif level == "warn":
            logger.warning(text)
        else:
            logger.error(text)

    def _on_command(self, msg: JointState) -> None:
        try:
            steer, wheel = conv.joint_commands_from_msg(msg)
        except conv.CommandError as err:
            self.refused += 1
            self.get_logger().warning(f"refused joint command: {err}", throttle_duration_sec=1.0)
            return
        self.driver.command(steer, wheel)

    def stamp_of(self, monotonic_s: float) -> Time:
        """The ROS time of an instant measured on the monotonic clock."""
        now_ns = self.get_clock().now().nanoseconds
        return conv.ns_to_stamp(now_ns - round((time.monotonic() - monotonic_s) * 1e9))

    def step(self) -> None:
        """One control cycle and what it publishes."""
        sample = self.driver.cycle()
        self._pub_joints.publish(conv.joint_sample_to_msg(sample, self.stamp_of(sample.stamp_s)))
        for t, reading in self.driver.imu_readings():
            self._pub_imu.publish(conv.imu_reading_to_msg(reading, self.stamp_of(t),
                                                          self.params.imu_frame_id))

    def publish_diagnostics(self) -> None:
        """/diagnostics now."""
        self._pub_diag.publish(conv.diagnostics_to_msg(
            self.driver.diagnostics(), self.get_clock().now().to_msg()))


def run(node: HwNode, executor: SingleThreadedExecutor) -> None:
    """The fixed-rate loop: commands are taken between cycles, never during one."""
    period = 1.0 / node.params.loop_rate_hz
    diag_period = 1.0 / node.params.diagnostics_rate_hz
    next_cycle = time.monotonic()
    next_diag = next_cycle + diag_period
    node.driver.start()
    while rclpy.ok():
        now = time.monotonic()
        while now < next_cycle:
            executor.spin_once(timeout_sec=next_cycle - now)
            now = time.monotonic()
        executor.spin_once(timeout_sec=0)
        node.step()
        next_cycle += period
        if next_cycle < time.monotonic() - period:  # fell behind: do not try to catch up
            next_cycle = time.monotonic() + period
        if time.monotonic() >= next_diag:
            node.publish_diagnostics()
            next_diag += diag_period


def main(args: list[str] | None = None) -> int:
    """Entry point: ``python -m mario_hw.hw_node --ros-args --params-file hw.yaml``."""
    rclpy.init(args=args)
    node = None
    try:
        node = HwNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        run(node, executor)
    except HwConfigError as err:
        print(f"mario hw: {err}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if node is None or node.context.ok():
            raise
        # a publish raced the signal handler's shutdown (seen under load in CI): clean exit
    finally:
        if node is not None:
            node.driver.shutdown()
            print("mario hw: wheels stopped, servo torque off", file=sys.stderr, flush=True)
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
