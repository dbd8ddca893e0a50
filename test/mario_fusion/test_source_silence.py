"""A source that falls silent: one warning when it goes, one when it returns, no runaway state."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mario_fusion.config import load_params_file, parse_params
from mario_fusion.fusion import FusionCore
from mario_fusion.geometry import quaternion_from_rpy
from mario_fusion.measurements import ImuMeasurement, OdometryMeasurement
from mario_fusion.offline import run_filter

CONFIG_DIR = Path(__file__).resolve().parents[2] / "mario_fusion" / "config"
_VO_DIES_S, _VO_BACK_S = 20.0, 60.0


def _records(rng: np.random.Generator) -> list:
    """0.4 m/s on flat ground; VO (10 Hz) climbs 1 cm/s in z (its usual drift) and is
    silent from 20 s to 60 s (killed, then respawned); WO 50 Hz; IMU 50 Hz, level."""
    out = []
    dt = 0.02
    x = 0.0
    for k in range(int(80.0 / dt)):
        t = k * dt
        x += 0.4 * dt
        out.append(OdometryMeasurement(
            "odom1", t, "odom", "base_link", np.array([x, 0.0, 0.0]),
            quaternion_from_rpy(0, 0, 0), np.eye(6) * 1e-3))
        out.append(ImuMeasurement(
            "imu0", t + 0.001, "imu_link",
            orientation_xyzw=quaternion_from_rpy(rng.normal(0, 0.002), rng.normal(0, 0.002), 0),
            orientation_covariance=np.eye(3) * 1e-4,
            linear_acceleration_mps2=np.array([0.0, 0.0, 9.80665])))
        if k % 5 == 0 and not (_VO_DIES_S <= t < _VO_BACK_S):
            out.append(OdometryMeasurement(
                "odom0", t + 0.002, "odom", "base_link",
                np.array([x, 0.0, 0.01 * t]) + rng.normal(0, 0.003, 3),
                quaternion_from_rpy(0, 0, 0), np.eye(6) * 1e-4))
    return out


def test_vo_silence_warns_once_each_way_and_z_is_held() -> None:
    params = load_params_file(CONFIG_DIR / "svo_wo_imu.yaml")
    config = parse_params(params)
    core = FusionCore(config)
    times, states, _ = run_filter(config, _records(np.random.default_rng(4)), core)
    # One warning when VO goes silent (after its 1 s timeout), one when it returns.
    kinds = [(kind, name) for kind, name, _ in core.events]
    assert kinds == [("silent", "odom0"), ("back", "odom0")]
    silent_s = core.events[0][2]
    assert 1.0 < silent_s < 1.2
    # While VO is silent nothing measures z or vz: vz is held at 0, so z stays where VO left
    # it instead of running on the last rate (0.76 m without the hold). It moves only with
    # the body velocity turned by the estimated pitch: over the 15 m driven meanwhile, the
    # IMU's 2 mrad pitch noise per sample bounds that at 15 m x 2 mrad = 3 cm.
    during = (times > _VO_DIES_S + 1.5) & (times < _VO_BACK_S)
    z = states[during, 2]
    driven_m = 0.4 * (times[during][-1] - times[during][0])
    assert abs(z[-1] - z[0]) < driven_m * 0.002, (z[0], z[-1])
    assert np.all(states[during, 8] == 0.0)  # vz held
    assert core.stats.held == []  # released when VO came back
    # x is still tracked by the wheels meanwhile.
    x_true = 0.4 * times[during]
    assert np.abs(states[during, 0] - x_true).max() < 0.05
    assert math.isfinite(states[-1, 2])
