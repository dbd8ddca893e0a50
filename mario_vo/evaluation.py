"""Small trajectory metrics for VO: KITTI segment errors and ATE (with / without SE(3) alignment).

Trajectories are (N, 4, 4) poses of the same frames in a common start frame (KITTI poses.txt:
left camera in the first camera frame).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mario_vo.errors import EvaluationError
from mario_vo.geometry import invert_transform, rotation_angle_rad, so3_exp

Array = NDArray[np.float64]

#: KITTI odometry benchmark segment lengths, m.
KITTI_LENGTHS_M: tuple[float, ...] = (100, 200, 300, 400, 500, 600, 700, 800)
#: Lengths for sequences shorter than the benchmark's (the longest that fit are used).
SHORT_LENGTHS_M: tuple[float, ...] = (5, 10, 20, 30, 40, 50)


def _check(est: Array, gt: Array) -> None:
    if est.shape != gt.shape or est.ndim != 3 or est.shape[1:] != (4, 4):
        msg = f"trajectories must both be (N, 4, 4), got {est.shape} and {gt.shape}"
        raise EvaluationError(msg)
    if len(est) < 2:
        msg = f"need at least 2 poses, got {len(est)}"
        raise EvaluationError(msg)
    if not (np.all(np.isfinite(est)) and np.all(np.isfinite(gt))):
        msg = "trajectories contain NaN or Inf"
        raise EvaluationError(msg)


def path_distances(poses: Array) -> Array:
    """(N,) cumulative path length along the positions, m (KITTI devkit trajectoryDistances)."""
    steps = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


def lengths_for(total_m: float) -> tuple[float, ...]:
    """KITTI's 100-800 m lengths when the path allows them, else the short lengths that fit,
    else (for paths under 5 m) a quarter and a half of the path, rounded to 0.1 m."""
    kitti = tuple(L for L in KITTI_LENGTHS_M if total_m > L)
    if kitti:
        return kitti
    short = tuple(L for L in SHORT_LENGTHS_M if total_m > L)
    if short:
        return short
    return tuple(sorted({round(total_m / 4, 1), round(total_m / 2, 1)} - {0.0}))


@dataclass(frozen=True)
class SegmentErrors:
    """KITTI metric: mean translational error, %, and rotational error, deg/m, over all
    segments; per-length means; the number of segments."""

    t_err_pct: float
    r_err_deg_per_m: float
    per_length: dict[float, tuple[float, float]]
    segments: int


def kitti_segment_errors(est: Array, gt: Array, lengths_m: Sequence[float] = KITTI_LENGTHS_M,
                         step: int = 10) -> SegmentErrors:
    """KITTI devkit calcSequenceErrors: for start frames every ``step`` frames and each length L,
    the first frame whose ground-truth path is L further; error E = (est_i^-1 est_j)^-1
    (gt_i^-1 gt_j); t_err = |t(E)| / L, r_err = angle(E) / L; averaged over all segments."""
    est = np.asarray(est, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    _check(est, gt)
    if step < 1:
        msg = f"step must be >= 1 frame, got {step}"
        raise EvaluationError(msg)
    dist = path_distances(gt)
    t_all: list[float] = []
    r_all: list[float] = []
    per: dict[float, tuple[list[float], list[float]]] = {float(L): ([], []) for L in lengths_m}
    for first in range(0, len(gt), step):
        for L in lengths_m:
            ahead = np.nonzero(dist > dist[first] + L)[0]
            if len(ahead) == 0:
                continue
            last = int(ahead[0])
            d_gt = invert_transform(gt[first]) @ gt[last]
            d_est = invert_transform(est[first]) @ est[last]
            err = invert_transform(d_est) @ d_gt
            t_e = float(np.linalg.norm(err[:3, 3])) / L
            r_e = rotation_angle_rad(err[:3, :3]) / L
            t_all.append(t_e)
            r_all.append(r_e)
            per[float(L)][0].append(t_e)
            per[float(L)][1].append(r_e)
    if not t_all:
        msg = f"no segment of lengths {list(lengths_m)} m fits a {dist[-1]:.1f} m path"
        raise EvaluationError(msg)
    per_length = {L: (100.0 * float(np.mean(t)), float(np.degrees(np.mean(r))))
                  for L, (t, r) in per.items() if t}
    return SegmentErrors(100.0 * float(np.mean(t_all)), float(np.degrees(np.mean(r_all))),
                         per_length, len(t_all))


def umeyama_alignment(src: Array, dst: Array, with_scale: bool = False
                      ) -> tuple[Array, Array, float]:
    """Umeyama (1991): R, t (and s) minimising sum |dst - (s R src + t)|^2 for (N, 3) points."""
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 3 or len(src) < 3:
        msg = f"alignment needs two (N>=3, 3) point sets, got {src.shape} and {dst.shape}"
        raise EvaluationError(msg)
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    xs, xd = src - mu_s, dst - mu_d
    cov = xd.T @ xs / len(src)
    U, D, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1.0
    R = U @ S @ Vt
    var_s = float(np.mean(np.sum(xs**2, axis=1)))
    s = float(np.trace(np.diag(D) @ S) / var_s) if with_scale and var_s > 0 else 1.0
    t = mu_d - s * R @ mu_s
    return R, t, s


@dataclass(frozen=True)
class AteResult:
    """Absolute trajectory error: position RMSE, m, raw and after SE(3) (Umeyama) alignment;
    the path length, m, and the final position error, m (raw)."""

    rmse_m: float
    rmse_aligned_m: float
    path_length_m: float
    final_error_m: float


def absolute_trajectory_error(est: Array, gt: Array) -> AteResult:
    """ATE of (N, 4, 4) estimated against ground-truth poses (positions only)."""
    est = np.asarray(est, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    _check(est, gt)
    pe, pg = est[:, :3, 3], gt[:, :3, 3]
    raw = float(np.sqrt(np.mean(np.sum((pe - pg) ** 2, axis=1))))
    if len(pe) >= 3:
        R, t, _ = umeyama_alignment(pe, pg)
        aligned = pe @ R.T + t
        al = float(np.sqrt(np.mean(np.sum((aligned - pg) ** 2, axis=1))))
    else:
        al = raw
    return AteResult(raw, al, float(path_distances(gt)[-1]), float(np.linalg.norm(pe[-1] - pg[-1])))


@dataclass(frozen=True)
class FrameOffset:
    """A constant offset between VO's and the ground truth's frame, read off the per-frame
    translations: the rotation about the optical x (pitch) and y (yaw) axes, mrad, and the
    scale that best map VO's steps onto the ground truth's, and the KITTI t_err, %, that is
    left once both are removed (:func:`frame_offset`)."""

    pitch_mrad: float
    yaw_mrad: float
    scale: float
    t_err_pct_without: float


def frame_offset(est: Array, gt: Array, lengths_m: Sequence[float], step: int = 1
                 ) -> FrameOffset:
    """Fit t_gt,k ≈ s R(a, b) t_vo,k over all frames (R a small rotation about the optical
    x and y axes; linearised, so least squares in s, a, b), then score est with R and s
    removed (poses R P R^T, translations × s) by :func:`kitti_segment_errors`.

    A diagnostic, never applied to VO: an offset that is constant along a sequence is what a
    misaligned camera-to-ground-truth calibration or a biased baseline would leave, and a
    t_err that falls far once it is removed says how much of the figure that is. Rotation
    about the optical axis (z) is left out: forward steps do not observe it. Raises
    EvaluationError when VO's steps cannot determine the fit (every frame failed).
    """
    est = np.asarray(est, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    _check(est, gt)
    t_vo = np.array([(invert_transform(est[k - 1]) @ est[k])[:3, 3] for k in range(1, len(est))])
    t_gt = np.array([(invert_transform(gt[k - 1]) @ gt[k])[:3, 3] for k in range(1, len(gt))])
    # s R t ≈ s t + w × t with w = (a, b, 0): columns for s, a, b (the w terms to first order)
    tx, ty, tz = t_vo.T
    zero = np.zeros_like(tx)
    A = np.stack([np.stack([tx, ty, tz], 1),
                  np.stack([zero, -tz, ty], 1),
                  np.stack([tz, zero, -tx], 1)], axis=2).reshape(-1, 3)
    (s, a, b), _, rank, _ = np.linalg.lstsq(A, t_gt.reshape(-1), rcond=None)
    if rank < 3 or not s > 0.0:
        msg = "VO's steps do not determine a frame offset (no forward motion estimated)"
        raise EvaluationError(msg)
    R = np.eye(4)
    R[:3, :3] = so3_exp(np.array([a, b, 0.0]) / s)
    fixed = np.einsum("ij,njk,lk->nil", R, est, R)
    fixed[:, :3, 3] *= s
    seg = kitti_segment_errors(fixed, gt, lengths_m, step)
    return FrameOffset(1e3 * float(a / s), 1e3 * float(b / s), float(s), seg.t_err_pct)


@dataclass(frozen=True)
class StraightHeadingDrift:
    """The heading VO gains where the ground truth goes straight (:func:`straight_heading_drift`):
    mrad per metre of straight path (+: to the left, about the camera's up axis), the
    straight path's length, m, and the heading error gained in the turns, mrad."""

    mrad_per_m: float
    straight_m: float
    turns_mrad: float


def straight_heading_drift(est: Array, gt: Array, max_turn_rad: float = 0.005
                           ) -> StraightHeadingDrift:
    """Split each frame's heading error (the step's rotation about the camera's up axis, −y
    in KITTI's camera frame, VO's minus the ground truth's) by whether the ground truth
    turned less than ``max_turn_rad`` in that step; on the straights, per metre.

    A diagnostic: a drift that piles up on the straights in one direction (the twin's
    orchard alleys, docs/vo.md, *libviso2's residual weights*) is a bias of the scene or
    of the weights, where turn errors come from the turns' own matching. Raises
    EvaluationError when no step is straight."""
    est = np.asarray(est, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    _check(est, gt)

    def heading_steps(poses: Array) -> tuple[Array, Array]:
        steps = np.einsum("nij,njk->nik", np.linalg.inv(poses[:-1]), poses[1:])
        return -np.arctan2(steps[:, 0, 2], steps[:, 2, 2]), np.linalg.norm(steps[:, :3, 3], axis=1)

    turn_gt, length_gt = heading_steps(gt)
    turn_vo, _ = heading_steps(est)
    error = np.angle(np.exp(1j * (turn_vo - turn_gt)))
    straight = np.abs(turn_gt) < max_turn_rad
    straight_m = float(length_gt[straight].sum())
    if not straight.any() or straight_m <= 0.0:
        msg = f"no step of the ground truth turns less than {max_turn_rad} rad: no straights"
        raise EvaluationError(msg)
    return StraightHeadingDrift(1e3 * float(error[straight].sum()) / straight_m, straight_m,
                                1e3 * float(error[~straight].sum()))
