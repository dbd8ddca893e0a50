"""Sliding-window refinement (mario_vo.window): tracks live across frames, a local bundle
adjustment lowers the pose error of frame-to-frame VO with known motion, tracks that stop or
fail a check are never reused, and a bad frame does not move the poses before it."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from mario_vo.camera import StereoCamera
from mario_vo.geometry import invert_transform, make_transform, rotation_angle_rad, so3_exp
from mario_vo.odometry import StereoOdometry
from mario_vo.params import VoParams
from mario_vo.synthetic import render_sequence
from mario_vo.window import SlidingWindow

CAM = StereoCamera.zed_vga()


def _project(W: np.ndarray, X: np.ndarray) -> np.ndarray:
    P = X @ W[:3, :3].T + W[:3, 3]
    f, cu, cv, b = CAM.f_px, CAM.cu_px, CAM.cv_px, CAM.baseline_m
    return np.column_stack([f * P[:, 0] / P[:, 2] + cu, f * P[:, 1] / P[:, 2] + cv,
                            f * (P[:, 0] - b) / P[:, 2] + cu, f * P[:, 1] / P[:, 2] + cv])


def _world_to_cam(k: int) -> np.ndarray:
    """Camera k of a constant motion: 0.2 m forward and 0.01 rad yaw per frame."""
    C = np.eye(4)
    step = make_transform(so3_exp(np.array([0.0, 0.01, 0.0])), np.array([0.0, 0.0, 0.2]))
    for _ in range(k):
        C = C @ step
    return invert_transform(C)


def test_window_lowers_the_pose_error_of_noisy_frame_to_frame_increments() -> None:
    """Exact tracks with 0.3 px pixel noise, increments with their own errors (what one
    frame's RANSAC would give): the window's newest pose is closer to the truth than the
    chained increments, frame after frame."""
    rng = np.random.default_rng(4)
    X = np.column_stack([rng.uniform(-4, 4, 300), rng.uniform(-1.5, 1.5, 300),
                         rng.uniform(4, 25, 300)])
    win = SlidingWindow(CAM, size=5)
    win.reset(0, _world_to_cam(0))
    chained = _world_to_cam(0)
    errs_f2f, errs_win = [], []
    prev_obs = _project(_world_to_cam(0), X) + rng.normal(0, 0.3, (300, 4))
    idx = np.arange(300, dtype=np.int64)
    for k in range(1, 12):
        W_true = _world_to_cam(k)
        T_true = W_true @ invert_transform(_world_to_cam(k - 1))
        noise = make_transform(so3_exp(rng.normal(0, 1e-3, 3)), rng.normal(0, 5e-3, 3))
        T_est = noise @ T_true
        obs = _project(W_true, X) + rng.normal(0, 0.3, (300, 4))
        win.add_frame(k, T_est, idx, idx, prev_obs[:, :2], prev_obs[:, 2:], obs)
        W_win = win.refine_window().W_cur
        chained = T_est @ chained
        prev_obs = obs
        errs_f2f.append(np.linalg.norm((invert_transform(chained) - invert_transform(W_true))
                                       [:3, 3]))
        errs_win.append(np.linalg.norm((invert_transform(W_win) - invert_transform(W_true))
                                       [:3, 3]))
    # chained: random walk of 5 mm steps, ~15 mm after 11; window: ~1-3 mm
    assert np.mean(errs_win) < 0.5 * np.mean(errs_f2f)
    assert errs_win[-1] < 0.5 * errs_f2f[-1]
    # tracks live across the whole window
    assert max(len(t) for t in win.tracks.values()) == 5


def test_a_track_that_stops_is_never_extended_again() -> None:
    """A feature not matched in one frame (it left the image or failed a check) closes its
    track; the same feature index matched again later starts a new track."""
    win = SlidingWindow(CAM, size=6)
    win.reset(0, np.eye(4))
    uv = np.array([[100.0, 100.0], [200.0, 150.0]])
    obs = np.column_stack([uv, uv[:, 0] - 10.0, uv[:, 1]])
    both = np.array([0, 1], np.int64)
    win.add_frame(1, np.eye(4), both, both, uv, obs[:, 2:], obs)
    first_ids = dict(win.live)
    assert set(first_ids) == {0, 1}
    # frame 2: feature 1 is not matched (gone); feature 0 continues
    win.add_frame(2, np.eye(4), both[:1], both[:1], uv[:1], obs[:1, 2:], obs[:1])
    assert win.live == {0: first_ids[0]}
    assert len(win.tracks[first_ids[0]]) == 3
    closed = win.tracks[first_ids[1]]
    assert len(closed) == 2
    # frame 3: feature index 1 is matched again: a new track, the closed one stays closed
    win.add_frame(3, np.eye(4), both, both, uv, obs[:, 2:], obs)
    assert win.live[0] == first_ids[0]
    assert win.live[1] != first_ids[1]
    assert len(win.tracks[first_ids[1]]) == 2
    assert len(win.tracks[win.live[1]]) == 2


def test_a_track_that_fails_the_residual_check_is_dropped() -> None:
    """One track whose observations jump 8 px in the newest frame (a mismatch): after the
    adjustment it is removed from the window and from the live tracks."""
    rng = np.random.default_rng(1)
    X = np.column_stack([rng.uniform(-3, 3, 60), rng.uniform(-1, 1, 60), rng.uniform(5, 15, 60)])
    win = SlidingWindow(CAM, size=4)
    win.reset(0, _world_to_cam(0))
    idx = np.arange(60, dtype=np.int64)
    prev = _project(_world_to_cam(0), X)
    for k in range(1, 4):
        W = _world_to_cam(k)
        obs = _project(W, X)
        if k == 3:
            obs[7] += [8.0, 0.0, 8.0, 0.0]
        win.add_frame(k, W @ invert_transform(_world_to_cam(k - 1)), idx, idx, prev[:, :2],
                      prev[:, 2:], obs)
        res = win.refine_window()
        prev = obs
    assert res.dropped == 1
    assert 7 not in win.live and len(win.live) == 59
    # the good tracks keep the pose exact
    assert np.abs(invert_transform(res.W_cur) - invert_transform(_world_to_cam(3))).max() < 1e-3


@pytest.fixture(scope="module")
def corridor() -> list:
    return render_sequence(CAM, 9, step_m=(0.0, 0.0, 0.15), rotvec_rad=(0.0, 0.01, 0.0), seed=3)


def _errors(results: list, seq: list) -> np.ndarray:
    g0 = invert_transform(seq[0][2])
    out = []
    for res, (_, _, pose) in zip(results, seq, strict=True):
        E = invert_transform(g0 @ pose) @ res.pose
        out.append((np.linalg.norm(E[:3, 3]), rotation_angle_rad(E[:3, :3])))
    return np.array(out)


@pytest.mark.slow
def test_windowed_vo_beats_frame_to_frame_on_the_corridor(corridor: list) -> None:
    """Rendered corridor, 0.15 m + 0.57 deg per frame: with the window the rotation error over
    the 8 frames is smaller (measured means 45 mdeg frame-to-frame, 29 mdeg windowed; after 13
    frames 241 vs 29 mdeg) and the position no worse (2.2 vs 1.9 mm)."""
    runs = {}
    for size in (0, 5):
        vo = StereoOdometry(CAM, VoParams(window_size=size))
        runs[size] = _errors([vo.process(lft, rgt) for lft, rgt, _ in corridor], corridor)
    assert np.mean(runs[5][:, 1]) < 0.8 * np.mean(runs[0][:, 1])
    assert np.mean(runs[5][:, 0]) < 1.1 * np.mean(runs[0][:, 0])


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["black", "blurred"])
def test_a_bad_frame_does_not_move_the_poses_before_it(corridor: list, kind: str) -> None:
    """Frame 5 black (fails: the window restarts) or blurred by 10 px (fails or solves weakly):
    the window's poses of the frames before it do not move, and VO resumes."""
    vo = StereoOdometry(CAM, VoParams(window_size=5))
    for lft, rgt, _ in corridor[:5]:
        assert not vo.process(lft, rgt).failed or vo._fid == 0
    before = {f: W.copy() for f, W in vo._window.poses.items()}
    pose_before = vo.pose.copy()
    lft, rgt, _ = corridor[5]
    if kind == "black":
        bad = (np.zeros_like(lft), np.zeros_like(rgt))
    else:
        bad = (cv2.GaussianBlur(lft, (0, 0), 10.0), cv2.GaussianBlur(rgt, (0, 0), 10.0))
    res = vo.process(*bad)
    for f, W in vo._window.poses.items():
        if f in before:
            assert np.abs(W - before[f]).max() < 1e-9
    if res.failed:
        np.testing.assert_array_equal(res.pose, pose_before)
    results = [vo.process(lft, rgt) for lft, rgt, _ in corridor[6:]]
    assert not results[-1].failed
    # after the restart the pose keeps following the increments (no jump from the bad frame)
    err = _errors([res, *results], corridor[5:])
    assert np.all(np.diff(err[1:, 0]) < 0.2)
