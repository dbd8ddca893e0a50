"""ekf_filter_node: fuses the configured odomN/imuN/poseN/twistN sources into /odometry/filtered.

Configured with robot_localization's parameter names (docs/fusion.md), e.g.::

    python -m mario_fusion.fusion_node --ros-args --params-file mario_fusion/config/wo_imu.yaml

Publishes nav_msgs/Odometry on /odometry/filtered at ``frequency`` (frame ``world_frame``,
child ``base_link_frame_output``), optionally /accel/filtered, and the filter's counters on
/diagnostics when ``print_diagnostics`` (with ``heading_bias``, a second status: the heading
filter's heading, σ, AHRS error, rate biases, GPS fixes used and refused, hypotheses).
/set_pose (PoseWithCovarianceStamped) resets the pose; robot_localization's SetPose
*service* needs robot_localization/srv/SetPose, which is not available here, so only the
topic is offered. tf2 is not available either: with ``publish_tf`` the transform is not
broadcast (a warning says so); the pose is on the topic.
"""

from __future__ import annotations

import sys
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (
    AccelWithCovarianceStamped,
    PoseWithCovarianceStamped,
    TwistWithCovarianceStamped,
)
from nav_msgs.msg import Odometry
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Imu

from mario_fusion.bag_records import record_from_message
from mario_fusion.config import FusionConfig, SensorKind, parse_params
from mario_fusion.errors import FusionConfigError
from mario_fusion.fusion import FusionCore
from mario_fusion.ros_conversions import (
    filtered_accel_to_ros,
    filtered_odometry_to_ros,
    is_finite_odometry,
    pose_from_ros,
)

NODE_NAME = "ekf_filter_node"
_MSG_TYPES = {SensorKind.ODOM: Odometry, SensorKind.IMU: Imu,
              SensorKind.POSE: PoseWithCovarianceStamped,
              SensorKind.TWIST: TwistWithCovarianceStamped}
#: Declared with these defaults when the parameter file does not set them.
_DEFAULTS: dict[str, Any] = {
    "frequency": 30.0, "two_d_mode": False, "map_frame": "map", "odom_frame": "odom",
    "base_link_frame": "base_link", "world_frame": "odom", "publish_tf": True,
    "publish_acceleration": False, "print_diagnostics": True, "debug": False,
    "smooth_lagged_data": False, "history_length": 0.0, "reset_on_time_jump": True,
    "predict_to_current_time": False, "gravitational_acceleration": 9.80665,
}


def _value(p: Parameter) -> Any:
    v = p.value
    if isinstance(v, (list, tuple)) or hasattr(v, "tolist"):
        return list(v)
    return v


