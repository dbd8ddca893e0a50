"""GPS as an absolute x, y source in the EKF (thesis 8.4): gate, outage and a smooth return.

A synthetic alley drive with known truth: wheel odometry with a 2 % scale error (so dead
reckoning drifts), AHRS yaw, and 5 Hz RTK fixes (2 cm) through navsat_transform's core,
except during a 40 s outage "in the row". Checks: a 5 m jump is refused by the gate while
RTK holds; the real RTK return after the outage is accepted; the estimate never jumps more
than a few cm per published step; and the same filter's update matches filterpy's linear
Kalman filter on the same matrices.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyproj
import pytest

from mario_fusion.config import load_params_file, parse_params
from mario_fusion.ekf import Ekf, Measurement, validated
from mario_fusion.fusion import FusionCore
from mario_fusion.geometry import quaternion_from_rpy
from mario_fusion.measurements import ImuMeasurement, OdometryMeasurement
from mario_fusion.navsat import (
    COVARIANCE_TYPE_DIAGONAL_KNOWN,
    STATUS_GBAS_FIX,
    GpsFix,
    NavsatConfig,
    NavsatTransform,
)
from mario_fusion.offline import run_filter

CONFIG_DIR = Path(__file__).resolve().parents[2] / "mario_fusion" / "config"
_GEOD = pyproj.Geod(ellps="WGS84")
_LAT0, _LON0 = 55.944904, -3.186693
_RTK_STD_M = 0.02
_OUTAGE_S = (20.0, 60.0)
_JUMP_AT_S = 10.0


def _geodetic(east_m: float, north_m: float) -> tuple[float, float]:
    az = math.degrees(math.atan2(east_m, north_m))
    lon, lat, _ = _GEOD.fwd(_LON0, _LAT0, az, math.hypot(east_m, north_m))
    return lat, lon


def _drive(rng: np.random.Generator, seconds: float = 90.0):
    """0.5 m/s east along an alley, a U-turn, back. Truth (N, 3: t, x, y), WO, IMU, GPS."""
    dt = 0.02
    nav = NavsatTransform(NavsatConfig(use_local_cartesian=True))
    x = y = yaw = 0.0
    wo_x = wo_y = 0.0
    truth, wo, imu, gps = [], [], [], []
    for k in range(int(seconds / dt)):
        t = k * dt
        v, w = 0.5, (0.35 if 45.0 <= t < 45.0 + math.pi / 0.35 else 0.0)
        x += v * math.cos(yaw) * dt
        y += v * math.sin(yaw) * dt
        # WO reads 2 % long: its motion in the robot frame is scaled (pose and twist alike).
        wo_x += 1.02 * v * math.cos(yaw) * dt
        wo_y += 1.02 * v * math.sin(yaw) * dt
        yaw += w * dt
        truth.append((t, x, y))
        wo.append(OdometryMeasurement(
            "odom0", t, "odom", "base_link", np.array([wo_x, wo_y, 0.0]),
            quaternion_from_rpy(0, 0, yaw), np.eye(6) * 1e-3,
            np.array([1.02 * v, 0, 0]), np.array([0, 0, w]), np.eye(6) * 1e-3))
        if k % 5 == 0:
            imu.append(ImuMeasurement(
                "imu0", t + 0.001, "imu_link",
                orientation_xyzw=quaternion_from_rpy(0, 0, yaw + rng.normal(0, 0.005)),
                orientation_covariance=np.eye(3) * 1e-4,
                # the gyro, as a real IMU publishes it (the heading filter takes its rate)
                angular_velocity_radps=np.array([0.0, 0.0, w + rng.normal(0, 0.004)]),
                linear_acceleration_mps2=np.array([0.0, 0.0, 9.80665])))
        if k % 10 == 0 and not (_OUTAGE_S[0] <= t < _OUTAGE_S[1]):
            e, n = x + rng.normal(0, _RTK_STD_M), y + rng.normal(0, _RTK_STD_M)
            if abs(t - _JUMP_AT_S) < 1e-9:
                n += 5.0  # multipath / a float solution claiming RTK accuracy
            lat, lon = _geodetic(e, n)
            fix = GpsFix(t + 0.002, STATUS_GBAS_FIX, lat, lon, 0.0,
                         np.diag([_RTK_STD_M ** 2] * 2 + [0.05 ** 2]),
                         COVARIANCE_TYPE_DIAGONAL_KNOWN)
            if not nav.ready:
                nav.set_datum(fix, 0.0, np.zeros(3), 0.0)  # robot at the odom origin, east
            out = nav.to_world(fix, yaw)
            cov6 = np.eye(6) * 1e6
            cov6[:3, :3] = out.covariance
            gps.append(OdometryMeasurement("odom1", out.stamp_s, "odom", "base_link",
                                           out.position_m, pose_covariance=cov6))
    return np.array(truth), wo, imu, gps


def _run(params: dict, records: list):
    config = parse_params(params)
    core = FusionCore(config)
    times, states, _ = run_filter(config, records, core)
    return core, times, states


def _errors(truth: np.ndarray, times: np.ndarray, states: np.ndarray) -> np.ndarray:
    tx = np.interp(times, truth[:, 0], truth[:, 1])
    ty = np.interp(times, truth[:, 0], truth[:, 2])
    return np.hypot(states[:, 0] - tx, states[:, 1] - ty)


def _largest_step_jump(truth: np.ndarray, times: np.ndarray, states: np.ndarray) -> float:
    """Largest change of the estimate between published samples beyond the true motion."""
    tx = np.interp(times, truth[:, 0], truth[:, 1])
    ty = np.interp(times, truth[:, 0], truth[:, 2])
    d = np.hypot(np.diff(states[:, 0] - tx), np.diff(states[:, 1] - ty))
    return float(d.max())


@pytest.mark.slow
def test_gps_gate_outage_and_smooth_return() -> None:
    truth, wo, imu, gps = _drive(np.random.default_rng(3))
    records = sorted(wo + imu + gps, key=lambda r: r.stamp_s)
    params = load_params_file(CONFIG_DIR / "wo_imu_gps.yaml")
    core, times, states = _run(params, records)
    err = _errors(truth, times, states)
    # The 5 m jump while RTK holds is refused by the gate (and only that fix).
    assert core.stats.rejected.get("odom1_pose", 0) == 1
    near_jump = (times > _JUMP_AT_S) & (times < _JUMP_AT_S + 1.0)
    assert err[near_jump].max() < 0.1  # the datum itself carries one fix's noise
    # Dead reckoning in the outage drifts (up to 2 % of 20 m ~ 0.4 m; less where the path
    # turns back on itself, and with the heading filter's gyro-and-AHRS heading ~0.2 m) ...
    end_outage = (times > _OUTAGE_S[1] - 0.5) & (times < _OUTAGE_S[1])
    drift = float(err[end_outage].max())
    assert 0.15 < drift < 0.6
    # ... the real RTK return is accepted and pulls the estimate back within seconds, ...
    back = (times > _OUTAGE_S[1] + 5.0) & (times < _OUTAGE_S[1] + 10.0)
    assert err[back].max() < 0.15  # from 0.2-0.6 m at the end of the outage
    # ... without a jump: the largest step is the configured 10 cm limit plus noise.
    jump = _largest_step_jump(truth, times, states)
    assert jump < 0.12, jump
    # Without the step limit the same return is one jump of the whole drift.
    params["odom1_pose_max_step"] = 0.0
    _, times2, states2 = _run(params, records)
    assert _largest_step_jump(truth, times2, states2) > 0.8 * drift
    # Without GPS the drift is not taken back (the U-turn only cancels part of it).
    no_gps = [r for r in records if r.sensor != "odom1"]
    base = parse_params(load_params_file(CONFIG_DIR / "wo_imu.yaml"))
    t3, s3, _ = run_filter(base, no_gps)
    assert _errors(truth, t3, s3).max() > 0.4


def test_ekf_update_matches_filterpy_kalman_filter() -> None:
    """The EKF's correction (Joseph form, eq 6.3-6.5) equals filterpy's KalmanFilter.update on
    the same P, H, R and innovation: an independent oracle for the update."""
    from filterpy.kalman import KalmanFilter

    rng = np.random.default_rng(11)
    A = rng.normal(size=(15, 15))
    P = A @ A.T / 15 + np.eye(15) * 0.1
    x = rng.normal(size=15) * 0.1
    ekf = Ekf(np.eye(15) * 0.01, P)
    ekf.set_state(x, P, 0.0)
    mask = np.zeros(15, dtype=bool)
    mask[[0, 1, 5, 6, 11]] = True
    z = np.zeros(15)
    z[mask] = x[mask] + rng.normal(size=5) * 0.2
    cov = np.zeros((15, 15))
    B = rng.normal(size=(5, 5))
    cov[np.ix_(mask, mask)] = B @ B.T * 0.01 + np.eye(5) * 0.01
    result = ekf.correct(validated(Measurement("test", 0.0, z, cov, mask)))
    assert result.accepted
    kf = KalmanFilter(dim_x=15, dim_z=5)
    kf.x = x.copy()
    kf.P = P.copy()
    kf.H = np.eye(15)[mask]
    kf.R = cov[np.ix_(mask, mask)]
    kf.update(z[mask])  # filterpy: Joseph form too
    np.testing.assert_allclose(ekf.state, kf.x, atol=1e-10)
    np.testing.assert_allclose(ekf.covariance, kf.P, atol=1e-10)
    assert result.squared_mahalanobis == pytest.approx(float(kf.y @ kf.SI @ kf.y), rel=1e-9)
