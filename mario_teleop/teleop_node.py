"""ROS 2 node ``teleop_twist_joy_node``: /joy → /cmd_vel (teleop_twist_joy + MARIO's modes).

A thin shell around :mod:`mario_teleop.teleop`. Parameters carry teleop_twist_joy's
names (``enable_button``, ``axis_linear.x``, ``scale_angular_turbo.yaw``, ...) plus
``crab_button``, ``coordinated_button``, ``spot_turn_button`` and ``initial_mode``.
Run: ``python -m mario_teleop.teleop_node --ros-args --params-file teleop.yaml``.
"""

from __future__ import annotations

import sys

import rclpy
from geometry_msgs.msg import Twist
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Joy

from mario_teleop.errors import JoyMessageError, TeleopError, TeleopParamError
from mario_teleop.ros_conversions import declare_typed, twist_to_msg
from mario_teleop.teleop import SteeringMode, TeleopParams, initial_state, joy_to_twist
from mario_teleop.twist import ZERO_TWIST

NODE_NAME = "teleop_twist_joy_node"
_RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)

#: ROS parameter name -> TeleopParams field.
PARAMETERS: dict[str, str] = {
    "require_enable_button": "require_enable_button",
    "enable_button": "enable_button",
    "enable_turbo_button": "enable_turbo_button",
    "axis_linear.x": "axis_linear_x",
    "axis_linear.y": "axis_linear_y",
    "axis_angular.yaw": "axis_angular_yaw",
    "scale_linear.x": "scale_linear_x",
    "scale_linear.y": "scale_linear_y",
    "scale_linear_turbo.x": "scale_linear_turbo_x",
    "scale_linear_turbo.y": "scale_linear_turbo_y",
    "scale_angular.yaw": "scale_angular_yaw",
    "scale_angular_turbo.yaw": "scale_angular_turbo_yaw",
    "inverted_reverse": "inverted_reverse",
    "crab_button": "crab_button",
    "coordinated_button": "coordinated_button",
    "spot_turn_button": "spot_turn_button",
}


class TeleopNode(Node):
    """Publishes the teleop twist for each Joy message; raises TeleopParamError on bad params."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        defaults = TeleopParams()
        values = {}
        for ros_name, field in PARAMETERS.items():
            values[field] = declare_typed(self, ros_name, getattr(defaults, field))
        mode_name = declare_typed(self, "initial_mode", defaults.initial_mode.value)
        try:
            values["initial_mode"] = SteeringMode(mode_name)
        except ValueError:
            msg = (f"initial_mode must be one of {[m.value for m in SteeringMode]}, "
                   f"got {mode_name!r}")
            raise TeleopParamError(msg) from None
        self.params = TeleopParams(**values)
        self.state = initial_state(self.params)
        self._pub = self.create_publisher(Twist, "cmd_vel", _RELIABLE)
        self._sub = self.create_subscription(Joy, "joy", self._on_joy, 10)
        p = self.params
        self.get_logger().info(
            f"deadman button {p.enable_button} (required: {p.require_enable_button}), turbo "
            f"{p.enable_turbo_button}; axes x {p.axis_linear_x}, y {p.axis_linear_y}, yaw "
            f"{p.axis_angular_yaw}; modes crab {p.crab_button}, coordinated "
            f"{p.coordinated_button}, spot turn {p.spot_turn_button}; mode {self.state.mode.value}")

    def _on_joy(self, msg: Joy) -> None:
        previous_mode = self.state.mode
        try:
            twist, self.state = joy_to_twist(msg.axes, msg.buttons, self.state, self.params)
        except JoyMessageError as err:
            self.get_logger().warning(f"ignoring Joy message: {err}",
                                      throttle_duration_sec=1.0)
            twist = None if self.state.sent_disable_msg else ZERO_TWIST
            self.state = type(self.state)(mode=self.state.mode, sent_disable_msg=True)
        if self.state.mode is not previous_mode:
            self.get_logger().info(f"steering mode: {self.state.mode.value}")
        if twist is not None:
            self._pub.publish(twist_to_msg(twist))


def main(args: list[str] | None = None) -> int:
    """Entry point: ``python -m mario_teleop.teleop_node --ros-args ...``."""
    rclpy.init(args=args)
    node = None
    try:
        node = TeleopNode()
        rclpy.spin(node)
    except TeleopError as err:
        print(f"{NODE_NAME}: cannot start: {err}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:  # the signal handler shut the context down mid-wait (rclpy's race)
        if node is None or node.context.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
