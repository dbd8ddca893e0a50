"""ROS 2 node ``base_controller``: /cmd_vel + /joint_states → /joint_commands, /wheel/odom, ICR.

A thin shell: every rule lives in pure modules (:mod:`mario_base.controller` for the
timeout/refusal rules and the control step, :mod:`mario_base.odometry` for Kabsch
odometry). Parameters are the fields of :class:`mario_base.params.BaseParams`, same names.
Run: ``python -m mario_base.base_node --ros-args --params-file mario_base/config/base.yaml``.
"""

from __future__ import annotations

import array
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import PointStamped, Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState

from mario_base import ros_conversions as conv
from mario_base.controller import (
    CommandStatus,
    ControllerState,
    command_status,
    control_step,
    refusal,
    should_log,
)
from mario_base.errors import ConversionError, ParamsError
from mario_base.odometry import WheelOdometry
from mario_base.params import BaseParams

NODE_NAME = "base_controller"
_RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
# /cmd_vel: only the newest command matters; a queue would replay stale ones late.
_LATEST = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
_LOG_PERIOD_S = 1.0
#: Parameters every rclpy node may carry besides ours.
_STANDARD_PARAMS = ("use_sim_time",)


def _plain(value: Any) -> Any:
    """ROS parameter value → plain Python (arrays to lists)."""
    if isinstance(value, (array.array, tuple)):
        return list(value)
    return value


