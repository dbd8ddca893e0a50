"""Drive figures from arrays, against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from mario_tools.drive_metrics import DriveRecord, summarise, tracking
from mario_tools.metrics import Trajectory


def _straight(t: np.ndarray, v: float, y_offset: float = 0.0) -> Trajectory:
    xyz = np.column_stack([v * t, np.full_like(t, y_offset), np.zeros_like(t)])
    return Trajectory.from_positions(t, xyz)


def test_a_constant_offset_estimate_has_that_drift_and_percentage():
    t = np.linspace(0.0, 10.0, 101)
    gt = _straight(t, 1.0)
    est = _straight(t, 1.0, y_offset=0.2)  # 0.2 m off everywhere over 10 m
    twist = np.column_stack([t, np.ones_like(t), np.zeros_like(t), np.zeros_like(t)])
    rec = DriveRecord(gt, twist, twist.copy(), {"/wheel/odom": est}, 0.0, 10.0)
    out = summarise(rec, wall_s=2.0)
    assert out["distance_m"] == pytest.approx(10.0)
    assert out["duration_s"] == pytest.approx(10.0)
    assert out["sim_rtf"] == pytest.approx(5.0)
    wo = out["wheel_odom"]
    assert wo["rmse_2d_m"] == pytest.approx(0.2)
    assert wo["err_2d_pct"] == pytest.approx(2.0)
    assert wo["max_m"] == pytest.approx(0.2)


def test_tracking_is_mean_abs_error_over_mean_abs_command_per_axis():
    t = np.linspace(0.0, 4.0, 41)
    cmd = np.column_stack([t, np.full_like(t, 0.5), np.zeros_like(t), np.full_like(t, 0.2)])
    measured = np.column_stack([t, np.full_like(t, 0.48), np.zeros_like(t),
                                np.full_like(t, 0.23)])
    gt = _straight(t, 0.5)
    rec = DriveRecord(gt, measured, cmd, {}, 0.0, 4.0)
    tr = tracking(rec)
    assert tr["vx_pct"] == pytest.approx(4.0)     # 0.02 / 0.5
    assert tr["wz_pct"] == pytest.approx(15.0)    # 0.03 / 0.2
    assert tr["vy_pct"] is None                   # v_y never commanded: undefined, not 0 or inf


def test_figures_use_only_the_driven_window():
    t = np.linspace(0.0, 20.0, 201)
    xyz = np.column_stack([np.clip(t - 5.0, 0, 10), np.zeros_like(t), np.zeros_like(t)])
    gt = Trajectory.from_positions(t, xyz)
    twist = np.column_stack([t, np.zeros((t.size, 3))])
    rec = DriveRecord(gt, twist, twist.copy(), {}, 5.0, 15.0)
    out = summarise(rec, wall_s=1.0)
    assert out["distance_m"] == pytest.approx(10.0)
    assert out["duration_s"] == pytest.approx(10.0)


def _yaw_trajectory(t: np.ndarray, yaw: np.ndarray) -> Trajectory:
    quat = np.c_[np.zeros((t.size, 2)), np.sin(yaw / 2.0), np.cos(yaw / 2.0)]
    return Trajectory(t, np.zeros((t.size, 3)), quat)


@pytest.mark.parametrize("bias_rad_s", [0.0, 0.002])
def test_heading_growth_matches_a_random_walk_as_stated_and_shows_a_bias(bias_rad_s):
    """An estimate whose heading is the truth plus a random walk of independent 10 Hz
    rate errors (σ 4 mrad/s, as stated): its error grows as stated, √(n)·σ·dt, at every
    horizon. With a 2 mrad/s bias on top, the 100 s growth is the bias's 0.2 rad, not the
    walk's 13 mrad: the ratio grows with the horizon."""
    from mario_tools.drive_metrics import heading_growth
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 6000.0, 0.1)  # 60 windows of the longest horizon: its RMS to ~10 %
    truth = 0.3 * np.sin(t / 40.0)
    sigma = 0.004
    walk = np.cumsum(rng.normal(0.0, sigma, t.size) * 0.1) + bias_rad_s * t
    rows = heading_growth(_yaw_trajectory(t, truth), _yaw_trajectory(t, truth + walk),
                          np.full(t.size, sigma ** 2))
    assert [r["horizon_s"] for r in rows] == [10.0, 30.0, 100.0]
    for r in rows:
        assert r["stated_rad"] == pytest.approx(sigma * 0.1 * np.sqrt(r["horizon_s"] / 0.1),
                                                rel=0.01)
        expected = np.hypot(r["stated_rad"], bias_rad_s * r["horizon_s"])
        assert r["actual_rad"] == pytest.approx(expected, rel=0.25)


def test_heading_growth_leaves_out_a_horizon_longer_than_the_drive():
    from mario_tools.drive_metrics import heading_growth
    t = np.arange(0.0, 50.0, 0.1)
    gt = _yaw_trajectory(t, np.zeros(t.size))
    rows = heading_growth(gt, gt, np.full(t.size, 1e-6))
    assert [r["horizon_s"] for r in rows] == [10.0, 30.0]
    assert all(r["actual_rad"] == 0.0 for r in rows)
