"""The shipped Table 8.1 configurations do their job on synthetic drives with known truth."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mario_fusion.config import load_params_file, parse_params
from mario_fusion.geometry import quaternion_from_rpy
from mario_fusion.measurements import ImuMeasurement, OdometryMeasurement
from mario_fusion.offline import run_filter

CONFIG_DIR = Path(__file__).resolve().parents[2] / "mario_fusion" / "config"
_DRIFT = 0.005  # rad/s of WO heading drift


def _drive(seconds: float, rng: np.random.Generator):
    """A 0.6 m/s drive with turns; WO's heading drifts 0.005 rad/s, the IMU's yaw does not.

    Returns (truth xy (N, 2), WO records, IMU records).
    """
    dt = 0.02
    n = int(seconds / dt)
    x = y = yaw = 0.0
    wo_x = wo_y = wo_yaw = 0.0
    truth, wo, imu = [], [], []
    for k in range(n):
        t = k * dt
        v, w = 0.6, 0.25 * math.sin(0.15 * t)
        x += v * math.cos(yaw) * dt
        y += v * math.sin(yaw) * dt
        yaw += w * dt
        # WO integrates the same body motion with a heading that drifts.
        wo_yaw += (w + _DRIFT) * dt
        wo_x += v * math.cos(wo_yaw - (w + _DRIFT) * dt) * dt
        wo_y += v * math.sin(wo_yaw - (w + _DRIFT) * dt) * dt
        truth.append((x, y))
        wo.append(OdometryMeasurement(
            "odom0", t, "odom", "base_link", np.array([wo_x, wo_y, 0.0]),
            quaternion_from_rpy(0, 0, wo_yaw), np.eye(6) * 1e-3,
            np.array([v, 0, 0]), np.array([0, 0, w + _DRIFT]), np.eye(6) * 1e-3))
        if k % 5 == 0:  # 10 Hz IMU (the thesis's), AHRS yaw with 0.01 rad noise
            imu.append(ImuMeasurement(
                "imu0", t + 0.001, "imu_link",
                orientation_xyzw=quaternion_from_rpy(0, 0, yaw + rng.normal(0, 0.01)),
                orientation_covariance=np.eye(3) * 1e-4,
                # the gyro, as a real IMU publishes it (the heading filter takes its rate)
                angular_velocity_radps=np.array([0.0, 0.0, w + rng.normal(0, 0.004)]),
                linear_acceleration_mps2=np.array([0.0, 0.0, 9.80665])))
    return np.array(truth), wo, imu


def test_wo_imu_corrects_the_wheel_odometry_heading_drift() -> None:
    params = load_params_file(CONFIG_DIR / "wo_imu.yaml")
    truth, wo, imu = _drive(120.0, np.random.default_rng(7))
    records = sorted(wo + imu, key=lambda r: r.stamp_s)
    path = np.sum(np.linalg.norm(np.diff(truth, axis=0), axis=1))
    wo_err = np.linalg.norm(wo[-1].position_m[:2] - truth[-1]) / path
    _, states, _ = run_filter(parse_params(params), records)
    fused_err = np.linalg.norm(states[-1, :2] - truth[-1]) / path
    assert wo_err > 0.05  # WO alone: > 5 % of the 72 m path (the thesis's WO: 11.8 %)
    assert fused_err < 0.01  # WO + IMU: under 1 % (the thesis: 1.87 %)
    assert np.all(states[:, 2] == 0.0)  # 2-D
    # Why the file fuses WO's motion (its twist): as absolute x, y the drift passes through.
    params["odom0_config"] = [True, True, False, False, False, True] + [False] * 9
    _, absolute, _ = run_filter(parse_params(params), records)
    assert np.linalg.norm(absolute[-1, :2] - truth[-1]) / path > 0.05


def test_wo_imu_follows_the_wheels_when_their_pose_covariance_has_grown() -> None:
    """The base's slip covariance lets the wheels' pose covariance grow to hundreds of metres
    over a long field drive (docs/base.md). The camera-off file fuses the wheels' twist,
    whose covariance is the step's own, so that growth must not matter: where the robot
    stops and starts, the fused position follows the wheels. (A differenced pose takes the
    sum of the two absolute covariances as its variance, robot_localization's rule; on the
    field 165 m loop that starved the filter, 0.45 → 6.6 m, docs/fusion.md, *The slip
    covariance by default*. Synthetic drives like this one do not reproduce that, not even
    with the base's own covariances: it needs the field's wheels and AHRS.)"""
    dt, x = 0.02, 0.0
    truth, wo, imu = [], [], []
    for k in range(int(120.0 / dt)):
        t = k * dt
        v = 0.6 if (t % 15.0) < 10.0 else 0.0  # stop and go: 10 s at 0.6 m/s, 5 s stopped
        x += v * dt
        # 2 m per metre driven, 96 m after the 48 m drive: the field 165 m loop's wheels
        # reached 130-400 m at the default slip gain (docs/fusion.md)
        sigma = 2.0 * x + 0.03
        cov = np.diag([sigma ** 2, sigma ** 2, 1e-3, 1e-3, 1e-3, min(0.1 * x + 0.03, 3.0) ** 2])
        truth.append((t, x))
        wo.append(OdometryMeasurement(
            "odom0", t, "odom", "base_link", np.array([x, 0.0, 0.0]),
            quaternion_from_rpy(0, 0, 0), cov, np.array([v, 0, 0]), np.zeros(3),
            np.eye(6) * 4e-4))
        if k % 5 == 0:
            imu.append(ImuMeasurement(
                "imu0", t + 0.001, "imu_link", orientation_xyzw=quaternion_from_rpy(0, 0, 0),
                orientation_covariance=np.eye(3) * 1e-4, angular_velocity_radps=np.zeros(3),
                linear_acceleration_mps2=np.array([0.0, 0.0, 9.80665])))
    records = sorted(wo + imu, key=lambda r: r.stamp_s)
    t_true, x_true = np.array(truth).T
    t_s, states, _ = run_filter(parse_params(load_params_file(CONFIG_DIR / "wo_imu.yaml")),
                                records)
    worst_m = np.max(np.abs(states[:, 0] - np.interp(t_s, t_true, x_true)))
    assert worst_m < 0.05  # 5 cm at worst, as with a small covariance
