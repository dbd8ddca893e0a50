"""A VO sample that arrives late must not throw the fused heading off: on the robot VO
always is late (a pair's processing; from the Jetson, the link too), and a lockstep drive
hands some of its frames over after the AHRS sample of a later tick. docs/fusion.md, *A late
VO sample in a turn*; the heading filter's own test of it is in test_heading_bias.py."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from mario_fusion.config import load_params_file, parse_params
from mario_fusion.measurements import ImuMeasurement, OdometryMeasurement
from mario_fusion.offline import run_filter

ROOT = Path(__file__).resolve().parents[2]
RATE_HZ = 50.0


def _quat(yaw: float) -> np.ndarray:
    return np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])


def _drive(vo_delay_s: float, seed: int = 0) -> tuple[list[object], float]:
    """30 s: 5 s straight at 0.5 m/s, a spot turn of π/2 at 0.5 rad/s, again and again.
    The AHRS 10 mrad off with its 6 mrad of noise, the gyro 1 mrad/s biased, the wheels
    turning 1 % too far, VO exact at 10 Hz and arriving 0.5–1.5 × ``vo_delay_s`` after its
    stamp (a pair's processing time varies). Returns the records in arrival order and the
    true final heading (rad)."""
    rng = np.random.default_rng(seed)
    records: list[object] = []
    x = y = psi = 0.0
    for k in range(int(30 * RATE_HZ)):
        t = k / RATE_HZ
        turning = 5.0 <= t % 10.0 < 5.0 + math.pi
        w, v = (0.5, 0.0) if turning else (0.0, 0.5)
        if k:
            psi += w / RATE_HZ
            x += v * math.cos(psi) / RATE_HZ
            y += v * math.sin(psi) / RATE_HZ
        records.append(ImuMeasurement(
            "imu0", t, frame_id="base_link",
            orientation_xyzw=_quat(psi + 0.01 + rng.normal(0.0, 0.006)),
            orientation_covariance=np.eye(3) * 3.6e-5,
            angular_velocity_radps=np.array([0.0, 0.0, w + 0.001 + rng.normal(0.0, 0.004)]),
            angular_velocity_covariance=np.eye(3) * 1.6e-5,
            linear_acceleration_mps2=np.array([0.0, 0.0, 9.81]), received_s=t))
        records.append(OdometryMeasurement(
            "odom1", t, position_m=np.array([x, y, 0.0]), orientation_xyzw=_quat(1.01 * psi),
            linear_velocity_mps=np.array([v, 0.0, 0.0]),
            angular_velocity_radps=np.array([0.0, 0.0, 1.01 * w]),
            pose_covariance=np.eye(6) * 1e-4, twist_covariance=np.eye(6) * 2.5e-3,
            received_s=t + 1e-6))
        if k % 5 == 0:
            records.append(OdometryMeasurement(
                "odom0", t, position_m=np.array([x, y, 0.0]), orientation_xyzw=_quat(psi),
                linear_velocity_mps=np.array([v, 0.0, 0.0]),
                angular_velocity_radps=np.array([0.0, 0.0, w]),
                pose_covariance=np.eye(6) * 1e-5, twist_covariance=np.eye(6) * 3e-6,
                received_s=t + vo_delay_s * rng.uniform(0.5, 1.5) + 2e-6))
    records.sort(key=lambda r: r.received_s)
    return records, psi


def _final_heading_error(config_path: Path, vo_delay_s: float) -> float:
    config = parse_params(load_params_file(config_path))
    records, psi = _drive(vo_delay_s)
    _, states, _ = run_filter(config, records)
    return (states[-1, 5] - psi + math.pi) % (2 * math.pi) - math.pi


def _robots_file() -> str:
    spec = yaml.safe_load((ROOT / "deploy" / "robot_nuc.yaml").read_text())
    return Path(spec["nodes"]["fusion"]["params_file"]).stem


@pytest.mark.parametrize("name", sorted({_robots_file(), "svo_wo_imu", "svo_wo_imu_rl"}))
def test_the_camera_fusion_files_hold_the_heading_when_vo_arrives_late(name: str):
    """Three spot turns the wheels over-turn by 16 mrad each: within 30 mrad of the truth
    whether VO is on time or up to 150 ms late (the wheels alone would be 47 mrad off)."""
    config = ROOT / "mario_fusion" / "config" / f"{name}.yaml"
    for delay in (0.0, 0.005, 0.03, 0.1):
        assert abs(_final_heading_error(config, delay)) < 0.03, (name, delay)
