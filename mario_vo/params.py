"""VO parameters with libviso2's names and defaults (viso_stereo.h / matcher.h), validated once."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from mario_vo.errors import VoParamsError


@dataclass(frozen=True)
class VoParams:
    """Stereo VO tuning.

    Matcher (libviso2 names): nms_n (NMS half window, px), nms_tau (filter response threshold),
    match_binsize (cell of the sparse pass and of the outlier check, px), match_radius (temporal
    search radius and largest disparity, px), match_disp_tolerance (row tolerance of stereo
    matches, px), outlier_disp_tolerance / outlier_flow_tolerance (px: a match whose disparity
    change or flow differs from the median of its match_binsize/2 cell by more is dropped before
    RANSAC; libviso2 compares Delaunay neighbours), half_resolution (detect and match at half
    resolution), refinement (0 none, 1 pixel, 2 sub-pixel: matched positions re-found at full
    resolution against previous-left), match_predict_tolerance (px: the dense pass searches
    this far around the position a predicted motion gives; it plays the role of libviso2's
    per-bin ranges).
    Bucketing: bucket_width / bucket_height (px), max_features per bucket.
    Motion: ransac_iters (3-point draws), sparse_ransac_iters (draws of the sparse pass, whose
    motion only predicts the dense search), ransac_gn_iters (Gauss-Newton steps per draw),
    inlier_threshold_px (on the root of the summed squared left+right residual), gn_iters
    (final refinement, per round), reweighting (libviso2's 1/(|u - c_u|/c_u + 0.05) weights),
    min_matches (failure below), seed (RANSAC and bucketing draws), final_huber_px (0: the
    final fit is plain weighted least squares, as libviso2's; > 0: three more Gauss-Newton
    rounds with Huber weights at this threshold on each inlier's stereo residual norm, px).
    Frame checks: blank_std (grey-level std below which an image is blank), black_mean.
    Windowed refinement (window.py): window_size (poses in the local bundle adjustment, 0 = off,
    else >= 3), window_iters (Levenberg-Marquardt iterations per frame), window_huber_px
    (Huber threshold on an observation's stereo residual norm).
    Keyframes: keyframe_max_frames (1: libviso2's frame to frame, every pair is matched
    against the one before it; N > 1: up to N pairs are matched against one keyframe pair,
    falling back to the pair before whenever that match does not hold; odometry.py; not
    combined with the window).
    """

    nms_n: int = 3
    nms_tau: float = 50.0
    match_binsize: int = 50
    match_radius: int = 200
    match_disp_tolerance: int = 2
    outlier_disp_tolerance: float = 5.0
    outlier_flow_tolerance: float = 5.0
    half_resolution: bool = True
    match_predict_tolerance: float = 6.0
    refinement: int = 2
    min_disparity_px: float = 0.5
    bucket_width: int = 50
    bucket_height: int = 50
    max_features: int = 2
    ransac_iters: int = 200
    sparse_ransac_iters: int = 60
    ransac_gn_iters: int = 5
    inlier_threshold_px: float = 2.0
    gn_iters: int = 12
    reweighting: bool = True
    min_matches: int = 6
    seed: int = 0
    blank_std: float = 2.0
    black_mean: float = 8.0
    window_size: int = 0
    window_iters: int = 4
    window_huber_px: float = 1.0
    final_huber_px: float = 0.0
    keyframe_max_frames: int = 1

    def __post_init__(self) -> None:
        positive_ints = ("nms_n", "match_binsize", "match_radius", "bucket_width",
                         "bucket_height", "max_features", "ransac_iters", "gn_iters",
                         "sparse_ransac_iters", "ransac_gn_iters", "keyframe_max_frames")
        for name in positive_ints:
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                msg = f"VO parameter {name} must be an integer >= 1, got {value!r}"
                raise VoParamsError(msg)
        if self.window_size != 0 and (not isinstance(self.window_size, int)
                                      or isinstance(self.window_size, bool)
                                      or self.window_size < 3):
            msg = f"window_size must be 0 (off) or an integer >= 3, got {self.window_size!r}"
            raise VoParamsError(msg)
        if self.keyframe_max_frames > 1 and self.window_size:
            msg = ("keyframe_max_frames > 1 and window_size are not combined: the window "
                   "refines consecutive pairs (set one of them back)")
            raise VoParamsError(msg)
        if not isinstance(self.window_iters, int) or self.window_iters < 1:
            msg = f"window_iters must be an integer >= 1, got {self.window_iters!r}"
            raise VoParamsError(msg)
        if self.refinement not in (0, 1, 2):
            msg = ("refinement must be 0 (none), 1 (pixel) or 2 (sub-pixel), "
                   f"got {self.refinement!r}")
            raise VoParamsError(msg)
        if not math.isfinite(self.final_huber_px) or self.final_huber_px < 0.0:
            msg = ("final_huber_px must be 0 (off) or a finite number > 0, "
                   f"got {self.final_huber_px!r}")
            raise VoParamsError(msg)
        if self.match_disp_tolerance < 0:
            msg = f"match_disp_tolerance must be >= 0 px, got {self.match_disp_tolerance!r}"
            raise VoParamsError(msg)
        if self.min_matches < 3:
            msg = f"min_matches must be >= 3 (3-point RANSAC), got {self.min_matches!r}"
            raise VoParamsError(msg)
        for name in ("nms_tau", "outlier_disp_tolerance", "outlier_flow_tolerance",
                     "inlier_threshold_px", "blank_std", "min_disparity_px",
                     "match_predict_tolerance", "window_huber_px"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                msg = f"VO parameter {name} must be a finite number > 0, got {value!r}"
                raise VoParamsError(msg)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> VoParams:
        """Build from a (ROS parameter) mapping; unknown keys are an error, not silently dropped."""
        names = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - set(names))
        if unknown:
            msg = f"unknown VO parameters {unknown}; known: {sorted(names)}"
            raise VoParamsError(msg)
        converted: dict[str, Any] = {}
        for key, value in values.items():
            default = names[key].default
            if isinstance(default, bool):
                converted[key] = bool(value)
            elif isinstance(default, int):
                if isinstance(value, float) and not value.is_integer():
                    msg = f"VO parameter {key} must be an integer, got {value!r}"
                    raise VoParamsError(msg)
                converted[key] = int(value)
            else:
                converted[key] = float(value)
        return cls(**converted)
