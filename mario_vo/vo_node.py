"""ROS 2 node ``stereo_vo``: rectified stereo + camera_info -> /vo/odom and /vo/quality.

A thin shell around :class:`mario_vo.odometry.StereoOdometry`: pairs the left and right images
by exact stamp (a small dict of pending stamps; no message_filters here), converts the left
camera's increments to base_link with the ``camera_in_base`` mount, and publishes per frame a
DiagnosticStatus (inlier_pct, reprojection_error_px, matches, failed, reason, ms, stamp_ns).
A bad frame gives a failure report, never a crash; VO resumes on the next good pair.
Run: ``python -m mario_vo.vo_node --ros-args --params-file mario_vo/config/vo.yaml``.
"""

from __future__ import annotations

import array
import dataclasses
import os
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image

from mario_vo import ros_conversions as conv
from mario_vo.errors import VoError, VoParamsError
from mario_vo.extrinsics import (
    DEFAULT_CAMERA_IN_BASE,
    base_increment,
    base_increment_covariance,
    covariance_in_parent,
    optical_in_base,
    propagate_pose_covariance,
)
from mario_vo.geometry import so3_log
from mario_vo.kernels import warm_up as warm_up_kernels
from mario_vo.odometry import FrameResult, StereoOdometry
from mario_vo.pairing import Pair, StereoPairer
from mario_vo.params import VoParams

NODE_NAME = conv.NODE_NAME
_RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: wall seconds a held pair waits after the first resume pose, for the rest of a burst
_RESUME_SETTLE_S = 0.05
#: the newest sample only, kept for a reader that joins late (fusion publishes so)
_LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Variance given to the start pose and to frames whose covariance is not finite.
_FALLBACK_VAR = 1e-2
#: the launcher's respawn counter (mario_tools.launcher.RESPAWN_ENV): > 0 after a crash
_RESPAWN_ENV = "MARIO_RESPAWN_COUNT"
#: Parameters every rclpy node may carry besides ours.
_STANDARD_PARAMS = ("use_sim_time", "qos_overrides")


def _plain(value: Any) -> Any:
    if isinstance(value, (array.array, tuple)):
        return list(value)
    return value


def _failure(reason: str, ms: float = 0.0) -> FrameResult:
    """A failure report for frames that never reach the VO library (missing camera_info ...)."""
    return FrameResult(np.eye(4), np.eye(4), np.full((6, 6), np.nan), 0, 0, 0.0, float("nan"),
                       ms, True, reason)


