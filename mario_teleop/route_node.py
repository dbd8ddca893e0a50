"""ROS 2 node ``route_follower``: drives a route by publishing /cmd_vel from the pose.

Parameters: ``route`` (spec string, see :mod:`mario_teleop.routes`), ``speed_m_s``
(0.5), ``pose_topic`` (/ground_truth/odom), ``rate_hz`` (20), ``pose_timeout_s`` (0.5:
a path route holds still while the pose is older than this), ``anchor`` (``origin``: the
route is laid out in the pose's frame from its origin; ``start``: from the first pose,
so the robot drives it wherever it stands). The timer runs on the
node clock, so with ``use_sim_time`` the route runs in sim time. Nothing is
published until the first pose arrives (time-scripted routes start their script
at that moment). When the route is done the node latches True on /route/done
(transient local), keeps publishing zero twists for 1 s, and exits with code 0.
Run: ``python -m mario_teleop.route_node --ros-args -p route:=rectangle:6x4``.
"""

from __future__ import annotations

import sys
from dataclasses import replace

import rclpy
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Bool

from mario_teleop.errors import RouteSpecError, TeleopError
from mario_teleop.follower import RouteFollower
from mario_teleop.ros_conversions import declare_typed, pose_from_odometry, twist_to_msg
from mario_teleop.routes import is_scripted, parse_route
from mario_teleop.twist import ZERO_TWIST, BodyTwist, Pose2D, relative_pose

NODE_NAME = "route_follower"
_RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
_LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
# best effort matches both a reliable (twin) and a sensor-data pose publisher
_POSE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
_LINGER_S = 1.0


def pose_is_stale(now_s: float, pose_at_s: float, timeout_s: float) -> bool:
    """True when the last pose arrived more than ``timeout_s`` ago (node clock)."""
    return now_s - pose_at_s > timeout_s


class RouteNode(Node):
    """The follower's ROS shell; raises RouteSpecError if the route cannot be built."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        spec = declare_typed(self, "route", "")
        speed = declare_typed(self, "speed_m_s", 0.5)
        pose_topic = declare_typed(self, "pose_topic", "/ground_truth/odom")
        rate_hz = declare_typed(self, "rate_hz", 20.0)
        self.pose_timeout_s = declare_typed(self, "pose_timeout_s", 0.5)
        anchor = declare_typed(self, "anchor", "origin")
        # zero twists for this long after the first pose, so every node of a lockstep
        # simulation is connected before the robot moves
        self.start_delay_s = declare_typed(self, "start_delay_s", 0.0)
        if anchor not in ("origin", "start"):
            msg = f"anchor must be 'origin' or 'start', got {anchor!r}"
            raise RouteSpecError(msg)
        self.anchor_at_start = anchor == "start"
        self.start_pose: Pose2D | None = None
        if not spec:
            msg = "parameter route is required, e.g. -p route:=rectangle:6x4"
            raise RouteSpecError(msg)
        if not 0.0 < rate_hz <= 1000.0:
            msg = f"rate_hz must be in (0, 1000], got {rate_hz}"
            raise RouteSpecError(msg)
        if not self.pose_timeout_s > 0.0:
            msg = f"pose_timeout_s must be > 0, got {self.pose_timeout_s}"
            raise RouteSpecError(msg)
        self.route = parse_route(spec, speed)
        self.follower = RouteFollower(self.route)
        self.scripted = is_scripted(self.route)
        self.state = self.follower.initial_state()
        self.pose: Pose2D | None = None
        self.pose_at_s = 0.0
        self.stale = False
        self._told_clock = False
        self.done_at_s: float | None = None
        self.first_pose_s: float | None = None
        self.finished = False
        self._pub = self.create_publisher(Twist, "cmd_vel", _RELIABLE)
        # the same command with the time it was computed for: what evaluation compares the
        # robot's motion against (a /cmd_vel receiver only knows when the message arrived)
        self._pub_stamped = self.create_publisher(TwistStamped, "route/cmd_vel_stamped",
                                                  _RELIABLE)
        self._done_pub = self.create_publisher(Bool, "route/done", _LATCHED)
        self._sub = self.create_subscription(Odometry, pose_topic, self._on_pose, _POSE_QOS)
        self._timer = self.create_timer(1.0 / rate_hz, self._on_timer)
        length = getattr(self.route, "distance_m", None)
        duration = getattr(self.route, "duration_s", None)
        size = f"{length:.1f} m" if length is not None else f"{duration:.1f} s"
        self.get_logger().info(f"route {spec!r} ({size}) at {speed} m/s; waiting for {pose_topic}")

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_pose(self, msg: Odometry) -> None:
        try:
            pose = pose_from_odometry(msg)
        except ValueError as err:
            self.get_logger().warning(f"ignoring pose: {err}", throttle_duration_sec=1.0)
            return
        if self.pose is None:
            if self.get_clock().now().nanoseconds == 0:  # use_sim_time, no /clock yet
                if not self._told_clock:
                    self.get_logger().info("pose received before /clock; waiting for sim time")
                    self._told_clock = True
                return
            self.state = replace(self.state, t0_s=self._now_s())
            self.start_pose = pose
            self.get_logger().info(f"first pose ({pose.x_m:.2f}, {pose.y_m:.2f}, yaw "
                                   f"{pose.yaw_rad:.3f}); driving")
        if self.anchor_at_start and self.start_pose is not None:
            pose = relative_pose(pose, self.start_pose)
        self.pose = pose
        self.pose_at_s = self._now_s()

    def _on_timer(self) -> None:
        if self.pose is None or self.finished:
            return
        now = self._now_s()
        if self.done_at_s is not None:
            # stamped too: a lockstep twin waits for this stream every tick, and a silent
            # linger held every drive 10 s (a lapse) at its end
            self._publish(ZERO_TWIST)
            if now - self.done_at_s >= _LINGER_S:
                self.finished = True
            return
        if self.first_pose_s is None:
            self.first_pose_s = now
        if now - self.first_pose_s < self.start_delay_s:
            self._publish(ZERO_TWIST)
            return
        if pose_is_stale(now, self.pose_at_s, self.pose_timeout_s) and not self.scripted:
            if not self.stale:
                self.get_logger().warning(
                    f"no pose for {now - self.pose_at_s:.2f} s (> {self.pose_timeout_s} s): "
                    f"holding still until it returns")
                self.stale = True
            out, self.state = self.follower.hold(self.state, now)
        else:
            if self.stale:
                self.get_logger().info("pose is back; resuming the route")
                self.stale = False
            out, self.state = self.follower.step(self.state, self.pose, now)
        command = out.command if out.command.is_finite() else ZERO_TWIST
        self._publish(command)
        if out.done:
            self.done_at_s = now
            self._done_pub.publish(Bool(data=True))
            self.get_logger().info(f"route done at ({self.pose.x_m:.3f}, {self.pose.y_m:.3f})")

    def _publish(self, command: BodyTwist) -> None:
        msg = twist_to_msg(command)
        self._pub.publish(msg)
        stamped = TwistStamped(twist=msg)
        stamped.header.stamp = self.get_clock().now().to_msg()
        stamped.header.frame_id = "base_link"
        self._pub_stamped.publish(stamped)


def main(args: list[str] | None = None) -> int:
    """Entry point: ``python -m mario_teleop.route_node --ros-args -p route:=...``."""
    rclpy.init(args=args)
    node = None
    try:
        node = RouteNode()
        while rclpy.ok() and not node.finished:
            rclpy.spin_once(node, timeout_sec=0.1)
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
