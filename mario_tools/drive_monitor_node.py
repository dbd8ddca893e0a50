"""The drive's own listener on the graph: collects what the figures need (and records a bag).

An rclpy node in the ``mario drive`` process, on sim time, subscribing to ground
truth, commands and every estimate. It keeps plain arrays; the figures are computed
by the pure :mod:`mario_tools.drive_metrics`.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.subscription import Subscription
from sensor_msgs.msg import CameraInfo, JointState, NavSatFix
from std_msgs.msg import Bool

from mario_tools.drive_metrics import DriveRecord
from mario_tools.metrics import Trajectory

# Deep queues (the recorder's depth): the figures are computed from what this listener
# took, and a 50-deep queue lost samples when the monitor was starved for a moment (a
# same-seed GPS drive's v_x tracking came out 0.3 % apart; the bags were identical).
_DEPTH = 1000
_RELIABLE = QoSProfile(depth=_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
_SENSOR = QoSProfile(depth=_DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT)
_LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
#: wall seconds the monitor lets messages gather between takes (queues are _DEPTH deep)
_BATCH_S = 0.02
ESTIMATE_TOPICS = ("/wheel/odom", "/vo/odom", "/vo/odom_corrected", "/vo/odom_filtered",
                   "/odometry/filtered")
RECORD_TOPICS = {
    "/ground_truth/odom": "nav_msgs/msg/Odometry", "/wheel/odom": "nav_msgs/msg/Odometry",
    "/vo/odom": "nav_msgs/msg/Odometry", "/vo/odom_corrected": "nav_msgs/msg/Odometry",
    "/odometry/filtered": "nav_msgs/msg/Odometry", "/cmd_vel": "geometry_msgs/msg/Twist",
    "/route/cmd_vel_stamped": "geometry_msgs/msg/TwistStamped",
    "/joint_states": "sensor_msgs/msg/JointState", "/joint_commands": "sensor_msgs/msg/JointState",
    "/imu/data": "sensor_msgs/msg/Imu", "/gps/fix": "sensor_msgs/msg/NavSatFix",
    "/odometry/gps": "nav_msgs/msg/Odometry",  # navsat's output, as the fusion fused it
    "/vo/quality": "diagnostic_msgs/msg/DiagnosticStatus",
    "/vo/odom_filtered": "nav_msgs/msg/Odometry",
    "/vo/drift_status": "diagnostic_msgs/msg/DiagnosticStatus",
    "/base/icr": "geometry_msgs/msg/PointStamped",
    "/base/icr_corrected": "geometry_msgs/msg/PointStamped",
    "/stereo/left/image_rect": "sensor_msgs/msg/Image",
    "/stereo/right/image_rect": "sensor_msgs/msg/Image",
    "/stereo/left/camera_info": "sensor_msgs/msg/CameraInfo",
    "/stereo/right/camera_info": "sensor_msgs/msg/CameraInfo",
}


def _stamp(msg: Any) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _pose_row(msg: Odometry) -> list[float]:
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return [_stamp(msg), p.x, p.y, p.z, q.x, q.y, q.z, q.w]


def take_ready(node: Node, max_passes: int = 1000) -> int:
    """Run the callbacks of every message already delivered to ``node``'s subscriptions.

    rclpy's executor builds a new wait set and wraps each callback in a Task for every
    message it hands over; a listener that only collects can take what is already waiting
    straight from its subscriptions after one wait said something arrived (docs/sim.md,
    *Waits, waitables and a listener that batches*). One message per subscription per pass,
    in the order the subscriptions were made (as one executor wait takes them), passes
    repeated until none is left or ``max_passes`` ran. Timers are left to the executor.
    Returns the number of callbacks run.
    """
    total = 0
    for _ in range(max_passes):
        taken = 0
        for sub in node.subscriptions:
            with sub.handle:
                info = sub.handle.take_message(sub.msg_type, sub.raw)
            if info is None:
                continue
            taken += 1
            if sub._callback_type is Subscription.CallbackType.MessageOnly:
                sub.callback(info[0])
            else:
                sub.callback(*info)
        total += taken
        if taken == 0:
            break
    return total


class DriveMonitor:
    """Owns a sim-time node that listens to the drive; thread-safe collection."""

    def __init__(self, record_path: str | None = None, icr: bool = False,
                 avoidance: bool | None = None, wait_for_vo_s: float | None = None) -> None:
        self.avoidance = avoidance
        rclpy.init()
        self.node = Node("drive_monitor",
                         parameter_overrides=[Parameter("use_sim_time", value=True)])
        self._lock = threading.Lock()
        self.gt: list[list[float]] = []
        self.gt_twist: list[list[float]] = []
        self.est: dict[str, list[list[float]]] = {t: [] for t in ESTIMATE_TOPICS}
        self.cmd: list[list[float]] = []
        self.joint_cmd: list[list[float]] = []
        self.joint_state: list[list[float]] = []
        self.icr: dict[str, list[list[float]]] = {"/base/icr": [], "/base/icr_corrected": []}
        self.vo_quality: list[dict[str, str]] = []
        self.t_start_s: float | None = None
        self.t_end_s: float | None = None
        self._wall_start: float | None = None
        self._wall_end: float | None = None
        n = self.node
        # The twin holds sim time at 0 until this node listens to /ground_truth/odom (its
        # start gate counts listeners). With a camera that waits until VO's /vo/quality has
        # reached this node's subscription too: VO answers the first pair within
        # milliseconds of the start, and a run under load lost that answer (the drive
        # reported the pair at t = 0.01 unanswered while the twin had heard it).
        # wait_for_vo_s: camera drives, the longest wait (the twin's own start gate).
        self._gt_sub = None
        self._gt_not_after = time.monotonic() + (wait_for_vo_s or 0.0)
        if wait_for_vo_s is None:
            self._subscribe_gt()
        for topic in ESTIMATE_TOPICS:
            n.create_subscription(Odometry, topic, lambda m, t=topic: self._on_est(t, m),
                                  _RELIABLE)
        n.create_subscription(Twist, "/cmd_vel", self._on_cmd, _RELIABLE)
        n.create_subscription(TwistStamped, "/route/cmd_vel_stamped", self._on_cmd_stamped,
                              _RELIABLE)
        self.cmd_stamped: list[list[float]] = []
        if icr:  # 300 messages/s more: only when the drive reports singularity figures
            n.create_subscription(JointState, "/joint_commands", self._on_joint_cmd, _RELIABLE)
            n.create_subscription(JointState, "/joint_states", self._on_joint_state, _SENSOR)
            for topic in self.icr:
                n.create_subscription(PointStamped, topic,
                                      lambda m, t=topic: self._on_icr(t, m), _RELIABLE)
        self._quality_sub = n.create_subscription(DiagnosticStatus, "/vo/quality",
                                                  self._on_quality, _RELIABLE)
        # one right camera_info per rendered stereo pair (the twin publishes one per side)
        self.pair_stamps: set[float] = set()
        n.create_subscription(CameraInfo, "/stereo/right/camera_info", self._on_pair, _SENSOR)
        n.create_subscription(Bool, "/route/done", self._on_done, _LATCHED)
        self.gps_fixes: list[list[float]] = []  # t, NavSatStatus status, horizontal variance
        n.create_subscription(NavSatFix, "/gps/fix", self._on_fix, qos_profile_sensor_data)
        self.recorder = None
        if record_path:
            from mario_tools.bag.record_node import attach_recorder
            from mario_tools.bag.writer import BagWriter

            self._writer = BagWriter(record_path, compress_images=True)
            self.recorder = attach_recorder(self.node, self._writer, dict(RECORD_TOPICS))

    def _now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def _subscribe_gt(self) -> None:
        self._gt_sub = self.node.create_subscription(Odometry, "/ground_truth/odom", self._on_gt,
                                                     _RELIABLE)

    def _vo_heard_or_late(self) -> bool:
        """Camera drives: VO's /vo/quality publisher matched (or the twin's gate ran out)."""
        return (self._quality_sub.get_publisher_count() > 0
                or time.monotonic() > self._gt_not_after)

    def _on_gt(self, msg: Odometry) -> None:
        tw = msg.twist.twist
        with self._lock:
            self.gt.append(_pose_row(msg))
            self.gt_twist.append([_stamp(msg), tw.linear.x, tw.linear.y, tw.angular.z])

    def _on_fix(self, msg: NavSatFix) -> None:
        with self._lock:
            self.gps_fixes.append([_stamp(msg), float(msg.status.status),
                                   float(msg.position_covariance[0])])

    def _on_est(self, topic: str, msg: Odometry) -> None:
        with self._lock:
            self.est[topic].append(_pose_row(msg))

    def _on_cmd(self, msg: Twist) -> None:
        t = self._now()
        if t <= 0.0:  # /clock not heard yet: the receipt time would be wrong, drop it
            return
        row = [t, msg.linear.x, msg.linear.y, msg.angular.z]
        with self._lock:
            if self.t_start_s is None and any(abs(v) > 1e-6 for v in row[1:]):
                self.t_start_s = t
                self._wall_start = time.monotonic()
            self.cmd.append(row)

    def _on_cmd_stamped(self, msg: TwistStamped) -> None:
        t = _stamp(msg)
        if t <= 0.0:
            return
        tw = msg.twist
        with self._lock:
            self.cmd_stamped.append([t, tw.linear.x, tw.linear.y, tw.angular.z])

    def _on_joint_cmd(self, msg: JointState) -> None:
        t = _stamp(msg) or self._now()
        with self._lock:
            self.joint_cmd.append([t, *msg.position[:4], *msg.velocity[4:8]])

    def _on_joint_state(self, msg: JointState) -> None:
        with self._lock:  # t, 4 steering angles (rad), 4 wheel rates (rad/s): the twin's
            self.joint_state.append([_stamp(msg), *msg.position[:4], *msg.velocity[4:8]])

    def _on_icr(self, topic: str, msg: PointStamped) -> None:
        with self._lock:
            self.icr[topic].append([_stamp(msg), msg.point.x, msg.point.y])

    def _on_pair(self, msg: CameraInfo) -> None:
        with self._lock:
            self.pair_stamps.add(_stamp(msg))

    def _on_quality(self, msg: DiagnosticStatus) -> None:
        with self._lock:
            self.vo_quality.append({kv.key: kv.value for kv in msg.values})

    def _on_done(self, msg: Bool) -> None:
        if msg.data and self.t_end_s is None:
            self.t_end_s = self._now()
            self._wall_end = time.monotonic()

    def progress_line(self) -> str:
        """One line for stderr: sim time, distance so far, estimates heard."""
        with self._lock:
            n = len(self.gt)
            if n < 2:
                return "waiting for the twin's ground truth"
            xy = np.array([row[1:3] for row in self.gt[:: max(1, n // 2000)]])
            dist = float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))
            heard = [t for t, rows in self.est.items() if rows]
            frames = f"{len(self.vo_quality)} VO frames, " if self.vo_quality else ""
            return (f"sim t = {self.gt[-1][0]:.1f} s, {dist:.1f} m driven, {frames}"
                    f"estimates: {', '.join(heard) or 'none'}")

    def spin_until(self, stop: threading.Event) -> None:
        """Process callbacks until ``stop`` is set (run in a thread)."""
        executor = SingleThreadedExecutor()
        executor.add_node(self.node)
        while not stop.is_set():
            if self._gt_sub is None and self._vo_heard_or_late():
                self._subscribe_gt()
            executor.spin_once(timeout_sec=0.05)
            # the rest of what has arrived, without an executor wait per message, and
            # then a pause to let the next batch gather: this listener needs no latency
            take_ready(self.node)
            stop.wait(_BATCH_S)

    def sim_time_s(self) -> float | None:
        """The latest ground-truth stamp (the twin's sim time), None before the first."""
        with self._lock:
            return self.gt[-1][0] if self.gt else None

    def arrivals(self, topic: str) -> int:
        """How many estimates have arrived on ``topic`` (one of ESTIMATE_TOPICS)."""
        with self._lock:
            return len(self.est[topic])

    def stamp_of(self, topic: str, index: int) -> float:
        """The header stamp of the ``index``-th estimate that arrived on ``topic``."""
        with self._lock:
            return self.est[topic][index][0]

    def wait_vo_drained(self, timeout_s: float) -> bool:
        """Wait (wall) until VO has answered every pair the twin rendered; False on timeout.

        The route's "done" can arrive while VO still works on the last pair (tens of ms,
        more on a loaded machine); stopping then would count that pair as lost.
        """
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                if not self.pair_stamps or len(self.vo_quality) >= len(self.pair_stamps):
                    return True
            time.sleep(0.02)
        return False

    def wall_duration_s(self) -> float | None:
        """Wall seconds between the first command and the end of the route."""
        if self._wall_start is None:
            return None
        return (self._wall_end or time.monotonic()) - self._wall_start

    def record(self) -> DriveRecord | None:
        """The collected arrays as a :class:`DriveRecord` (None if nothing came)."""
        with self._lock:
            if len(self.gt) < 2 or not self.cmd or self.t_start_s is None:
                return None
            gt = np.array(sorted(self.gt))
            est = {t: Trajectory(r[:, 0], r[:, 1:4], r[:, 4:8])
                   for t, rows in self.est.items() if len(rows) >= 2
                   for r in [np.array(sorted(rows))]}
            end = self.t_end_s if self.t_end_s is not None else self.cmd[-1][0]
            # commands stamped by the route where it publishes them (exact), else by receipt
            cmd = np.array(sorted(self.cmd_stamped)) if len(self.cmd_stamped) > 10 else \
                np.array(self.cmd)
            start = self.t_start_s
            if len(self.cmd_stamped) > 10:
                still = ~np.any(np.abs(cmd[:, 1:]) > 1e-6, axis=1)
                moving = cmd[~still]
                start = float(moving[0, 0]) if moving.size else start
                # the end by the route's own stamps (the step it came to rest), not by when
                # /route/done happened to arrive here: same drive, same window
                last = int(np.nonzero(~still)[0][-1]) if moving.size else -1
                if 0 <= last < len(cmd) - 1 and self.t_end_s is not None:
                    end = float(cmd[last + 1, 0])
            # a listener that connects late misses the first commands: the drive starts no
            # later than the ground truth first moves (1 mm from where it stood)
            off = np.linalg.norm(gt[:, 1:3] - gt[0, 1:3], axis=1) > 1e-3
            if off.any():
                start = min(start, float(gt[int(np.argmax(off)), 0]) - 0.1)
            return DriveRecord(Trajectory(gt[:, 0], gt[:, 1:4], gt[:, 4:8]),
                               np.array(sorted(self.gt_twist)), cmd, est, start, end)

    def extra_figures(self, record: DriveRecord) -> dict[str, Any]:
        """VO timing and (for ICR routes) singularity figures."""
        out: dict[str, Any] = {}
        ms = [float(q["ms"]) for q in self.vo_quality if q.get("ms") not in (None, "")]
        if ms:
            out["vo_ms_per_frame"] = {"median": float(np.median(ms)),
                                      "p95": float(np.percentile(ms, 95))}
            failed = sum(q.get("failed", "False").lower() in ("true", "1") for q in
                         self.vo_quality)
            # pairs_rendered: what the twin published; total < pairs_rendered means pairs
            # were lost on the way to VO (or VO skipped them)
            answered = {round(int(q["stamp_ns"]) * 1e-9, 6) for q in self.vo_quality
                        if str(q.get("stamp_ns", "")).isdigit()}
            unanswered = sorted(t for t in self.pair_stamps if round(t, 6) not in answered)
            out["vo_frames"] = {"total": len(self.vo_quality), "failed": failed,
                                "pairs_rendered": len(self.pair_stamps),
                                # sim time of the first few pairs VO never answered
                                "unanswered_s": unanswered[:5]}
        if self.joint_cmd:
            from mario_tools.singularity_figures import singularity_figures

            fig = singularity_figures(np.array(self.joint_cmd),
                                      np.array(self.icr["/base/icr"] or np.zeros((0, 3))),
                                      np.array(self.icr["/base/icr_corrected"]
                                               or np.zeros((0, 3))),
                                      record.t_start_s, record.t_end_s, record.cmd,
                                      avoidance=self.avoidance)
            if fig:
                from mario_tools.drive_metrics import joint_figures

                # what the base commanded and what the servos and wheels did, measured
                fig.update(joint_figures(np.array(self.joint_cmd), "sent",
                                         record.t_start_s, record.t_end_s))
                if len(self.joint_state) >= 2:
                    fig.update(joint_figures(np.array(sorted(self.joint_state)), "measured",
                                             record.t_start_s, record.t_end_s))
                out["singularity"] = fig
        return out

    def close(self) -> None:
        """Finish the bag (if recording) and shut rclpy down."""
        if self.recorder is not None:
            self.recorder.close()
        self.node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
