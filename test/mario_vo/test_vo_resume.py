"""A respawned VO node resumes from the fused pose (a fresh one starts at the odom origin
and does not listen to it: test_vo_node.py).

Fusion takes VO's poses as motion (svo_wo_imu.yaml: differenced, T_prev⁻¹ T_k): a VO that
came back from a crash at the origin would turn the jump from its last pose to the origin
into one huge velocity; an absolute-position configuration (svo_imu.yaml) would be dragged
there. Real DDS: the node in its own process, the launcher's respawn counter in its
environment, /odometry/filtered published beside it.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest

from mario_tools.launcher import RESPAWN_ENV
from mario_vo.camera import StereoCamera
from mario_vo.synthetic import CorridorRenderer, CorridorScene, motion_poses

CAM = StereoCamera.zed_vga()
pytestmark = pytest.mark.slow
FUSED_XYZ, FUSED_YAW = (3.0, -2.0, 0.1), 0.5


def _fused_pose() -> np.ndarray:
    fused = np.eye(4)
    c, s = math.cos(FUSED_YAW), math.sin(FUSED_YAW)
    fused[:2, :2] = [[c, -s], [s, c]]
    fused[:3, 3] = FUSED_XYZ
    return fused


def _drive_respawned_vo(vo_nodes, fused: str) -> tuple[list, str]:
    """A VO node with the launcher's respawn count, three corridor pairs, and the fused pose
    on /odometry/filtered, published ``fused``:
    - ``"before_pairs"``: by a plain (volatile) publisher while VO runs, as
      robot_localization's filter does;
    - ``"latched_before_start"``: once, by a transient-local publisher, before VO starts, and
      never again, as MARIO's fusion in a lockstep drive that holds sim time while VO
      restarts;
    - ``"after_first_pair"``: plain, only after VO has the first pair, which must wait for
      it, and as a burst of older poses first.
    Returns VO's /vo/odom poses and its log."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import CameraInfo, Image

    from mario_vo import ros_conversions as conv

    renderer = CorridorRenderer(CorridorScene(seed=5), CAM)
    rng = np.random.default_rng(0)
    pairs = [renderer.render_pair(p, 1.0, rng) for p in motion_poses(3, np.array([0, 0, 0.1]),
                                                                        np.zeros(3))]
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("vo_resume_test", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)

    def wait(cond, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
            if cond():
                return True
        return False

    fused_msg = conv.odometry_to_ros(_fused_pose(), np.eye(6) * 0.01, np.zeros(6), np.eye(6),
                                     conv.ns_to_stamp(900_000_000), "odom", "base_link")
    latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    fused_pub = node.create_publisher(Odometry, "/odometry/filtered",
                                      latched if fused == "latched_before_start" else 10)
    if fused == "latched_before_start":
        fused_pub.publish(fused_msg)
    proc = vo_nodes.start({RESPAWN_ENV: "1"})
    try:
        odom: list[Odometry] = []
        rel = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(Odometry, "/vo/odom", odom.append, rel)
        sd = qos_profile_sensor_data
        pub = {name: node.create_publisher(typ, topic, sd) for name, typ, topic in (
            ("li", CameraInfo, "/stereo/left/camera_info"),
            ("ri", CameraInfo, "/stereo/right/camera_info"),
            ("l", Image, "/stereo/left/image_rect"), ("r", Image, "/stereo/right/image_rect"))}
        assert wait(lambda: all(p.get_subscription_count() > 0 for p in pub.values()), 30.0), \
            "the VO node did not come up"
        assert wait(lambda: fused_pub.get_subscription_count() > 0, 10.0), \
            "a respawned VO must listen to the fused pose"
        wait(lambda: False, 1.0)  # VO's readers match our writers a moment after the reverse
        def publish_fused() -> None:
            for _ in range(3):
                fused_pub.publish(fused_msg)
                wait(lambda: False, 0.1)

        if fused == "before_pairs":
            publish_fused()
        for k, (left, right) in enumerate(pairs):
            for _attempt in range(5):  # best-effort images: retry a frame lost in transit
                n = len(odom)
                stamp = conv.ns_to_stamp(1_000_000_000 + k * 100_000_000)
                pub["li"].publish(conv.camera_info_to_ros(CAM, False, stamp, "left_optical"))
                pub["ri"].publish(conv.camera_info_to_ros(CAM, True, stamp, "right_optical"))
                wait(lambda: False, 0.2)
                pub["r"].publish(conv.image_to_ros(right, stamp, "right_optical"))
                pub["l"].publish(conv.image_to_ros(left, stamp, "left_optical"))
                if k == 0 and _attempt == 0 and fused == "after_first_pair":
                    if wait(lambda: len(odom) > n, 2.0):  # noqa: B023
                        pytest.fail("the first pair did not wait for the fused pose")
                    # a burst, oldest first, as a late reader's history comes: the held
                    # pair must take the newest, not the first to arrive
                    for back_m in (2.0, 1.0):
                        older = _fused_pose()
                        older[0, 3] -= back_m
                        fused_pub.publish(conv.odometry_to_ros(
                            older, np.eye(6) * 0.01, np.zeros(6), np.eye(6),
                            conv.ns_to_stamp(900_000_000 - round(back_m * 2e7)), "odom",
                            "base_link"))
                    publish_fused()
                if wait(lambda: len(odom) > n, 10.0):  # noqa: B023
                    break
            else:
                pytest.fail(f"no /vo/odom for frame {k}")
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        log = vo_nodes.stop(proc)
    return [conv.odometry_from_ros(m)[0] for m in odom], log


@pytest.mark.parametrize("fused", ["before_pairs", "latched_before_start", "after_first_pair"])
def test_a_respawned_vo_resumes_from_the_fused_pose(vo_nodes, fused) -> None:
    poses, log = _drive_respawned_vo(vo_nodes, fused)
    fused = _fused_pose()
    np.testing.assert_allclose(poses[0], fused, atol=1e-9)
    # two 0.1 m steps forward along the resumed heading
    np.testing.assert_allclose(poses[-1][:3, 3], fused[:3, 3] + 0.2 * fused[:3, 0], atol=0.02)
    assert "resumed at (3.000, -2.000, 0.100) m" in log, log[-2000:]
    assert "incompatible" not in log.lower(), log[-2000:]
    assert os.environ.get(RESPAWN_ENV) is None  # the test's own environment untouched
