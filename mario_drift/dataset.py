"""Training samples from a recorded drive: VO quality in, drift ratio out (thesis 7.3.1), pure.

A drive gives, per VO frame k (stamp t_k): the VO position C_k (base_link in odom, m),
its quality (inlier %, reprojection error px, …) and the ground truth interpolated at t_k.
Targets:

- ``thesis``: E_k = ‖GPS_k‖ / ‖C_k‖ (eq 7.6), positions relative to the drive's first
  aligned frame; one ratio of the XY norms and one of |Z| (the thesis trains one model
  each). Frames with ‖C_k‖ below a floor are dropped (the ratio of two small norms is noise).
- ``increment``: r_k = ‖ΔGPS_k‖ / ‖ΔC_k‖ between consecutive good frames, the alternative
  definition (DESIGN.md §6); increments shorter than a floor or spanning a failed frame
  are dropped.

Inputs are normalised to [0, 1] with ranges stored beside the model (:class:`InputRanges`).
Split by drive, never by shuffled frames of one drive (:func:`split_by_drive`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mario_drift.errors import DatasetError

#: The thesis's two inputs (7.3.1.1, 7.3.1.2), names as /vo/quality carries them.
THESIS_INPUTS: tuple[str, ...] = ("inlier_pct", "reprojection_error_px")
TARGETS = ("thesis", "increment")
#: Frames nearer the start than this (VO norm) give no eq 7.6 sample, m.
MIN_NORM_XY_M = 1.0
#: |C_z| below this gives no Z sample, m.
MIN_NORM_Z_M = 0.05
#: VO increments shorter than this give no per-increment sample, m.
MIN_STEP_M = 0.01
#: Targets are clipped to this band (the thesis expects E in [0, 1]; ours may exceed 1).
DEFAULT_TARGET_CLIP: tuple[float, float] = (0.0, 2.0)
#: A quality message belongs to a pose when their stamps differ by less than this, s.
STAMP_TOLERANCE_S = 1e-6


@dataclass(frozen=True)
class DriveFrames:
    """One drive's VO frames aligned with their quality and the ground truth.

    ``t_s`` (N,) image stamps, s; ``vo_xyz``, ``gt_xyz`` (N, 3) positions, m;
    ``features`` (N, F) quality values in ``names`` order; ``after_gap`` (N,) True where
    a failed frame (or a frame with no pose) lies between frame k-1 and k.
    """

    name: str
    t_s: NDArray[np.float64]
    vo_xyz: NDArray[np.float64]
    gt_xyz: NDArray[np.float64]
    features: NDArray[np.float64]
    names: tuple[str, ...]
    after_gap: NDArray[np.bool_]

    def __len__(self) -> int:
        return int(self.t_s.shape[0])


def align_drive(name: str, vo_t_s: NDArray[np.float64], vo_xyz: NDArray[np.float64],
                q_t_s: NDArray[np.float64], q_values: dict[str, NDArray[np.float64]],
                q_failed: NDArray[np.bool_], gt_t_s: NDArray[np.float64],
                gt_xyz: NDArray[np.float64], names: Sequence[str] = THESIS_INPUTS
                ) -> DriveFrames:
    """Pair each VO pose with the quality of the same stamp and the ground truth there.

    Poses without a quality message, of failed frames, or outside the ground truth's time
    span are dropped; a dropped or failed frame sets ``after_gap`` on the next kept one.
    """
    vo_t = np.asarray(vo_t_s, dtype=np.float64)
    q_t = np.asarray(q_t_s, dtype=np.float64)
    gt_t = np.asarray(gt_t_s, dtype=np.float64)
    missing = [n for n in names if n not in q_values]
    if missing:
        msg = f"{name}: quality lacks {missing} (has {sorted(q_values)})"
        raise DatasetError(msg)
    if len(vo_t) < 2 or len(q_t) < 2 or len(gt_t) < 2:
        msg = (f"{name}: too few messages to align ({len(vo_t)} VO poses, {len(q_t)} quality, "
               f"{len(gt_t)} ground truth)")
        raise DatasetError(msg)
    order = np.argsort(q_t, kind="stable")
    q_t = q_t[order]
    failed = np.asarray(q_failed, dtype=bool)[order]
    feats = np.column_stack([np.asarray(q_values[n], dtype=np.float64)[order] for n in names])
    vo_order = np.argsort(vo_t, kind="stable")
    vo_t, vo_p = vo_t[vo_order], np.asarray(vo_xyz, dtype=np.float64)[vo_order]
    j = np.clip(np.searchsorted(q_t, vo_t), 0, len(q_t) - 1)
    j_prev = np.clip(j - 1, 0, len(q_t) - 1)
    pick = np.where(np.abs(q_t[j_prev] - vo_t) < np.abs(q_t[j] - vo_t), j_prev, j)
    matched = np.abs(q_t[pick] - vo_t) < STAMP_TOLERANCE_S
    keep = matched & ~failed[pick] & (vo_t >= gt_t[0]) & (vo_t <= gt_t[-1])
    keep &= np.all(np.isfinite(feats[pick]), axis=1) & np.all(np.isfinite(vo_p), axis=1)
    idx = np.flatnonzero(keep)
    if len(idx) < 2:
        msg = f"{name}: fewer than 2 VO poses pair with good quality frames and ground truth"
        raise DatasetError(msg)
    gt_p = np.column_stack([np.interp(vo_t[idx], gt_t, np.asarray(gt_xyz)[:, a])
                            for a in range(3)])
    # a gap: a dropped pose between kept ones, or a failed quality frame between their stamps
    gap = np.zeros(len(idx), dtype=bool)
    gap[1:] = np.diff(idx) > 1
    failed_t = q_t[failed]
    if failed_t.size:
        kt = vo_t[idx]
        n_failed_before = np.searchsorted(failed_t, kt, side="left")
        gap[1:] |= np.diff(n_failed_before) > 0
    return DriveFrames(name, vo_t[idx], vo_p[idx], gt_p, feats[pick[idx]], tuple(names), gap)


@dataclass(frozen=True)
class Samples:
    """Model samples: raw inputs ``x`` (N, F), targets ``y`` (N,), drive of each ``drive`` (N,)."""

    x: NDArray[np.float64]
    y: NDArray[np.float64]
    drive: NDArray[np.str_]

    def __len__(self) -> int:
        return int(self.y.shape[0])

    @staticmethod
    def concat(parts: Sequence[Samples]) -> Samples:
        """All parts in one."""
        if not parts:
            return Samples(np.zeros((0, 0)), np.zeros(0), np.zeros(0, dtype=str))
        return Samples(np.vstack([p.x for p in parts]), np.concatenate([p.y for p in parts]),
                       np.concatenate([p.drive for p in parts]))

    def select(self, drives: Sequence[str]) -> Samples:
        """The samples of these drives."""
        keep = np.isin(self.drive, list(drives))
        return Samples(self.x[keep], self.y[keep], self.drive[keep])


def thesis_targets(frames: DriveFrames, min_norm_xy_m: float = MIN_NORM_XY_M,
                   min_norm_z_m: float = MIN_NORM_Z_M,
                   clip: tuple[float, float] = DEFAULT_TARGET_CLIP) -> dict[str, Samples]:
    """Eq 7.6 samples {"xy": …, "z": …}: E = ‖GPS‖/‖C‖ on XY and on |Z| (from the first frame)."""
    g = frames.gt_xyz - frames.gt_xyz[0]
    c = frames.vo_xyz - frames.vo_xyz[0]
    out: dict[str, Samples] = {}
    for key, gn, cn, floor in (
            ("xy", np.linalg.norm(g[:, :2], axis=1), np.linalg.norm(c[:, :2], axis=1),
             min_norm_xy_m),
            ("z", np.abs(g[:, 2]), np.abs(c[:, 2]), min_norm_z_m)):
        ok = cn >= floor
        y = np.clip(gn[ok] / cn[ok], *clip)
        out[key] = Samples(frames.features[ok], y, np.full(int(ok.sum()), frames.name))
    return out


def increment_targets(frames: DriveFrames, min_step_m: float = MIN_STEP_M,
                      clip: tuple[float, float] = DEFAULT_TARGET_CLIP) -> dict[str, Samples]:
    """Per-increment samples {"scale": …}: r_k = ‖ΔGPS_k‖ / ‖ΔC_k‖ with frame k's quality."""
    dg = np.linalg.norm(np.diff(frames.gt_xyz, axis=0), axis=1)
    dc = np.linalg.norm(np.diff(frames.vo_xyz, axis=0), axis=1)
    ok = (dc >= min_step_m) & ~frames.after_gap[1:]
    y = np.clip(dg[ok] / dc[ok], *clip)
    x = frames.features[1:][ok]
    return {"scale": Samples(x, y, np.full(int(ok.sum()), frames.name))}


