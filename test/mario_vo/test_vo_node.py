"""The stereo_vo node over real DDS: synthetic pairs in, /vo/odom and /vo/quality out."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mario_tools.ros_env import graph_env
from mario_vo.camera import StereoCamera
from mario_vo.synthetic import CorridorRenderer, CorridorScene, motion_poses

REPO = Path(__file__).resolve().parents[2]
CAM = StereoCamera.zed_vga()
pytestmark = pytest.mark.slow


def _wait(cond, timeout_s: float, spin) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        spin()
        if cond():
            return True
    return False


def test_node_publishes_odometry_quality_and_failure_reports(vo_nodes) -> None:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import CameraInfo, Image

    from mario_vo import ros_conversions as conv

    renderer = CorridorRenderer(CorridorScene(seed=5), CAM)
    rng = np.random.default_rng(0)
    # the camera drives 0.1 m forward per frame: base_link goes +x
    pairs = [renderer.render_pair(p, 1.0, rng) for p in motion_poses(4, np.array([0, 0, 0.1]),
                                                                        np.zeros(3))]
    proc = vo_nodes.start()
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("vo_test_driver", context=ctx)
    try:
        from rclpy.executors import SingleThreadedExecutor
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        spin = lambda: ex.spin_once(timeout_sec=0.05)  # noqa: E731
        odom: list[Odometry] = []
        quality: list[DiagnosticStatus] = []
        rel = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(Odometry, "/vo/odom", odom.append, rel)
        node.create_subscription(DiagnosticStatus, "/vo/quality", quality.append, rel)
        sd = qos_profile_sensor_data
        pub = {name: node.create_publisher(typ, topic, sd) for name, typ, topic in (
            ("li", CameraInfo, "/stereo/left/camera_info"),
            ("ri", CameraInfo, "/stereo/right/camera_info"),
            ("l", Image, "/stereo/left/image_rect"), ("r", Image, "/stereo/right/image_rect"))}
        assert _wait(lambda: all(p.get_subscription_count() > 0 for p in pub.values())
                     and node.count_publishers("/vo/quality") > 0, 30.0, spin), \
            "the VO node did not come up"
        # a first start (no respawn count) starts at the origin: it never listens to the
        # fused pose, whatever fusion publishes (test_vo_resume.py: after a respawn it does)
        fused_pub = node.create_publisher(Odometry, "/odometry/filtered", 10)
        _wait(lambda: False, 0.5, spin)
        assert fused_pub.get_subscription_count() == 0

        def stamp_of(k: int) -> Any:
            return conv.ns_to_stamp(1_000_000_000 + k * 100_000_000)

        def publish_info(stamp: Any) -> None:
            pub["li"].publish(conv.camera_info_to_ros(CAM, False, stamp, "left_optical"))
            pub["ri"].publish(conv.camera_info_to_ros(CAM, True, stamp, "right_optical"))

        def send(k: int, left: np.ndarray, right: np.ndarray, info: bool = True,
                 required: bool = True, answers: int | None = None) -> dict | None:
            """Pair k (with its camera_info first, unless ``info`` is False); the report
            that follows, which must be of pair ``answers`` (default: k)."""
            stamp = stamp_of(k)
            if info:
                publish_info(stamp)
                _wait(lambda: False, 0.2, spin)
            n = len(quality)
            pub["r"].publish(conv.image_to_ros(right, stamp, "right_optical"))
            pub["l"].publish(conv.image_to_ros(left, stamp, "left_optical"))
            got = _wait(lambda: len(quality) > n, 20.0 if required else 3.0, spin)
            if not got and not required:
                return None
            assert got, f"no quality for frame {k}"
            q = conv.quality_from_ros(quality[-1])
            assert q["stamp_ns"] == conv.stamp_to_ns(stamp_of(k if answers is None else answers))
            return q

        # images before any camera_info: the pair waits one pair's time for it, and when the
        # next pair comes without one too, the first is reported failed, saying so (best
        # effort: an image may be lost while the match settles, so go on until one is)
        qm, k = None, -30
        assert send(k, *pairs[0], info=False, required=False) is None  # held, not failed
        for _attempt in range(5):
            k += 1
            qm = send(k, *pairs[0], info=False, required=False, answers=k - 1)
            if qm is not None:
                break
        assert qm is not None and qm["failed"] and "camera_info missing" in qm["reason"]
        # pair k is held now: a camera_info that comes after it (the first one is lost when
        # its subscription matches after the images': the 25 Dec field drive) lets it go
        # on, before the pair that brought the info, so VO starts on it
        n = len(quality)
        for _attempt in range(5):
            publish_info(stamp_of(k))
            if _wait(lambda: len(quality) > n, 3.0, spin):
                break
        q0 = conv.quality_from_ros(quality[-1])
        assert q0["stamp_ns"] == conv.stamp_to_ns(stamp_of(k))
        assert q0["failed"] and "initialising" in q0["reason"] and q0["name"] == "stereo_vo"
        for k in (1, 2):
            q = send(k, *pairs[k])
            assert not q["failed"], q["reason"]
            assert q["inlier_pct"] > 60.0 and q["matches"] > 30 and q["ms"] > 0.0
        black = np.zeros_like(pairs[3][0])
        qb = send(3, black, pairs[3][1], info=False)
        assert qb["failed"] and "black left image" in qb["reason"]
        _wait(lambda: False, 0.5, spin)
        assert len(odom) >= 3                       # start pose + two increments
        last = odom[-1]
        assert last.header.frame_id == "odom" and last.child_frame_id == "base_link"
        assert conv.stamp_to_ns(last.header.stamp) == 1_200_000_000
        pose, pose_cov, twist, _ = conv.odometry_from_ros(last)
        assert pose[0, 3] == pytest.approx(0.2, abs=0.02)      # two 0.1 m steps forward
        assert abs(pose[1, 3]) < 0.02 and abs(pose[2, 3]) < 0.02
        assert twist[0] == pytest.approx(1.0, abs=0.15)        # 0.1 m per 0.1 s
        assert np.all(np.diag(pose_cov) > 0)
        assert proc.poll() is None, "the node died on a black frame"
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


@pytest.mark.parametrize("override, text", [
    ("camera_in_base:=[0.2, 0.0, 0.4]", "camera_in_base must be six finite numbers"),
    ("nms_tua:=40.0", "unknown parameters ['nms_tua']"),
    ("ransac_iters:=0", "ransac_iters must be an integer >= 1, got 0"),
])
def test_node_refuses_bad_parameters_and_says_why(ros_domain: int, override: str,
                                                  text: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "mario_vo.vo_node", "--ros-args", "-p", override,
         "-p", "use_sim_time:=true"],
        env=graph_env(ros_domain), cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert text in proc.stderr
