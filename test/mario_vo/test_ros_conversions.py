"""Round trips of the VO node's message conversions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mario_vo import ros_conversions as conv
from mario_vo.camera import StereoCamera
from mario_vo.errors import CameraModelError, StereoImageError
from mario_vo.geometry import make_transform, so3_exp
from mario_vo.odometry import FrameResult


def test_stamp_round_trip() -> None:
    ns = 1_234_567_890_123
    assert conv.stamp_to_ns(conv.ns_to_stamp(ns)) == ns


def test_mono_image_round_trip_and_padded_rgb() -> None:
    img = np.arange(12 * 20, dtype=np.uint8).reshape(12, 20)
    msg = conv.image_to_ros(img, conv.ns_to_stamp(5), "left")
    np.testing.assert_array_equal(conv.image_from_ros(msg), img)
    from sensor_msgs.msg import Image
    rgb = Image(height=2, width=3, encoding="rgb8", step=12)   # 9 bytes per row + 3 of padding
    row = [255, 0, 0] * 3 + [7, 7, 7]
    rgb.data = bytes(row * 2)
    gray = conv.image_from_ros(rgb)
    assert gray.shape == (2, 3) and int(gray[0, 0]) == 76     # 0.299 * 255


def test_unsupported_encoding_is_an_error() -> None:
    from sensor_msgs.msg import Image
    with pytest.raises(StereoImageError, match="32FC1"):
        conv.image_from_ros(Image(height=1, width=1, encoding="32FC1", step=4, data=b"\0" * 4))


def test_camera_info_round_trip() -> None:
    cam = StereoCamera.zed_vga()
    stamp = conv.ns_to_stamp(0)
    back = conv.camera_from_ros(conv.camera_info_to_ros(cam, False, stamp, "l"),
                                conv.camera_info_to_ros(cam, True, stamp, "r"))
    assert back.baseline_m == pytest.approx(0.120)
    assert (back.f_px, back.cu_px, back.width, back.height) == (cam.f_px, cam.cu_px, 672, 376)


def test_camera_info_size_mismatch_is_an_error() -> None:
    cam = StereoCamera.zed_vga()
    stamp = conv.ns_to_stamp(0)
    right = conv.camera_info_to_ros(cam, True, stamp, "r")
    right.width = 1280
    with pytest.raises(CameraModelError, match="1280"):
        conv.camera_from_ros(conv.camera_info_to_ros(cam, False, stamp, "l"), right)


@settings(max_examples=30, deadline=None)  # wall time swings with the shared load
@given(st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
       st.lists(st.floats(-50.0, 50.0), min_size=3, max_size=3))
def test_odometry_round_trip(w: list[float], t: list[float]) -> None:
    pose = make_transform(so3_exp(np.array(w)), np.array(t))
    cov = np.diag(np.arange(1.0, 7.0))
    twist = np.array([1.0, 2, 3, 4, 5, 6])
    msg = conv.odometry_to_ros(pose, cov, twist, 2 * cov, conv.ns_to_stamp(9), "odom",
                               "base_link")
    p, c, tw, tc = conv.odometry_from_ros(msg)
    np.testing.assert_allclose(p, pose, atol=1e-9)
    np.testing.assert_array_equal(c, cov)
    np.testing.assert_array_equal(tw, twist)
    np.testing.assert_array_equal(tc, 2 * cov)


def test_quality_round_trip() -> None:
    res = FrameResult(np.eye(4), np.eye(4), np.eye(6), 120, 90, 75.0, 0.42, 12.5, False, "")
    q = conv.quality_from_ros(conv.quality_to_ros(res, 77))
    assert q == {"name": "stereo_vo", "inlier_pct": 75.0, "reprojection_error_px": 0.42,
                 "matches": 120, "inliers": 90, "failed": False, "reason": "", "ms": 12.5,
                 "stamp_ns": 77, "features_left": 0}
    bad = FrameResult(np.eye(4), np.eye(4), np.eye(6), 0, 0, 0.0, float("nan"), 1.0, True,
                      "black left image")
    msg = conv.quality_to_ros(bad, 78)
    q = conv.quality_from_ros(msg)
    assert q["failed"] and q["reason"] == "black left image"
    assert np.isnan(q["reprojection_error_px"])
    assert msg.level == msg.WARN
