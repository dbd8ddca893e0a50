"""Sub-pixel refinement of matched positions against the previous-left patch (libviso2's
``refinement = 2``: parabola fit on the patch dissimilarity around the integer match).

The previous-left position is taken at its integer pixel; each other view's position is moved to
the (sub-pixel) minimum of the zero-mean SSD between 7x7 patches, so all four views of a match
agree to a fraction of a pixel even though the features were detected at half resolution.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mario_vo import kernels

_HALF = 3      # 7x7 patch
_SEARCH = 3    # +-3 px integer search


def refine_positions(src_img: NDArray[np.uint8], src_uv: NDArray[np.int64],
                     dst_img: NDArray[np.uint8], dst_uv: NDArray[np.float64],
                     subpixel: bool = True) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Refine (M, 2) dst positions, px, against integer src positions; returns (uv, ok).

    ok is False where the best integer shift is on the search border (no parabola vertex) or the
    window leaves the image; those positions are returned unchanged. The zero-mean SSD over the
    +-3 px shifts, the parabola and the Lucas-Kanade step (the source patch's gradients, exact on
    its integer grid: the parabola alone is biased towards whole pixels) run per match in
    :func:`mario_vo.kernels.refine`.
    """
    if len(src_uv) == 0:
        return np.array(dst_uv, dtype=np.float64, copy=True).reshape(-1, 2), np.zeros(0, bool)
    return kernels.refine(np.ascontiguousarray(src_img), np.ascontiguousarray(src_uv, np.int64),
                          np.ascontiguousarray(dst_img),
                          np.ascontiguousarray(dst_uv, np.float64), _HALF, _SEARCH, _LK_STEPS,
                          bool(subpixel))


def refine_views(src_img: NDArray[np.uint8], src_uv: NDArray[np.int64],
                 views: list[tuple[NDArray[np.uint8], NDArray[np.float64]]],
                 subpixel: bool = True) -> list[tuple[NDArray[np.float64], NDArray[np.bool_]]]:
    """:func:`refine_positions` of one source into several (dst image, dst positions) views,
    the source patches computed once for all (the same results as one call per view)."""
    if len(src_uv) == 0:
        return [refine_positions(src_img, src_uv, img, uv, subpixel) for img, uv in views]
    c = np.ascontiguousarray
    out, ok = kernels.refine_views(c(src_img), c(src_uv, np.int64),
                                   tuple(c(img) for img, _ in views),
                                   tuple(c(uv, np.float64) for _, uv in views), _HALF, _SEARCH,
                                   _LK_STEPS, bool(subpixel))
    return [(out[v], ok[v]) for v in range(len(views))]


_LK_STEPS = 1
