"""A VO sample that arrives late must not throw the fused heading off: on the robot VO
always is late (a pair's processing; from the Jetson, the link too), and a lockstep drive
hands some of its frames over after the AHRS sample of a later tick. docs/fusion.md, *A late
VO sample in a turn*; the heading filter's own test of it is in test_heading_bias.py."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from mario_fusion.config import load_params_file, parse_params
from mario_fusion.fusion import FusionCore
from mario_fusion.measurements import ImuMeasurement, OdometryMeasurement
from mario_fusion.offline import run_filter

ROOT = Path(__file__).resolve().parents[2]
RATE_HZ = 50.0


def _quat(yaw: float) -> np.ndarray:
    return np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])


def _drive(vo_delay_s: float, seed: int = 0) -> tuple[list[object], float]:
    """30 s: 5 s straight at 0.5 m/s, a spot turn of π/2 at 0.5 rad/s, again and again.
    The AHRS 10 mrad off with its 6 mrad of noise, the gyro 1 mrad/s biased, the wheels
    turning 1 % too far, VO exact at 10 Hz (its twist the mean rate since its previous frame,
    as the VO node publishes it: an instantaneous rate was 21 mrad short at each turn's end,
    which sampled between two frames) and arriving 0.5–1.5 × ``vo_delay_s`` after its
    stamp (a pair's processing time varies). Returns the records in arrival order and the
    true final heading (rad)."""
    rng = np.random.default_rng(seed)
    records: list[object] = []
    x = y = psi = 0.0
    vo_psi, vo_t = 0.0, 0.0  # VO's previous frame: its twist is the mean since then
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
            vo_rate = (psi - vo_psi) / (t - vo_t) if k else 0.0
            vo_psi, vo_t = psi, t
            records.append(OdometryMeasurement(
                "odom0", t, position_m=np.array([x, y, 0.0]), orientation_xyzw=_quat(psi),
                linear_velocity_mps=np.array([v, 0.0, 0.0]),
                angular_velocity_radps=np.array([0.0, 0.0, vo_rate]),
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


def test_a_late_vo_frame_reaches_the_heading_filter_in_stamp_order():
    """The fusion core takes a late frame back to where its stamp puts it in the heading
    filter's inputs and takes the later ones again (docs/fusion.md, *Late samples in stamp
    order*), so VO up to 150 ms late leaves the filter where VO on time does, to rounding.
    Taken at its arrival instead, a late frame moved the final heading from −11 to +15 mrad
    at 30 ms of delay, and the rate biases with it."""
    config = parse_params(load_params_file(ROOT / "mario_fusion" / "config" / "svo_wo_imu.yaml"))
    finals = []
    for delay in (0.0, 0.03, 0.1):
        records, _ = _drive(delay)
        core = FusionCore(config)
        run_filter(config, records, core=core)
        hb = core.heading
        assert hb is not None
        finals.append([hb.heading_rad, *(hb.rate_bias(s) for s in ("odom0", "odom1", "imu0"))])
        assert (core.stats.heading_refiltered > 0) == (delay > 0)
        assert core.stats.heading_too_old == 0
    np.testing.assert_allclose(finals[1:], [finals[0]] * 2, rtol=0.0, atol=1e-9)


def test_a_frame_older_than_the_heading_filters_log_is_dropped_and_counted():
    """VO 0.3 and 0.9 s late, within the second of inputs the core keeps, leaves the heading
    filter where VO on time does; 1.5 s late, beyond it, each frame is dropped and counted,
    and the heading holds on the wheels, the gyro and the AHRS. Taken at its arrival, VO
    0.3 s late put the heading 0.2 rad off, 1.5 s late 1.5 rad."""
    config = parse_params(load_params_file(ROOT / "mario_fusion" / "config" / "svo_wo_imu.yaml"))
    on_time, psi = _drive(0.0)
    for lag, expect_dropped in ((0.3, False), (0.9, False), (1.5, True)):
        records = sorted((replace(r, received_s=r.stamp_s + lag) if r.sensor == "odom0" else r
                          for r in on_time), key=lambda r: r.received_s)
        core = FusionCore(config)
        run_filter(config, records, core=core)
        assert core.heading is not None
        assert (core.stats.heading_too_old > 0) == expect_dropped, lag
        assert abs((core.heading.heading_rad - psi + math.pi) % (2 * math.pi) - math.pi) < 0.015