class BaseControllerNode(Node):
    """The base controller's ROS shell; raises ParamsError if its parameters are invalid."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        defaults = BaseParams().as_mapping()
        dynamic = ParameterDescriptor(dynamic_typing=True)
        for name, value in defaults.items():
            self.declare_parameter(name, value, dynamic)
        overrides = {name.split(".")[0] for name in self._parameter_overrides}
        unknown = sorted(overrides - set(defaults) - set(_STANDARD_PARAMS) - {"qos_overrides"})
        values = {name: _plain(self.get_parameter(name).value) for name in defaults}
        if unknown:
            values.update({name: None for name in unknown})
        self.params = BaseParams.from_mapping(values)  # raises ParamsError, naming the value
        p = self.params

        self._state = ControllerState.initial()
        self._seeded = False
        self._steered = False  # a moving command has been sent: the servos follow our angles
        self._twist = np.zeros(3)
        self._cmd_received_s: float | None = None
        self._deferred = False  # lockstep: a /cmd_vel waits for its tick's /clock
        self._measured_steer: np.ndarray | None = None
        self._measured_at_s: float | None = None
        self._odom = WheelOdometry(p)
        self._last_tick_s: float | None = None
        self._last_log: dict[str, float] = {}
        self._last_status = CommandStatus.NO_COMMAND

        self._pub_cmd = self.create_publisher(JointState, "/joint_commands", _RELIABLE)
        self._pub_odom = self.create_publisher(Odometry, "/wheel/odom", _RELIABLE)
        self._pub_icr = self.create_publisher(PointStamped, "/base/icr", _RELIABLE)
        self._pub_icr_c = self.create_publisher(PointStamped, "/base/icr_corrected", _RELIABLE)
        # /joint_states first: an executor takes ready messages in creation order, so a
        # reading and a /cmd_vel that wait together step the controller reading first
        self.create_subscription(JointState, "/joint_states", self._on_joint_states,
                                 qos_profile_sensor_data)
        self.create_subscription(Twist, "/cmd_vel", self._on_cmd_vel, _LATEST)
        self.create_timer(p.control_period_s, self._on_control_timer)
        self.get_logger().info(
            f"base controller at {p.control_rate_hz:g} Hz, "
            f"cmd_vel timeout {p.cmd_vel_timeout_s:g} s, "
            f"singularity avoidance {'on' if p.singularity_avoidance else 'off'} "
            f"(q = {p.singular_radius_m:g} m)")
        if p.odom_var_slip_gain > 0.0:
            self.get_logger().info(
                f"wheel odometry covariance follows slip: gain {p.odom_var_slip_gain:g} on the "
                f"Kabsch misfit over {p.odom_slip_window_s:g} s (docs/base.md)")

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _log_throttled(self, key: str, text: str) -> None:
        now = time.monotonic()
        if should_log(self._last_log.get(key), now, _LOG_PERIOD_S):
            self._last_log[key] = now
            self.get_logger().warning(text)

    def _on_cmd_vel(self, msg: Twist) -> None:
        twist = conv.twist_from_ros(msg)
        status = refusal(twist, self.params)
        if status is not CommandStatus.OK:
            self._log_throttled("refused", f"refusing /cmd_vel {twist.tolist()}: {status.value}; "
                                           "stopping")
            twist = np.zeros(3)
        self._twist = twist
        self._cmd_received_s = self._now_s()
        if self.params.lockstep and self._last_tick_s is not None and \
                self._cmd_received_s <= self._last_tick_s:
            self._deferred = True  # came before its tick's /clock: step when the tick comes
        elif self.params.command_on_cmd_vel or self.params.lockstep:
            self._on_timer()

    def _on_control_timer(self) -> None:
        p = self.params
        if p.lockstep and self._deferred:
            self._deferred = False
            self._cmd_received_s = self._now_s()  # it is this tick's command
        elif (p.lockstep and self._cmd_received_s is not None
                and self._now_s() - self._cmd_received_s < 1.5 * p.control_period_s):
            return  # lockstep: this tick's /cmd_vel steps the controller, not the timer
        self._on_timer()

    def _on_joint_states(self, msg: JointState) -> None:
        try:
            reading = conv.joint_state_from_ros(msg)
        except ConversionError as err:
            self._log_throttled("joint_states", f"ignoring /joint_states: {err}")
            return
        self._measured_steer = reading.steer_rad
        self._measured_at_s = self._now_s()
        if not self._seeded:  # start from where the wheels are, not from straight ahead
            self._seeded = True
            if self._steered:
                # the servos are already on their way to the angles sent; jumping the command
                # to where they are now would step it past the steering rate limit
                self.get_logger().warning(
                    "first /joint_states arrived after motion was commanded: keeping the "
                    "commanded steering angles, not the measured ones")
            else:
                self._state = ControllerState.initial(
                    np.clip(reading.steer_rad, -self.params.steer_limit_rad,
                            self.params.steer_limit_rad))
        twist = self._odom.update(reading.stamp_s, reading.steer_rad, reading.wheel_angle_rad)
        if twist is None:
            return  # a repeated or older stamp (replay restart): re-anchored, no motion
        p = self.params
        self._pub_odom.publish(conv.odometry_to_ros(
            self._odom.state.pose, self._odom.state.covariance, twist,
            self._odom.twist_covariance(twist), msg.header.stamp, p.odom_frame_id,
            p.base_frame_id))

    def _on_timer(self) -> None:
        if not self.context.ok():  # shutting down (SIGINT/SIGTERM): publish nothing more
            return
        p = self.params
        now = self._now_s()
        status = command_status(self._cmd_received_s, now, p.cmd_vel_timeout_s)
        if status is CommandStatus.STALE and self._last_status is CommandStatus.OK:
            self.get_logger().info(f"/cmd_vel older than {p.cmd_vel_timeout_s:g} s: wheel "
                                   "speeds zero, steering held")
        self._last_status = status
        twist = self._twist if status is CommandStatus.OK else np.zeros(3)
        self._steered = self._steered or bool(np.any(twist != 0.0))
        dt = p.control_period_s if self._last_tick_s is None else now - self._last_tick_s
        dt = min(max(dt, 0.0), 5.0 * p.control_period_s)
        self._last_tick_s = now
        fresh = command_status(self._measured_at_s, now, p.cmd_vel_timeout_s)
        measured = self._measured_steer if fresh is CommandStatus.OK else None
        out, state = control_step(twist, self._state, p, dt, measured)
        stamp = self.get_clock().now().to_msg()
        try:
            command = conv.joint_command_to_ros(out.steer_rad, out.wheel_rate_rad_s, stamp)
        except ConversionError as err:  # never reached for accepted twists; never send NaN
            self._log_throttled("nan", f"holding the wheels: {err}")
            command = conv.joint_command_to_ros(self._state.steer_cmd_rad, np.zeros(4), stamp)
            state = ControllerState.initial(self._state.steer_cmd_rad)
        self._state = state
        self._pub_cmd.publish(command)
        self._pub_icr.publish(conv.point_to_ros(out.icr_m, stamp, p.base_frame_id))
        self._pub_icr_c.publish(conv.point_to_ros(out.icr_corrected_m, stamp, p.base_frame_id))


def main(args: Sequence[str] | None = None) -> int:
    """Run the node until Ctrl-C or an external shutdown; exit 2 when it cannot start."""
    rclpy.init(args=args)
    node: BaseControllerNode | None = None
    code = 0
    try:
        node = BaseControllerNode()
        rclpy.spin(node)
    except ParamsError as err:
        rclpy.logging.get_logger(NODE_NAME).fatal(f"cannot start: {err}")
        print(f"{NODE_NAME}: cannot start: {err}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if node is None or node.context.ok():
            raise
        # a callback raced the signal handler's shutdown (publish on a dead context): clean
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