class FusionNode(Node):
    """The rclpy shell around :class:`mario_fusion.fusion.FusionCore`."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, allow_undeclared_parameters=True,
                         automatically_declare_parameters_from_overrides=True)
        for name, default in _DEFAULTS.items():
            if not self.has_parameter(name):
                self.declare_parameter(name, default)
        params = {name: _value(p) for name, p in self.get_parameters_by_prefix("").items()}
        self.config: FusionConfig = parse_params(params)  # raises FusionConfigError
        cfg = self.config
        log = self.get_logger()
        if cfg.debug:
            log.set_level(rclpy.logging.LoggingSeverity.DEBUG)
        if cfg.unknown_parameters:
            log.warning(f"unknown parameters (not used): {', '.join(cfg.unknown_parameters)}")
        if cfg.ignored_parameters:
            log.info("robot_localization parameters accepted without effect here: "
                     f"{', '.join(cfg.ignored_parameters)}")
        for note in cfg.warnings:
            log.warning(note)
        if not any(any(s.mask) for s in cfg.sensors):  # a filter of nothing publishes noise
            msg = ("no sources configured (odom0, imu0, pose0, twist0): nothing to fuse; give "
                   "a config, e.g. --params-file mario_fusion/config/wo_imu.yaml")
            raise FusionConfigError(msg)
        if cfg.publish_tf:
            log.warning("publish_tf is true but tf2 is not available here: no transform is "
                        "broadcast; the estimate is on /odometry/filtered")
        self.core = FusionCore(cfg)
        if cfg.heading_bias is not None:
            hb = cfg.heading_bias
            log.info(f"heading_bias: {hb.heading_source}'s yaw through the heading filter with "
                     f"bias states; yaw rates from {', '.join(r.sensor for r in hb.rate_sources)}"
                     + (f"; two hypotheses: {hb.exact_rate_source} biased or not"
                        if hb.exact_rate_source else ""))
        self._reported: dict[str, int] = {}
        self._subs = []
        for sensor in cfg.sensors:
            if not any(sensor.mask):
                continue
            if sensor.kind == SensorKind.IMU:
                qos = qos_profile_sensor_data
            else:  # best effort receives from reliable and best-effort publishers alike
                qos = QoSProfile(depth=max(10, sensor.queue_size),
                                 reliability=ReliabilityPolicy.BEST_EFFORT)
            self._subs.append(self.create_subscription(
                _MSG_TYPES[sensor.kind], sensor.topic,
                lambda msg, s=sensor: self._on_message(s.kind, s.name, msg), qos))
            modes = "".join(f", {name}" for name, on in (
                ("differential", sensor.differential), ("relative", sensor.relative),
                ("gravity removed", sensor.remove_gravitational_acceleration)) if on)
            log.info(f"{sensor.name}: {sensor.kind.value} on {sensor.topic}, "
                     f"mask {[int(m) for m in sensor.mask]}{modes}")
        self._set_pose_sub = self.create_subscription(
            PoseWithCovarianceStamped, "set_pose", self._on_set_pose,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        # transient local: a node that joins late (a respawned VO resuming from the fused
        # pose) gets the newest estimate even while fusion is not publishing, as in a lockstep
        # drive holding sim time for that node; volatile subscribers match it as before
        self._pub = self.create_publisher(Odometry, cfg.odometry_topic, QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._accel_pub = (self.create_publisher(AccelWithCovarianceStamped, "accel/filtered", 10)
                           if cfg.publish_acceleration else None)
        self._diag_pub = (self.create_publisher(DiagnosticArray, "/diagnostics", 10)
                          if cfg.print_diagnostics else None)
        self._timer = self.create_timer(1.0 / cfg.frequency_hz, self._on_timer)
        self._diag_timer = self.create_timer(1.0, self._on_diagnostics) \
            if cfg.print_diagnostics else None

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_message(self, kind: SensorKind, sensor: str, msg: Any) -> None:
        self.core.add(record_from_message(kind, sensor, msg))
        self._report()

    def _on_set_pose(self, msg: PoseWithCovarianceStamped) -> None:
        rec = pose_from_ros(msg, "set_pose")
        self.get_logger().info(f"set_pose to {rec.position_m.tolist()} at {rec.stamp_s:.3f} s")
        self.core.set_pose(rec)

    def _report(self) -> None:
        """Log what the filter refused: invalid data (warning, with the reason), lost data
        (too old, out of order: warning), gate rejections and late data (debug)."""
        stats = self.core.stats
        log = self.get_logger()
        for kind, name, silent_s in self.core.events:
            topic = self.config.sensor(name).topic
            if kind == "silent":
                held = f"; held at 0: {', '.join(stats.held)}" if stats.held else ""
                log.warning(f"{name} ({topic}) silent for {silent_s:.1f} s{held}")
            else:
                log.warning(f"{name} ({topic}) is back")
        self.core.events.clear()
        for reason, count in stats.invalid.items():
            if count > self._reported.get(reason, 0):
                log.warning(
                    f"measurement rejected ({reason}, {count} so far): {stats.last_invalid_reason}",
                    throttle_duration_sec=1.0)
                self._reported[reason] = count
        for part, count in stats.rejected.items():
            key = f"gate:{part}"
            if count > self._reported.get(key, 0):
                log.debug(f"{part}: beyond its Mahalanobis threshold ({count} so far)")
                self._reported[key] = count
        for name in ("too_old", "out_of_order", "late", "heading_too_old"):
            count = getattr(stats, name)
            if count > self._reported.get(name, 0):
                text = f"{count} measurements {name.replace('_', ' ')} so far (see docs/fusion.md)"
                if name == "late":
                    log.debug(text)
                else:
                    log.warning(text, throttle_duration_sec=5.0)
                self._reported[name] = count

    def _on_timer(self) -> None:
        out = self.core.update(self._now_s())
        self._report()
        if out is None:
            return
        cfg = self.config
        msg = filtered_odometry_to_ros(out, cfg.world_frame, cfg.base_link_frame_output)
        if not is_finite_odometry(msg):
            self.get_logger().error("NaN in the filter output: not published; resetting",
                                    throttle_duration_sec=1.0)
            self.core.reset()
            return
        self._pub.publish(msg)
        if self._accel_pub is not None:
            self._accel_pub.publish(filtered_accel_to_ros(out, cfg.base_link_frame_output))

    def _on_diagnostics(self) -> None:
        stats = self.core.stats.as_dict()
        bad = bool(stats["invalid"] or stats["rejected"])
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if bad else DiagnosticStatus.OK,
            name=f"{self.get_name()}: filter", hardware_id="mario_fusion",
            message="measurements rejected" if bad else "ok",
            values=[KeyValue(key=k, value=str(v)) for k, v in stats.items()])
        arr = DiagnosticArray(status=[status])
        heading = self.core.heading
        if heading is not None:  # the heading filter's own figures (docs/fusion.md)
            summary = heading.summary()
            arr.status.append(DiagnosticStatus(
                level=DiagnosticStatus.OK if summary["started"] else DiagnosticStatus.WARN,
                name=f"{self.get_name()}: heading filter", hardware_id="mario_fusion",
                message="ok" if summary["started"] else "waiting for the first heading",
                values=[KeyValue(key=k, value=str(v)) for k, v in summary.items()]))
        arr.header.stamp = self.get_clock().now().to_msg()
        assert self._diag_pub is not None
        self._diag_pub.publish(arr)


def main(args: list[str] | None = None) -> int:
    """Start the node; exit 0 on Ctrl-C or shutdown, 2 when the configuration cannot work
    (as every node of the graph does)."""
    rclpy.init(args=args)
    node = None
    try:
        node = FusionNode()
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