class StereoVoNode(Node):
    """The VO node; raises VoError when its parameters are invalid."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        dyn = ParameterDescriptor(dynamic_typing=True)
        vo_defaults = {f.name: f.default for f in dataclasses.fields(VoParams)}
        for name, value in vo_defaults.items():
            self.declare_parameter(name, value, dyn)
        self.declare_parameter("camera_in_base", list(DEFAULT_CAMERA_IN_BASE), dyn)
        self.declare_parameter("odom_frame_id", "odom")
        self.declare_parameter("base_frame_id", "base_link")
        self.declare_parameter("max_pending", 8)
        # after a respawn, start from this topic's latest pose (the fused estimate), not at
        # the odom origin: fusion takes VO as an absolute position ("" = always the origin)
        self.declare_parameter("resume_from_topic", "/odometry/filtered")
        declared = set(vo_defaults) | {"camera_in_base", "odom_frame_id", "base_frame_id",
                                       "max_pending", "resume_from_topic"} | set(
                                           _STANDARD_PARAMS)
        given = {name.split(".")[0] for name in self._parameter_overrides}
        unknown = sorted(given - declared)
        if unknown:  # a typo in the YAML must not silently fall back to a default
            msg = f"unknown parameters {unknown}; known: {sorted(declared)}"
            raise VoParamsError(msg)
        self.params = VoParams.from_mapping(
            {n: _plain(self.get_parameter(n).value) for n in vo_defaults})
        self._X = optical_in_base(_plain(self.get_parameter("camera_in_base").value))
        self._odom_frame = str(self.get_parameter("odom_frame_id").value)
        self._base_frame = str(self.get_parameter("base_frame_id").value)

        self._vo: StereoOdometry | None = None
        self._info: dict[str, CameraInfo] = {}
        self._pairer: StereoPairer[Image] = StereoPairer(
            max(1, int(self.get_parameter("max_pending").value)))
        self._pose = np.eye(4)
        self._pose_cov = np.eye(6) * 0.0
        self._ref_stamp_ns: int | None = None
        self._published_start = False
        #: the pose to resume from after a respawn: (pose (4, 4), body covariance (6, 6))
        self._resume: tuple[np.ndarray, np.ndarray] | None = None
        self._resume_subs: list = []  # while a respawned VO waits for its start pose
        #: a respawned VO's first pair, held until the resume pose comes (one pair's time)
        self._held_for_resume: Pair[Image] | None = None
        self._resume_wait_over = False
        self._resume_stamp_ns = -(2**63)  # the newest resume pose's stamp
        self._release_timer = None
        resume_topic = str(self.get_parameter("resume_from_topic").value)
        respawns = os.environ.get(_RESPAWN_ENV, "0")
        if resume_topic and respawns.isdigit() and int(respawns) > 0:
            # two readers: a transient-local one gets the newest fused pose even while
            # fusion is not publishing (a lockstep drive holds sim time until VO answers its
            # pair; MARIO's fusion keeps it), a volatile one matches any publisher (e.g.
            # robot_localization's, which a transient-local reader cannot match: its
            # incompatible-QoS warning is expected there, so it is not logged)
            self._resume_subs = [
                self.create_subscription(
                    Odometry, resume_topic, self._on_resume_pose, _LATCHED,
                    event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False)),
                self.create_subscription(Odometry, resume_topic, self._on_resume_pose, 10)]
            self.get_logger().info(f"respawn {respawns}: resuming from {resume_topic}")

        self._pub_odom = self.create_publisher(Odometry, "/vo/odom", _RELIABLE)
        self._pub_quality = self.create_publisher(DiagnosticStatus, "/vo/quality", _RELIABLE)
        sd = qos_profile_sensor_data
        # camera_info first: the executor takes ready subscriptions in the order they were
        # made, so a pair and its camera_info that arrive together meet the info already in
        # (images first cost every drive its first pair: "camera_info missing")
        self.create_subscription(CameraInfo, "/stereo/left/camera_info",
                                 lambda m: self._on_info("left", m), sd)
        self.create_subscription(CameraInfo, "/stereo/right/camera_info",
                                 lambda m: self._on_info("right", m), sd)
        self.create_subscription(Image, "/stereo/left/image_rect",
                                 lambda m: self._on_image("left", m), sd)
        self.create_subscription(Image, "/stereo/right/image_rect",
                                 lambda m: self._on_image("right", m), sd)
        mount = ", ".join(f"{v:g}" for v in _plain(self.get_parameter("camera_in_base").value))
        self.get_logger().info(f"stereo VO ready: camera_in_base [{mount}], "
                               f"{self.params.ransac_iters} RANSAC draws, half resolution "
                               f"{'on' if self.params.half_resolution else 'off'}")

    def _on_resume_pose(self, msg: Odometry) -> None:
        stamp_ns = conv.stamp_to_ns(msg.header.stamp)
        if stamp_ns < self._resume_stamp_ns:  # the other reader's copy, or older history
            return
        pose, cov, _, _ = conv.odometry_from_ros(msg)
        if np.all(np.isfinite(pose)) and np.all(np.isfinite(cov)):
            self._resume_stamp_ns = stamp_ns
            # the message's covariance is in the parent's axes; the node keeps the body's
            self._resume = (pose, covariance_in_parent(cov, pose[:3, :3].T))
            if self._held_for_resume is not None and self._release_timer is None:
                # a late reader's history comes as a burst, oldest first: take the held pair
                # once it is in (wall time: a lockstep drive's sim time stands still here)
                self._release_timer = self.create_timer(
                    _RESUME_SETTLE_S, self._release_held,
                    clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _take(self, pair: Pair[Image]) -> None:
        """Process a pair; a respawned VO's first pair waits for the resume pose, for one
        pair's time (its start pose is that pose: a pair taken at the origin instead would
        send fusion a jump of the whole distance driven). The next pair gives up waiting."""
        if self._resume_subs and self._resume is None and not self._resume_wait_over:
            if self._held_for_resume is None:
                self._held_for_resume = pair
                return
            self._resume_wait_over = True
        self._release_held()
        self._process(pair.stamp_ns, pair.left, pair.right)

    def _release_held(self) -> None:
        """Process the pair held for the resume pose, if any (with the newest pose in)."""
        if self._release_timer is not None:
            self.destroy_timer(self._release_timer)
            self._release_timer = None
        if self._held_for_resume is not None:
            pair, self._held_for_resume = self._held_for_resume, None
            self._process(pair.stamp_ns, pair.left, pair.right)

    def _start_pose(self) -> None:
        """Before the first published pose of a respawned node: continue from the fused
        pose (the odom frame stays the one fusion and the drive use); else the origin."""
        if not self._resume_subs:
            return
        if self._resume is not None:
            self._pose, self._pose_cov = self._resume[0].copy(), self._resume[1].copy()
            x, y, z = self._pose[:3, 3]
            self.get_logger().info(f"resumed at ({x:.3f}, {y:.3f}, {z:.3f}) m")
        else:
            self.get_logger().warning("respawned, but no pose on the resume topic yet: "
                                      "starting at the odom origin")
        for sub in self._resume_subs:
            self.destroy_subscription(sub)
        self._resume_subs = []

    # -- pairing (mario_vo.pairing: a pair waits one pair's time for its camera_info) -------
    def _on_info(self, side: str, msg: CameraInfo) -> None:
        self._info[side] = msg
        for pair in self._pairer.add_info(side):
            self._take(pair)

    def _on_image(self, side: str, msg: Image) -> None:
        ready, given_up = self._pairer.add_image(side, conv.stamp_to_ns(msg.header.stamp), msg)
        for pair in (*given_up, *ready):  # a given-up pair reports its missing camera_info
            self._take(pair)

    # -- one pair --------------------------------------------------------------------------
    def _process(self, stamp_ns: int, left_msg: Image, right_msg: Image) -> None:
        t0 = time.perf_counter()
        try:
            if "left" not in self._info or "right" not in self._info:
                missing = [s for s in ("left", "right") if s not in self._info]
                raise VoError(f"camera_info missing for {' and '.join(missing)}")
            cam = conv.camera_from_ros(self._info["left"], self._info["right"])
            left = conv.image_from_ros(left_msg)
            right = conv.image_from_ros(right_msg)
        except VoError as err:
            if self._vo is not None:
                self._vo.reset()
            self._report(_failure(str(err), (time.perf_counter() - t0) * 1e3), stamp_ns)
            return
        if self._vo is None:
            self._vo = StereoOdometry(cam, self.params)
        self._vo.reseed(stamp_ns)  # draws tied to the frame: same frame, same RANSAC
        try:
            result = self._vo.process(left, right, camera=cam)
        except (VoError, ValueError, np.linalg.LinAlgError) as err:
            # a frame the library could not digest: report it, start afresh on the next one
            self.get_logger().error(f"VO failed on frame {stamp_ns}: {err!r}")
            self._vo.reset()
            result = _failure(f"internal error: {err}", (time.perf_counter() - t0) * 1e3)
        if not self._published_start and (not result.failed or "initialising" in
                                          result.reason):
            self._start_pose()
        if not result.failed:
            self._integrate(result, stamp_ns, self._ref_stamp_ns)
        elif not self._published_start and "initialising" in result.reason:
            self._publish_odom(stamp_ns, np.zeros(6), np.eye(6) * _FALLBACK_VAR)
            self._published_start = True
        # the pair VO now matches against (None after a bad image) gives the next twist's dt
        self._ref_stamp_ns = stamp_ns if self._vo.has_reference else None
        self._report(result, stamp_ns)

    def _integrate(self, result: FrameResult, stamp_ns: int, ref_ns: int | None) -> None:
        D = base_increment(result.T_k, self._X)
        cov_D = base_increment_covariance(result.covariance, self._X)
        if not np.all(np.isfinite(cov_D)):
            cov_D = np.eye(6) * _FALLBACK_VAR
        self._pose = self._pose @ D
        self._pose_cov = propagate_pose_covariance(self._pose_cov, D, cov_D)
        dt = (stamp_ns - ref_ns) * 1e-9 if ref_ns is not None else 0.0
        if dt > 0.0:
            twist = np.concatenate([D[:3, 3], so3_log(D[:3, :3])]) / dt
            twist_cov = cov_D / dt**2
        else:
            twist, twist_cov = np.zeros(6), np.eye(6) * _FALLBACK_VAR
        self._publish_odom(stamp_ns, twist, twist_cov)
        self._published_start = True

    def _publish_odom(self, stamp_ns: int, twist: np.ndarray, twist_cov: np.ndarray) -> None:
        cov = covariance_in_parent(self._pose_cov, self._pose[:3, :3])
        if not np.any(cov):  # the start pose: tiny rather than zero (EKFs invert it)
            cov = np.eye(6) * 1e-9
        self._pub_odom.publish(conv.odometry_to_ros(
            self._pose, cov, twist, twist_cov, conv.ns_to_stamp(stamp_ns), self._odom_frame,
            self._base_frame))

    def _report(self, result: FrameResult, stamp_ns: int) -> None:
        if result.failed and "initialising" not in result.reason:
            self.get_logger().warning(f"VO frame {stamp_ns} failed: {result.reason}",
                                      throttle_duration_sec=2.0)
        self._pub_quality.publish(conv.quality_to_ros(result, stamp_ns))


def main(args: Sequence[str] | None = None) -> int:
    """Run the node until Ctrl-C or an external shutdown; exit 2 when it cannot start."""
    rclpy.init(args=args)
    node: StereoVoNode | None = None
    code = 0
    try:
        # compile (fresh machine, ~15 s once) or load (~0.1 s) the kernels before the node
        # subscribes, so no image waits in a queue for it and the first pair does not pay it
        t0 = time.perf_counter()
        warm_up_kernels()
        ready_s = time.perf_counter() - t0
        node = StereoVoNode()
        node.get_logger().info(f"VO kernels ready in {ready_s:.2f} s")
        rclpy.spin(node)
    except VoError as err:
        rclpy.logging.get_logger(NODE_NAME).fatal(f"cannot start: {err}")
        print(f"{NODE_NAME}: cannot start: {err}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if node is None or node.context.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
