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
    # Why the file differences WO: fused as absolute x, y the drift passes straight through.
    params["odom0_differential"] = False
    _, absolute, _ = run_filter(parse_params(params), records)
    assert np.linalg.norm(absolute[-1, :2] - truth[-1]) / path > 0.05
