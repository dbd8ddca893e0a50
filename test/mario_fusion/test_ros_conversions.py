"""Message conversions: each pair round-trips."""

from __future__ import annotations

import numpy as np

from mario_fusion.fusion import FilterOutput
from mario_fusion.geometry import quaternion_from_rpy
from mario_fusion.measurements import ImuMeasurement, OdometryMeasurement, PoseMeasurement
from mario_fusion.ros_conversions import (
    filtered_odometry_to_ros,
    imu_from_ros,
    imu_to_ros,
    is_finite_odometry,
    odometry_from_ros,
    odometry_to_ros,
    pose_from_ros,
    pose_to_ros,
    time_from_ros,
    time_to_ros,
)


def _sym(n: int, seed: int) -> np.ndarray:
    a = np.random.default_rng(seed).normal(size=(n, n))
    return a @ a.T


def test_time_round_trip() -> None:
    for t in (0.0, 1.5, 1432235497.988949113):
        assert abs(time_from_ros(time_to_ros(t)) - t) < 1e-6


def test_odometry_round_trip() -> None:
    rec = OdometryMeasurement("odom0", 12.25, "odom", "base_link", np.array([1.0, 2.0, 3.0]),
                              quaternion_from_rpy(0.1, -0.2, 2.0), _sym(6, 0),
                              np.array([0.5, -0.1, 0.0]), np.array([0.0, 0.01, 0.3]), _sym(6, 1))
    back = odometry_from_ros(odometry_to_ros(rec), "odom0")
    assert (back.sensor, back.frame_id, back.child_frame_id) == ("odom0", "odom", "base_link")
    assert back.stamp_s == rec.stamp_s
    for name in ("position_m", "orientation_xyzw", "pose_covariance", "linear_velocity_mps",
                 "angular_velocity_radps", "twist_covariance"):
        np.testing.assert_allclose(getattr(back, name), getattr(rec, name))


def test_imu_round_trip() -> None:
    rec = ImuMeasurement("imu0", 3.5, "imu_link", quaternion_from_rpy(0.0, 0.1, -3.0),
                         _sym(3, 2), np.array([0.1, 0.2, 0.3]), _sym(3, 3),
                         np.array([0.0, 0.1, 9.8]), _sym(3, 4))
    back = imu_from_ros(imu_to_ros(rec), "imu0")
    for name in ("orientation_xyzw", "orientation_covariance", "angular_velocity_radps",
                 "angular_velocity_covariance", "linear_acceleration_mps2",
                 "linear_acceleration_covariance"):
        np.testing.assert_allclose(getattr(back, name), getattr(rec, name))
    assert back.frame_id == "imu_link" and back.stamp_s == 3.5


def test_pose_round_trip() -> None:
    rec = PoseMeasurement("pose0", 7.0, "map", np.array([1.0, -1.0, 0.5]),
                          quaternion_from_rpy(0, 0, 1.0), _sym(6, 5))
    back = pose_from_ros(pose_to_ros(rec), "pose0")
    np.testing.assert_allclose(back.position_m, rec.position_m)
    np.testing.assert_allclose(back.covariance, rec.covariance)


def test_filtered_odometry_layout() -> None:
    state = np.arange(15, dtype=float) * 0.1
    cov = _sym(15, 6)
    msg = filtered_odometry_to_ros(FilterOutput(4.0, state, cov), "odom", "base_link")
    assert (msg.header.frame_id, msg.child_frame_id) == ("odom", "base_link")
    np.testing.assert_allclose([msg.pose.pose.position.x, msg.pose.pose.position.z], [0.0, 0.2])
    np.testing.assert_allclose(np.reshape(msg.pose.covariance, (6, 6)), cov[:6, :6])
    np.testing.assert_allclose(np.reshape(msg.twist.covariance, (6, 6)), cov[6:12, 6:12])
    np.testing.assert_allclose(msg.twist.twist.angular.z, 1.1)
    q = msg.pose.pose.orientation
    np.testing.assert_allclose([q.x, q.y, q.z, q.w], quaternion_from_rpy(0.3, 0.4, 0.5))
    assert is_finite_odometry(msg)
    msg.twist.twist.linear.x = float("nan")
    assert not is_finite_odometry(msg)


def test_the_offline_runners_output_records_are_the_messages_the_node_publishes() -> None:
    """A chain of filters replayed offline (the Filtered stage feeding SVO + WO + IMU) must
    see the records a subscriber to the node's topic would read, field for field."""
    from mario_fusion.config import parse_params
    from mario_fusion.offline import output_records

    cfg = parse_params({"world_frame": "odom", "base_link_frame_output": "base_footprint",
                        "odom0": "/vo/odom", "odom0_config": [True] * 6 + [False] * 9})
    state = np.arange(15, dtype=float) * 0.1
    cov = _sym(15, 7)
    (rec,) = output_records(cfg, "odom0", np.array([4.0]), state[None], cov[None])
    msg = filtered_odometry_to_ros(FilterOutput(4.0, state, cov), "odom", "base_footprint")
    back = odometry_from_ros(msg, "odom0")
    assert (rec.sensor, rec.stamp_s, rec.frame_id, rec.child_frame_id) == (
        back.sensor, back.stamp_s, back.frame_id, back.child_frame_id)
    for name in ("position_m", "orientation_xyzw", "pose_covariance", "linear_velocity_mps",
                 "angular_velocity_radps", "twist_covariance"):
        np.testing.assert_allclose(getattr(rec, name), getattr(back, name), atol=1e-12,
                                   err_msg=name)
