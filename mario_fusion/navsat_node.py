"""navsat_transform_node: /gps/fix + /imu/data + /odometry/filtered → /odometry/gps.

robot_localization's node of that name, with its parameter names (docs/fusion.md, *GPS*)::

    python -m mario_fusion.navsat_node --ros-args --params-file mario_fusion/config/navsat.yaml

Subscribes ``gps/fix`` (NavSatFix), ``imu`` (Imu; robot_localization's topic name, remap it
to /imu/data) and ``odometry/filtered``; publishes ``odometry/gps`` (nav_msgs/Odometry in the
odometry's frame: the robot origin's position with the fix's covariance) and, with
``publish_filtered_gps``, ``gps/filtered`` (NavSatFix of the filtered position). Unknown
parameters stop the node. Fixes with NO_FIX status, NaN or an unknown or zero covariance are
refused with a warning naming the reason and never published. With ``lockstep`` (a MARIO
extension, for drives) each fix is published as it arrives and every fix, used or not, is
answered on ``navsat/status`` (DiagnosticStatus: stamp_ns, used, reason), so the lockstep
twin can hold /clock until navsat has answered and the filter sees the fix on the same tick
in every run.
"""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus

from mario_fusion.errors import FusionConfigError, MeasurementError
from mario_fusion.geometry import rotation_from_quaternion, rpy_from_rotation
from mario_fusion.navsat import (
    GpsFix,
    NavsatTransform,
    heading_from_imu_yaw,
    parse_navsat_params,
)
from mario_fusion.ros_conversions import time_from_ros, time_to_ros

NODE_NAME = "navsat_transform"


def _value(p: Any) -> Any:
    v = p.value
    if isinstance(v, (list, tuple)) or hasattr(v, "tolist"):
        return list(v)
    return v


def _yaw(q: Any) -> float:
    R = rotation_from_quaternion(np.array([q.x, q.y, q.z, q.w], dtype=np.float64))
    return float(rpy_from_rotation(R)[2])


def fix_from_ros(msg: NavSatFix) -> GpsFix:
    """sensor_msgs/NavSatFix → :class:`GpsFix`."""
    return GpsFix(stamp_s=time_from_ros(msg.header.stamp), status=int(msg.status.status),
                  latitude_deg=float(msg.latitude), longitude_deg=float(msg.longitude),
                  altitude_m=float(msg.altitude),
                  covariance_enu=np.asarray(msg.position_covariance,
                                            dtype=np.float64).reshape(3, 3),
                  covariance_type=int(msg.position_covariance_type),
                  frame_id=msg.header.frame_id)


