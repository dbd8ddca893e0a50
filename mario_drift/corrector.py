"""Online drift correction: scale each VO frame's translation before it chains (thesis 7.3).

The VO pose chains C_k = C_{k-1} T_k (eq 7.2). The corrector keeps its own chain with
the same rotations and each frame's translation scaled by the model's drift ratio, so a
per-frame error never accumulates: in the odom frame

    p'_k = p'_{k-1} + S_k (p_k - p_{k-1}),   S_k = diag(E_xy, E_xy, E_z)   (thesis target)
                                             S_k = r_k I                   (increment target)

with the ratio estimated from frame k's quality. Orientation passes through unchanged.
A frame without usable quality is not scaled (S = I) and is flagged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mario_drift.model import DriftModel


@dataclass(frozen=True)
class CorrectedFrame:
    """One corrected frame: position (3,), m; the ratios applied; flags."""

    xyz: NDArray[np.float64]
    ratio_xy: float
    ratio_z: float
    clipped: bool
    uncorrected: bool


def scale_matrix(model: DriftModel, ratios: dict[str, float]) -> NDArray[np.float64]:
    """The (3,) diagonal S_k of the model's target definition."""
    if model.target == "thesis":
        return np.array([ratios["xy"], ratios["xy"], ratios["z"]])
    return np.full(3, ratios["scale"])


class DriftCorrector:
    """Stateful per-drive chain of corrected positions; call :meth:`step` per VO pose."""

    def __init__(self, model: DriftModel) -> None:
        self.model = model
        self._raw_prev: NDArray[np.float64] | None = None
        self._corr: NDArray[np.float64] | None = None
        self.frames = 0
        self.clipped_frames = 0

    def reset(self) -> None:
        """Start a new chain (the next pose is taken as is)."""
        self._raw_prev = None
        self._corr = None

    def step(self, raw_xyz: NDArray[np.float64], features: NDArray[np.float64] | None
             ) -> CorrectedFrame:
        """Correct the VO position ``raw_xyz`` (3,) of a frame with quality ``features`` (F,)
        in the model's input order (None: no quality for this frame)."""
        p = np.asarray(raw_xyz, dtype=np.float64).reshape(3)
        self.frames += 1
        ok = features is not None and bool(np.all(np.isfinite(features)))
        clipped = False
        s = np.ones(3)
        ratio_xy = ratio_z = 1.0
        if ok:
            one, clipped = self.model.ratios_one(np.asarray(features, dtype=np.float64))
            s = scale_matrix(self.model, one)
            ratio_xy, ratio_z = float(s[0]), float(s[2])
        self.clipped_frames += int(clipped)
        if self._raw_prev is None or self._corr is None or not np.all(np.isfinite(p)):
            self._corr = p.copy()
        else:
            self._corr = self._corr + s * (p - self._raw_prev)
        self._raw_prev = p
        return CorrectedFrame(self._corr.copy(), ratio_xy, ratio_z, clipped, not ok)


def correct_trajectory(model: DriftModel, vo_xyz: NDArray[np.float64],
                       features: NDArray[np.float64]) -> NDArray[np.float64]:
    """Offline: the corrected positions (N, 3) of a VO track (N, 3) with features (N, F)
    (rows of NaN features are frames without quality). Same arithmetic as the node."""
    c = DriftCorrector(model)
    out = np.empty_like(np.asarray(vo_xyz, dtype=np.float64))
    for k in range(len(out)):
        f = features[k]
        out[k] = c.step(vo_xyz[k], None if not np.all(np.isfinite(f)) else f).xyz
    return out