def targets(frames: DriveFrames, target: str, clip: tuple[float, float] = DEFAULT_TARGET_CLIP
            ) -> dict[str, Samples]:
    """The samples of one target definition (``thesis`` or ``increment``)."""
    if target == "thesis":
        return thesis_targets(frames, clip=clip)
    if target == "increment":
        return increment_targets(frames, clip=clip)
    msg = f"unknown target definition {target!r}; expected one of {TARGETS}"
    raise DatasetError(msg)


@dataclass(frozen=True)
class InputRanges:
    """Per-input [lo, hi] in raw units; inputs map to [0, 1] linearly and are clipped there."""

    lo: NDArray[np.float64]
    hi: NDArray[np.float64]

    def __post_init__(self) -> None:
        lo = np.asarray(self.lo, dtype=np.float64).reshape(-1)
        hi = np.asarray(self.hi, dtype=np.float64).reshape(-1)
        if lo.shape != hi.shape or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            msg = f"input ranges must be finite and of one length, got {lo} and {hi}"
            raise ValueError(msg)
        if np.any(hi <= lo):
            msg = f"input ranges must have hi > lo, got lo {lo.tolist()} hi {hi.tolist()}"
            raise ValueError(msg)
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @classmethod
    def of(cls, x: NDArray[np.float64]) -> InputRanges:
        """The min / max of training inputs (N, F); a constant input gets a unit-wide range."""
        if x.ndim != 2 or x.shape[0] == 0:
            msg = f"need (N, F) inputs with N >= 1 to take ranges, got shape {x.shape}"
            raise DatasetError(msg)
        lo, hi = np.min(x, axis=0), np.max(x, axis=0)
        flat = hi - lo < 1e-9
        return cls(np.where(flat, lo - 0.5, lo), np.where(flat, hi + 0.5, hi))

    def normalise(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """(inputs in [0, 1] (N, F), (N,) True where some input lay outside and was clipped)."""
        u = (np.asarray(x, dtype=np.float64) - self.lo) / (self.hi - self.lo)
        outside = np.any((u < 0.0) | (u > 1.0), axis=-1)
        return np.clip(u, 0.0, 1.0), outside


def split_by_drive(names: Sequence[str], val_fraction: float = 0.25) -> tuple[list[str],
                                                                                list[str]]:
    """(training drives, validation drives): whole drives, the last ``val_fraction`` of the
    sorted names held out (at least one when there are two or more drives)."""
    uniq = sorted(set(names))
    if len(uniq) < 2:
        return uniq, []
    n_val = min(len(uniq) - 1, max(1, round(val_fraction * len(uniq))))
    return uniq[:-n_val], uniq[-n_val:]