class NavsatNode(Node):
    """The rclpy shell around :class:`mario_fusion.navsat.NavsatTransform`."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, allow_undeclared_parameters=True,
                         automatically_declare_parameters_from_overrides=True)
        params = {name: _value(p) for name, p in self.get_parameters_by_prefix("").items()}
        self.config = parse_navsat_params(params)  # raises FusionConfigError
        self.transform = NavsatTransform(self.config)
        self._fix: GpsFix | None = None
        self._first_fix_s: float | None = None
        self._imu_yaw: float | None = None
        self._odom: Odometry | None = None
        self._refused: dict[str, int] = {}
        sensor = qos_profile_sensor_data
        self.create_subscription(NavSatFix, "gps/fix", self._on_fix, sensor)
        self.create_subscription(Imu, "imu", self._on_imu, sensor)
        self.create_subscription(Odometry, "odometry/filtered", self._on_odom,
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        self._pub = self.create_publisher(Odometry, "odometry/gps", 10)
        self._pub_filtered = (self.create_publisher(NavSatFix, "gps/filtered", 10)
                              if self.config.publish_filtered_gps else None)
        self._pub_status = (self.create_publisher(DiagnosticStatus, "navsat/status", 10)
                            if self.config.lockstep else None)
        self._pending: list[GpsFix] = []
        self._last_filtered_from: Odometry | None = None
        self.create_timer(1.0 / self.config.frequency_hz, self._on_timer)
        if self.config.broadcast_cartesian_transform:
            self.get_logger().warning("broadcast_cartesian_transform: tf2 is not available "
                                      "here, no transform is broadcast")

    def _on_fix(self, msg: NavSatFix) -> None:
        fix = fix_from_ros(msg)
        try:
            self.transform.check(fix)
        except MeasurementError as err:
            count = self._refused[err.reason] = self._refused.get(err.reason, 0) + 1
            if err.reason == "too_uncertain":  # a policy, not bad data
                self.get_logger().info(f"fix not used ({count} so far): {err}",
                                       throttle_duration_sec=10.0)
            else:
                self.get_logger().warning(f"fix refused ({err.reason}, {count} so far): {err}",
                                          throttle_duration_sec=5.0)
            self._answer(msg, err.reason)
            return
        if self._first_fix_s is None:
            self._first_fix_s = fix.stamp_s
        self._fix = fix
        self._pending = [*self._pending[-49:], fix]
        if self.config.lockstep:  # now, before the twin's next /clock (it waits for the answer)
            now_s = self.get_clock().now().nanoseconds * 1e-9
            self._answer(msg, self._publish_pending(now_s))

    def _answer(self, msg: NavSatFix, reason: str) -> None:
        """lockstep: navsat/status for every fix, used or not (stamp_ns names the fix)."""
        if self._pub_status is None:
            return
        status = DiagnosticStatus(name="navsat_transform", hardware_id="gps")
        status.level = DiagnosticStatus.OK if not reason else DiagnosticStatus.WARN
        status.message = "published" if not reason else f"not used: {reason}"
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        status.values = [KeyValue(key="stamp_ns", value=str(stamp_ns)),
                         KeyValue(key="used", value=str(not reason).lower()),
                         KeyValue(key="reason", value=reason)]
        self._pub_status.publish(status)

    def _on_imu(self, msg: Imu) -> None:
        if msg.orientation_covariance[0] == -1.0:
            return
        self._imu_yaw = _yaw(msg.orientation)

    def _on_odom(self, msg: Odometry) -> None:
        self._odom = msg

    def _robot_yaw(self) -> float:
        return _yaw(self._odom.pose.pose.orientation) if self._odom is not None else 0.0

    def _try_datum(self, now_s: float) -> None:
        cfg = self.config
        if cfg.datum is not None:
            self.transform.set_datum_from_parameter(now_s)
        else:
            if self._fix is None or self._odom is None or self._first_fix_s is None:
                return
            if now_s - self._first_fix_s < cfg.delay_s:
                return
            if cfg.use_odometry_yaw:
                heading = heading_from_imu_yaw(self._robot_yaw(), cfg)
            elif self._imu_yaw is None:
                return
            else:
                heading = heading_from_imu_yaw(self._imu_yaw, cfg)
            p = self._odom.pose.pose.position
            self.transform.set_datum(self._fix, heading, np.array([p.x, p.y, p.z]),
                                     self._robot_yaw())
            self._pending = [self._fix]
        f = self._fix
        where = (f"lat {f.latitude_deg:.7f}, lon {f.longitude_deg:.7f}" if f and not cfg.datum
                 else f"datum {cfg.datum}")
        self.get_logger().info(f"datum set: {where}")

    def _on_timer(self) -> None:
        now_s = self.get_clock().now().nanoseconds * 1e-9
        # in lockstep each fix is published as it arrives (_on_fix)
        if not self.config.lockstep:
            self._publish_pending(now_s)
        if self.transform.ready and self._pub_filtered is not None and self._odom is not None \
                and self._odom is not self._last_filtered_from:
            self._publish_filtered(self._pub_filtered, self._odom)

    def _publish_pending(self, now_s: float) -> str:
        """Convert and publish the fixes waiting since the last call; returns why the last of
        them was not published ("no_datum", a refusal's reason, "nan"), "" if it was."""
        if not self.transform.ready:
            self._try_datum(now_s)
            if not self.transform.ready:
                return "no_datum"
        reason = "no_datum"
        world = self._odom.header.frame_id if self._odom is not None else self.config.world_frame
        for fix in self._pending:
            try:
                out = self.transform.to_world(fix, self._robot_yaw())
            except MeasurementError as err:
                self.get_logger().warning(str(err), throttle_duration_sec=5.0)
                reason = err.reason
                continue
            msg = Odometry()
            msg.header.stamp = time_to_ros(out.stamp_s)
            msg.header.frame_id = world or self.config.world_frame
            msg.child_frame_id = self.config.base_link_frame
            pos = msg.pose.pose.position
            pos.x, pos.y, pos.z = (float(v) for v in out.position_m)
            msg.pose.pose.orientation.w = 1.0
            cov = np.zeros((6, 6))
            cov[:3, :3] = out.covariance
            cov[3:, 3:] = np.eye(3) * 1e6  # orientation not measured
            if not np.isfinite(out.position_m).all():
                reason = "nan"
                continue
            msg.pose.covariance = [float(v) for v in cov.ravel()]
            self._pub.publish(msg)
            reason = ""
        self._pending = []
        return reason

    def _publish_filtered(self, pub: Any, odom: Odometry) -> None:
        """gps/filtered: the filter's latest position as a NavSatFix."""
        self._last_filtered_from = odom
        p = odom.pose.pose.position
        lat, lon, alt = self.transform.to_geodetic(np.array([p.x, p.y, p.z]))
        if all(math.isfinite(v) for v in (lat, lon, alt)):
            gps = NavSatFix()
            gps.header.stamp = odom.header.stamp
            gps.header.frame_id = self.config.base_link_frame
            gps.status.status = NavSatStatus.STATUS_FIX
            gps.status.service = NavSatStatus.SERVICE_GPS
            gps.latitude, gps.longitude, gps.altitude = lat, lon, alt
            c = np.asarray(odom.pose.covariance).reshape(6, 6)[:3, :3]
            gps.position_covariance = [float(v) for v in c.ravel()]
            gps.position_covariance_type = NavSatFix.COVARIANCE_TYPE_KNOWN
            pub.publish(gps)


def main(args: list[str] | None = None) -> int:
    """Start the node; exit 0 on Ctrl-C, 2 when the parameters cannot work (as every node of
    the graph does)."""
    rclpy.init(args=args)
    node = None
    try:
        node = NavsatNode()
        rclpy.spin(node)
    except FusionConfigError as err:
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
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
