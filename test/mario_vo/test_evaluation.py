"""KITTI segment errors and ATE against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mario_vo.errors import EvaluationError
from mario_vo.evaluation import (
    absolute_trajectory_error,
    frame_offset,
    kitti_segment_errors,
    lengths_for,
    path_distances,
    straight_heading_drift,
    umeyama_alignment,
)
from mario_vo.geometry import make_transform, so3_exp


def _line(n: int, step: float) -> np.ndarray:
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, 2, 3] = step * np.arange(n)
    return poses


def test_path_distances() -> None:
    np.testing.assert_allclose(path_distances(_line(4, 2.0)), [0, 2, 4, 6])


def test_scaled_straight_line_is_ten_percent() -> None:
    # 1 m steps; the estimate goes 1.1 m per step. The devkit takes the first frame with a path
    # strictly longer than L (6 m for L=5, 11 m for L=10) and divides by L: errors 0.6/5 = 12 %
    # on the 24 segments of 5 m and 1.1/10 = 11 % on the 19 of 10 m
    gt, est = _line(30, 1.0), _line(30, 1.1)
    res = kitti_segment_errors(est, gt, lengths_m=(5, 10), step=1)
    assert res.t_err_pct == pytest.approx((24 * 12.0 + 19 * 11.0) / 43)
    assert res.per_length[5.0][0] == pytest.approx(12.0)
    assert res.r_err_deg_per_m == pytest.approx(0.0, abs=1e-9)
    assert res.segments == (30 - 6) + (30 - 11)


def test_constant_heading_error_gives_rotational_error() -> None:
    # estimate yawed 0.01 rad per 1 m step: a 10 m segment ends 0.1 rad off -> 0.01 rad/m
    gt = _line(25, 1.0)
    est = np.tile(np.eye(4), (25, 1, 1))
    for k in range(1, 25):
        est[k] = est[k - 1] @ make_transform(so3_exp(np.array([0.0, 0.01, 0.0])),
                                             np.array([0.0, 0.0, 1.0]))
    res = kitti_segment_errors(est, gt, lengths_m=(10,), step=1)
    # segment of 11 steps (first frame with > 10 m ahead): 0.11 rad / 10 m
    assert res.r_err_deg_per_m == pytest.approx(np.degrees(0.011), rel=1e-6)


def test_lengths_for_short_and_long_paths() -> None:
    assert lengths_for(60.0) == (5, 10, 20, 30, 40, 50)
    assert lengths_for(450.0) == (100, 200, 300, 400)
    assert lengths_for(3.3) == (0.8, 1.6)
    assert lengths_for(0.0) == ()


def test_no_fitting_segment_is_an_error() -> None:
    with pytest.raises(EvaluationError, match="no segment"):
        kitti_segment_errors(_line(5, 1.0), _line(5, 1.0), lengths_m=(100,))


def test_ate_of_an_offset_trajectory() -> None:
    gt = _line(10, 1.0)
    est = gt.copy()
    est[:, 0, 3] += 1.0                       # 1 m to the side everywhere
    ate = absolute_trajectory_error(est, gt)
    assert ate.rmse_m == pytest.approx(1.0)
    assert ate.rmse_aligned_m == pytest.approx(0.0, abs=1e-9)
    assert ate.path_length_m == pytest.approx(9.0)
    assert ate.final_error_m == pytest.approx(1.0)


def test_ate_rejects_mismatched_lengths() -> None:
    with pytest.raises(EvaluationError, match="both be"):
        absolute_trajectory_error(_line(5, 1.0), _line(6, 1.0))


@settings(max_examples=30)
@given(st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3),
       st.lists(st.floats(-10.0, 10.0), min_size=3, max_size=3))
def test_umeyama_recovers_a_rigid_motion(w: list[float], t: list[float]) -> None:
    rng = np.random.default_rng(0)
    src = rng.normal(size=(20, 3)) * 5
    R = so3_exp(np.array(w))
    dst = src @ R.T + np.array(t)
    R_est, t_est, s = umeyama_alignment(src, dst)
    np.testing.assert_allclose(R_est, R, atol=1e-8)
    np.testing.assert_allclose(t_est, t, atol=1e-8)
    assert s == 1.0


def _winding(n: int = 120) -> np.ndarray:
    """A 0.5 m-a-step drive that turns left and right and climbs a little (optical frame)."""
    poses = [np.eye(4)]
    for k in range(n - 1):
        turn = make_transform(so3_exp(np.array([0.002 * np.cos(k / 9), 0.03 * np.sin(k / 15),
                                                0.0])), np.array([0.02, -0.01, 0.5]))
        poses.append(poses[-1] @ turn)
    return np.array(poses)


def test_frame_offset_recovers_a_misaligned_and_scaled_camera() -> None:
    # VO run in a camera frame rotated 3 mrad in pitch and -2 mrad in yaw from the ground
    # truth's, with a baseline 1 % short (every step 1 % short): est = R^T gt R, t / 1.01
    gt = _winding()
    R = np.eye(4)
    R[:3, :3] = so3_exp(np.array([3e-3, -2e-3, 0.0]))
    est = np.einsum("ji,njk,kl->nil", R, gt, R)
    est[:, :3, 3] /= 1.01
    raw = kitti_segment_errors(est, gt, (5, 10, 20), 1).t_err_pct
    off = frame_offset(est, gt, (5, 10, 20), 1)
    assert raw > 0.5
    assert off.pitch_mrad == pytest.approx(3.0, abs=0.05)
    assert off.yaw_mrad == pytest.approx(-2.0, abs=0.05)
    assert off.scale == pytest.approx(1.01, abs=1e-4)
    assert off.t_err_pct_without < 0.02 * raw


def test_frame_offset_of_an_exact_estimate_is_none() -> None:
    gt = _winding()
    off = frame_offset(gt.copy(), gt, (5, 10), 1)
    assert (off.pitch_mrad, off.yaw_mrad) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert off.scale == pytest.approx(1.0, abs=1e-12)
    assert off.t_err_pct_without == pytest.approx(0.0, abs=1e-9)


def test_frame_offset_of_an_estimate_that_never_moved_is_refused() -> None:
    gt = _winding()
    with pytest.raises(EvaluationError, match="frame offset"):
        frame_offset(np.tile(np.eye(4), (len(gt), 1, 1)), gt, (5, 10), 1)


def _chain(turns_rad: list[float], step_m: float = 0.1) -> np.ndarray:
    """Camera poses (KITTI's frame: y down, z forward) stepping step_m forward, each step
    turning left by the given angle (about the up axis, −y)."""
    poses = [np.eye(4)]
    for turn in turns_rad:
        step = make_transform(so3_exp(np.array([0.0, -turn, 0.0])), np.array([0.0, 0.0, step_m]))
        poses.append(poses[-1] @ step)
    return np.array(poses)


def test_straight_heading_drift_splits_the_heading_error_into_straights_and_turns() -> None:
    """20 m straight, a 90° left turn over 20 steps, 20 m straight; VO gains 0.3 mrad/m to
    the left on the straights and 1 mrad in the turn: both come back, and the straights'
    length is the 40 m."""
    turns = [0.0] * 200 + [np.pi / 40] * 20 + [0.0] * 200
    gt = _chain(turns)
    est = _chain([t + (1e-3 / 20 if t else 0.3e-3 * 0.1) for t in turns])
    drift = straight_heading_drift(est, gt)
    assert drift.mrad_per_m == pytest.approx(0.3, abs=1e-6)
    assert drift.turns_mrad == pytest.approx(1.0, abs=1e-6)
    assert drift.straight_m == pytest.approx(40.0, abs=1e-6)
    right = straight_heading_drift(_chain([t - (0.3e-3 * 0.1 if not t else 0.0) for t in turns]),
                                   gt)
    assert right.mrad_per_m == pytest.approx(-0.3, abs=1e-6)   # to the right: negative
    with pytest.raises(EvaluationError, match="no straights"):
        straight_heading_drift(_chain([0.1] * 50), _chain([0.1] * 50))
