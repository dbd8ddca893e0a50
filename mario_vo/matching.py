"""Feature matching: windowed SAD search, sparse flow prior, circular matching, bucketing.

libviso2 (matcher.cpp) matches in two stages: a sparse pass over the whole search radius sets
per-bin ranges for the dense pass (match_binsize, match_radius, match_disp_tolerance), and a match
is kept only if the circle previous-left -> previous-right -> current-right -> current-left ->
previous-left closes. Here the candidate search is vectorised: destination features are sorted
by (class, grid row, grid column) so each source window is one contiguous slice per grid row.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mario_vo import kernels
from mario_vo.features import Features

IntArray = NDArray[np.int64]


def _expand(start: IntArray, end: IntArray, owner: IntArray) -> tuple[IntArray, IntArray]:
    """Expand [start, end) slices into (owner, position) pairs without a Python loop."""
    counts = np.maximum(end - start, 0)
    total = int(counts.sum())
    if total == 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    own = np.repeat(owner, counts)
    first = np.cumsum(counts) - counts
    pos = np.arange(total, dtype=np.int64) - np.repeat(first, counts) + np.repeat(start, counts)
    return own, pos


def match_windows(src: Features, src_idx: IntArray, dst: Features,
                  lo_u: IntArray, hi_u: IntArray, lo_v: IntArray, hi_v: IntArray,
                  cell_w: int, cell_h: int, dst_idx: IntArray | None = None) -> IntArray:
    """Best-SAD destination for each source feature in its window (grid px, inclusive bounds).

    src_idx: (N,) source features to match; lo_u..hi_v: (N,) window bounds around nothing (absolute
    grid coordinates). dst_idx restricts the destination set. Returns (N,) destination indices,
    -1 where the window holds no feature of the same class.
    """
    n = len(src_idx)
    out = np.full(n, -1, np.int64)
    if n == 0 or len(dst) == 0:
        return out
    cand = np.arange(len(dst), dtype=np.int64) if dst_idx is None else dst_idx
    if len(cand) == 0:
        return out
    c = np.ascontiguousarray
    return kernels.match_windows_grid(src.desc, src.cls, c(src_idx, np.int64), c(lo_u, np.int64),
                                      c(hi_u, np.int64), c(lo_v, np.int64), c(hi_v, np.int64),
                                      c(cand, np.int64), dst.grid_uv, dst.cls, dst.desc,
                                      cell_w, cell_h)


def stereo_windows(src: Features, src_idx: IntArray, max_disp: int, tol: int,
                   left_to_right: bool) -> tuple[IntArray, IntArray, IntArray, IntArray]:
    """Epipolar windows: same row +- tol, disparity 0..max_disp (right u <= left u)."""
    u = src.grid_uv[src_idx, 0]
    v = src.grid_uv[src_idx, 1]
    if left_to_right:
        return u - max_disp, u, v - tol, v + tol
    return u, u + max_disp, v - tol, v + tol


def sparse_selection(feats: Features, binsize: int) -> IntArray:
    """The strongest feature of each class in each binsize x binsize grid cell (the sparse set)."""
    if len(feats) == 0:
        return np.empty(0, np.int64)
    uv = feats.grid_uv
    key = (feats.cls * 100_000 + (uv[:, 1] // binsize)) * 10_000 + uv[:, 0] // binsize
    order = np.lexsort((-feats.response, key))
    k = key[order]
    first = np.ones(len(k), bool)
    first[1:] = k[1:] != k[:-1]
    return order[first]


@dataclass(frozen=True)
class QuadMatches:
    """Circularly consistent matches: indices into the four feature sets, (M,) each."""

    prev_left: IntArray
    prev_right: IntArray
    cur_right: IntArray
    cur_left: IntArray

    def __len__(self) -> int:
        return int(self.prev_left.shape[0])


PredictFn = Callable[[IntArray, IntArray], NDArray[np.float64]]


def circular_match(pl: Features, pr: Features, cl: Features, cr: Features, *, max_disp: int,
                   tol: int, radius: int, slack: int, predict_right: PredictFn | None = None,
                   subsets: tuple[IntArray, IntArray, IntArray, IntArray] | None = None
                   ) -> QuadMatches:
    """prev-left -> prev-right -> current-right -> current-left -> previous-left, kept if the loop
    closes (all windows in grid px).

    Stereo windows: same row +- tol, disparity 0..max_disp. Temporal windows: with
    ``predict_right(pl_idx, pr_idx) -> (K, 4)`` (u_l, v_l, u_r, v_r: a predicted motion applied
    to the previous stereo points; NaN where unknown) +- slack around the prediction, and the
    current-left match must also lie within slack of its predicted u; without it +- radius
    (the sparse pass itself). The way back current-left -> previous-left searches +- slack (or
    radius) around the start.
    ``subsets`` restricts each image's features (the sparse sets).
    """
    empty = np.empty(0, np.int64)
    if min(len(pl), len(pr), len(cl), len(cr)) == 0:
        return QuadMatches(empty, empty, empty, empty)
    s_pl, s_pr, s_cl, s_cr = subsets if subsets is not None else (None, None, None, None)
    st_w = max(8, max_disp // 4)
    st_h = 2 * tol + 1
    wide = predict_right is None
    t_cell = max(32, radius // 2) if wide else max(8, 2 * slack)
    i0 = np.arange(len(pl), dtype=np.int64) if s_pl is None else s_pl
    m1 = match_windows(pl, i0, pr, *stereo_windows(pl, i0, max_disp, tol, True), st_w, st_h,
                       dst_idx=s_pr)
    keep = m1 >= 0
    i0, m1 = i0[keep], m1[keep]
    if wide:
        centre = pr.grid_uv[m1]
        half = radius
    else:
        pred = predict_right(i0, m1)                   # (K, 4) u_l, v_l, u_r, v_r
        finite = np.all(np.isfinite(pred), axis=1)
        i0, m1, pred = i0[finite], m1[finite], pred[finite]
        centre = np.rint(pred[:, 2:]).astype(np.int64)
        half = slack
    m2 = match_windows(pr, m1, cr, centre[:, 0] - half, centre[:, 0] + half,
                       centre[:, 1] - half, centre[:, 1] + half, t_cell, t_cell, dst_idx=s_cr)
    keep = m2 >= 0
    i0, m1, m2 = i0[keep], m1[keep], m2[keep]
    lo_u, hi_u, lo_v, hi_v = stereo_windows(cr, m2, max_disp, tol, False)
    if not wide:
        # the current left feature must also sit where the motion puts it
        u_l = np.rint(pred[keep, 0]).astype(np.int64)
        lo_u = np.maximum(lo_u, u_l - slack)
        hi_u = np.minimum(hi_u, u_l + slack)
    m3 = match_windows(cr, m2, cl, lo_u, hi_u, lo_v, hi_v, st_w, st_h, dst_idx=s_cl)
    keep = m3 >= 0
    i0, m1, m2, m3 = i0[keep], m1[keep], m2[keep], m3[keep]
    back = pl.grid_uv[i0]
    m4 = match_windows(cl, m3, pl, back[:, 0] - half, back[:, 0] + half, back[:, 1] - half,
                       back[:, 1] + half, t_cell, t_cell, dst_idx=s_pl)
    closed = m4 == i0
    return QuadMatches(i0[closed], m1[closed], m2[closed], m3[closed])


def bucket(uv: NDArray[np.float64], bucket_w: int, bucket_h: int, max_per_bucket: int,
           rng: np.random.Generator, priority: NDArray[np.int64] | None = None) -> IntArray:
    """libviso2 bucketing: at most max_per_bucket matches per bucket_w x bucket_h cell, drawn at
    random. uv: (M, 2) positions, px. priority (M,), optional: within a cell higher values are
    kept first (the length of the feature track a match continues), ties at random. Returns the
    kept indices (sorted)."""
    m = len(uv)
    if m == 0:
        return np.empty(0, np.int64)
    perm = rng.permutation(m)
    key = ((uv[perm, 1] // bucket_h).astype(np.int64) * 100_000
           + (uv[perm, 0] // bucket_w).astype(np.int64))
    if priority is None:
        order = np.argsort(key, kind="stable")
    else:
        order = np.lexsort((-np.asarray(priority)[perm], key))
    k = key[order]
    start = np.ones(m, bool)
    start[1:] = k[1:] != k[:-1]
    group_start = np.maximum.accumulate(np.where(start, np.arange(m), 0))
    rank = np.arange(m) - group_start
    return np.sort(perm[order[rank < max_per_bucket]])


def _group_median(key: IntArray, values: NDArray[np.float64]) -> NDArray[np.float64]:
    """Median of values within each key group, returned per element (lower median)."""
    order = np.lexsort((values, key))
    k = key[order]
    start = np.ones(len(k), bool)
    start[1:] = k[1:] != k[:-1]
    first = np.nonzero(start)[0]
    sizes = np.diff(np.append(first, len(k)))
    med_pos = first + (sizes - 1) // 2
    group_of = np.cumsum(start) - 1
    med = values[order][med_pos][group_of]
    out = np.empty_like(values)
    out[order] = med
    return out


def neighbour_consistent(uv_prev: NDArray[np.float64], uv_cur: NDArray[np.float64],
                         disp_prev: NDArray[np.float64], disp_cur: NDArray[np.float64],
                         cell_px: int, flow_tol: float, disp_tol: float, min_group: int = 3
                         ) -> NDArray[np.bool_]:
    """Outlier removal in the spirit of libviso2's Delaunay check: a match is kept when its flow
    (|du| + |dv|) and disparity change stay within flow_tol / disp_tol px of the median of the
    matches in its cell_px cell; cells with fewer than min_group matches keep all of theirs."""
    m = len(uv_prev)
    if m == 0:
        return np.zeros(0, bool)
    key = ((uv_prev[:, 1] // cell_px).astype(np.int64) * 100_000
           + (uv_prev[:, 0] // cell_px).astype(np.int64))
    flow = uv_cur - uv_prev
    dd = np.ascontiguousarray(disp_cur - disp_prev, np.float64)
    # the group medians (as _group_median) and the test, compiled: three lexsorts and a
    # np.unique per frame were most of this stage
    return kernels.group_consistent(key, np.argsort(key, kind="stable"),
                                    np.ascontiguousarray(flow[:, 0]),
                                    np.ascontiguousarray(flow[:, 1]), dd, float(flow_tol),
                                    float(disp_tol), int(min_group))
