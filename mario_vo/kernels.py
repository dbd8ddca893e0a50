"""Compiled inner loops of the VO (numba, ``cache=True``): NMS, descriptors, windowed SAD
matching, patch refinement and the RANSAC hypotheses' Gauss-Newton.

The profile (docs/vo.md) showed these stages dominated by numpy temporaries and per-call
overhead (candidate expansion of the window search, (K, 49, 49) patch stacks, (200, n, 4, 6)
Jacobians); each kernel here is one pass over its data with the same arithmetic as the numpy
code it replaced. Compiled code is cached in ``__pycache__`` (first call on a fresh machine
compiles, a few seconds; :func:`warm_up` does it before the first frame).
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic
from numpy.typing import NDArray

_MIN_Z_M = 1e-3


@intrinsic
def _fma(typingctx, a, b, c):  # type: ignore[no-untyped-def]
    """a * b + c rounded once (llvm.fma): the BLAS dgemm microkernel's step, so the 3x3
    products of the Gauss-Newton update keep the results they had through np.dot."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return sig, codegen


@njit(cache=True, nogil=True)
def _is_extremum(resp: NDArray[np.float32], r: int, c: int, n: int, sign: float) -> bool:
    x = sign * resp[r, c]
    for rr in range(r - n, r + n + 1):
        for cc in range(c - n, c + n + 1):
            if sign * resp[rr, cc] > x:
                return False
    return True


@njit(cache=True, nogil=True)
def _max2(a: NDArray[np.float32], b: NDArray[np.float32], out: NDArray[np.float32],
          m: int) -> None:
    """out[c] = max(a[c], b[c]) for c < m, NaN ignored (NaN only where both are). out must not
    overlap a or b: then LLVM vectorises it (it did not vectorise the in-place form)."""
    for c in range(m):
        x = a[c]
        y = b[c]
        out[c] = y if (y > x or x != x) else x


@njit(cache=True, nogil=True)
def _min2(a: NDArray[np.float32], b: NDArray[np.float32], out: NDArray[np.float32],
          m: int) -> None:
    """out[c] = min(a[c], b[c]) for c < m, NaN ignored (as _max2)."""
    for c in range(m):
        x = a[c]
        y = b[c]
        out[c] = y if (y < x or x != x) else x


@njit(cache=True, nogil=True)
def _column_extrema(resp: NDArray[np.float32], r: int, n: int, omax: NDArray[np.float32],
                    omin: NDArray[np.float32], sa: NDArray[np.float32],
                    sb: NDArray[np.float32]) -> None:
    """omax / omin[c]: max / min of resp[r - n .. r + n, c] (NaN ignored), chained one row at
    a time through the scratch rows sa / sb (n >= 1)."""
    w = resp.shape[1]
    src = resp[r - n]
    last = 2 * n
    for k in range(1, last + 1):
        nxt = resp[r - n + k]
        if k == last:
            _max2(src if k == 1 else (sa if k % 2 == 0 else sb), nxt, omax, w)
        elif k % 2 == 1:
            _max2(src if k == 1 else sb, nxt, sa, w)
        else:
            _max2(sa, nxt, sb, w)
    for k in range(1, last + 1):
        nxt = resp[r - n + k]
        if k == last:
            _min2(src if k == 1 else (sa if k % 2 == 0 else sb), nxt, omin, w)
        elif k % 2 == 1:
            _min2(src if k == 1 else sb, nxt, sa, w)
        else:
            _min2(sa, nxt, sb, w)


@njit(cache=True, nogil=True)
def _row_run_extrema(vmax: NDArray[np.float32], vmin: NDArray[np.float32], n: int,
                     omax: NDArray[np.float32], omin: NDArray[np.float32],
                     pa: NDArray[np.float32], pb: NDArray[np.float32],
                     qa: NDArray[np.float32], qb: NDArray[np.float32]) -> None:
    """omax[c] / omin[c] = max of vmax / min of vmin over [c, c + 2n], c < w - 2n, by doubling
    spans (scratch p / q alternate), then two overlapping spans cover the run."""
    w = vmax.shape[0]
    size = 2 * n + 1
    big = 1
    while 2 * big <= size:
        big *= 2
    m = w - 2 * n
    span = 1
    stage = 0  # 0: in v, 1: in p, 2: in q
    while span < big:
        valid = w + 1 - 2 * span
        if stage == 0:
            _max2(vmax, vmax[span:], pa, valid)
            _min2(vmin, vmin[span:], pb, valid)
            stage = 1
        elif stage == 1:
            _max2(pa, pa[span:], qa, valid)
            _min2(pb, pb[span:], qb, valid)
            stage = 2
        else:
            _max2(qa, qa[span:], pa, valid)
            _min2(qb, qb[span:], pb, valid)
            stage = 1
        span *= 2
    rest = size - big
    if stage == 0:
        _max2(vmax, vmax[rest:], omax, m)
        _min2(vmin, vmin[rest:], omin, m)
    elif stage == 1:
        _max2(pa, pa[rest:], omax, m)
        _min2(pb, pb[rest:], omin, m)
    else:
        _max2(qa, qa[rest:], omax, m)
        _min2(qb, qb[rest:], omin, m)


@njit(cache=True, nogil=True)
def nms(resp: NDArray[np.float32], n: int, tau: float, border: int
        ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
    """Local maxima (> tau, >= every neighbour) and minima (< -tau, <= every neighbour) in a
    (2n+1)^2 window, border px kept free: rows, cols, is_max (minima first; each in libviso2's
    (n+1)^2 block order: blocks row-major, pixels row-major within a block).

    A pixel is a maximum of its window iff it is >= the window's max, here from a separable
    max filter over the block row's rows (columns, then runs along the row: whole-row
    element-wise selects that vectorise) instead of a branchy per-candidate window scan; so
    every tied pixel of a plateau that is an extremum of its window is kept, as the dilate
    test did (detection stays shift-equivariant). The set and the order are those of the
    block scheme (:func:`_nms_blocks`), which still runs where the window could leave the
    image (n > border) or n < 1.
    """
    h, w = resp.shape
    if n > border or n < 1:
        return _nms_blocks(resp, n, tau, border)
    step = n + 1
    r_lo = border
    r_hi = h - border
    c_hi = w - border
    if r_hi <= r_lo or c_hi <= border:
        return np.empty(0, np.int64), np.empty(0, np.int64), np.zeros(0, np.bool_)
    cap = h * w
    pmin = np.empty(cap, np.int64)
    pmax = np.empty(cap, np.int64)
    vmax = np.empty(w, np.float32)
    vmin = np.empty(w, np.float32)
    sa = np.empty(w, np.float32)
    sb = np.empty(w, np.float32)
    qa = np.empty(w, np.float32)
    qb = np.empty(w, np.float32)
    # window max / min of the block row's rows, column c at [i, c - n]
    wmax = np.empty((step, w), np.float32)
    wmin = np.empty((step, w), np.float32)
    # per column of the block row: how many of its pixels pass, and the sum of their rows
    # (the row itself when one does); branch-free, so a block's usual single extremum is found
    # without scanning it
    nx = np.zeros(w, np.int64)
    nn = np.zeros(w, np.int64)
    rx = np.zeros(w, np.int64)
    rn = np.zeros(w, np.int64)
    nmin = 0
    nmax = 0
    for r0 in range(r_lo, r_hi, step):
        r_end = min(r0 + step, r_hi)
        for c in range(w):
            nx[c] = 0
            nn[c] = 0
            rx[c] = 0
            rn[c] = 0
        for r in range(r0, r_end):
            i = r - r0
            _column_extrema(resp, r, n, vmax, vmin, sa, sb)
            _row_run_extrema(vmax, vmin, n, wmax[i], wmin[i], sa, sb, qa, qb)
            row = resp[r, n:]
            ox = wmax[i]
            on = wmin[i]
            fx = nx[n:]
            fn = nn[n:]
            gx = rx[n:]
            gn = rn[n:]
            for c in range(w - 2 * n):
                x = row[c]
                okx = (x > tau) & (x >= ox[c])
                okn = (x < -tau) & (x <= on[c])
                fx[c] += okx
                fn[c] += okn
                gx[c] += okx * i
                gn[c] += okn * i
        for c0 in range(border, c_hi, step):
            c_end = min(c0 + step, c_hi)
            tx = 0
            tn = 0
            cx = 0
            cn = 0
            for c in range(c0, c_end):
                tx += nx[c]
                tn += nn[c]
                cx += (nx[c] > 0) * c
                cn += (nn[c] > 0) * c
            if tx == 1:
                pmax[nmax] = (r0 + rx[cx]) * w + cx
                nmax += 1
            elif tx > 1:
                # a plateau: every passing pixel, row-major
                for r in range(r0, r_end):
                    for c in range(c0, c_end):
                        x = resp[r, c]
                        if x > tau and x >= wmax[r - r0, c - n]:
                            pmax[nmax] = r * w + c
                            nmax += 1
            if tn == 1:
                pmin[nmin] = (r0 + rn[cn]) * w + cn
                nmin += 1
            elif tn > 1:
                for r in range(r0, r_end):
                    for c in range(c0, c_end):
                        x = resp[r, c]
                        if x < -tau and x <= wmin[r - r0, c - n]:
                            pmin[nmin] = r * w + c
                            nmin += 1
    rows = np.empty(nmin + nmax, np.int64)
    cols = np.empty(nmin + nmax, np.int64)
    flag = np.zeros(nmin + nmax, np.bool_)
    for k in range(nmin):
        rows[k] = pmin[k] // w
        cols[k] = pmin[k] - rows[k] * w
    for k in range(nmax):
        rows[nmin + k] = pmax[k] // w
        cols[nmin + k] = pmax[k] - rows[nmin + k] * w
    flag[nmin:] = True
    return rows, cols, flag


@njit(cache=True, nogil=True)
def _nms_blocks(resp: NDArray[np.float32], n: int, tau: float, border: int
        ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
    """:func:`nms` pixel by pixel, libviso2's block scheme: only the extremum of each (n+1)^2
    block can be one of its window (the block lies inside the window), so each block's max and
    min (and their ties) are checked against their window. Used where the window can leave the
    image (n > border)."""
    h, w = resp.shape
    step = n + 1
    cap = h * w
    rmin = np.empty(cap, np.int64)
    cmin = np.empty(cap, np.int64)
    rmax = np.empty(cap, np.int64)
    cmax = np.empty(cap, np.int64)
    nmin = 0
    nmax = 0
    for r0 in range(border, h - border, step):
        for c0 in range(border, w - border, step):
            hi = -np.inf
            lo = np.inf
            hr = hc = lr = lc = -1
            hi_tie = lo_tie = False
            r_end = min(r0 + step, h - border)
            c_end = min(c0 + step, w - border)
            for r in range(r0, r_end):
                for c in range(c0, c_end):
                    x = resp[r, c]
                    if x > hi:
                        hi = x
                        hr, hc = r, c
                        hi_tie = False
                    elif x == hi:
                        hi_tie = True
                    if x < lo:
                        lo = x
                        lr, lc = r, c
                        lo_tie = False
                    elif x == lo:
                        lo_tie = True
            # a plateau keeps every tied pixel that is an extremum of its window, as the
            # dilate test did (detection stays shift-equivariant)
            if hi > tau:
                for r in range(hr, r_end):
                    for c in range(c0, c_end):
                        if (r == hr and c < hc) or resp[r, c] != hi:
                            continue
                        if _is_extremum(resp, r, c, n, 1.0):
                            rmax[nmax] = r
                            cmax[nmax] = c
                            nmax += 1
                        if not hi_tie:
                            break
                    if not hi_tie:
                        break
            if lo < -tau:
                for r in range(lr, r_end):
                    for c in range(c0, c_end):
                        if (r == lr and c < lc) or resp[r, c] != lo:
                            continue
                        if _is_extremum(resp, r, c, n, -1.0):
                            rmin[nmin] = r
                            cmin[nmin] = c
                            nmin += 1
                        if not lo_tie:
                            break
                    if not lo_tie:
                        break
    rows = np.empty(nmin + nmax, np.int64)
    cols = np.empty(nmin + nmax, np.int64)
    flag = np.zeros(nmin + nmax, np.bool_)
    rows[:nmin] = rmin[:nmin]
    cols[:nmin] = cmin[:nmin]
    rows[nmin:] = rmax[:nmax]
    cols[nmin:] = cmax[:nmax]
    flag[nmin:] = True
    return rows, cols, flag


@njit(cache=True, nogil=True)
def descriptors(du: NDArray[np.int16], dv: NDArray[np.int16], rows: NDArray[np.int64],
                cols: NDArray[np.int64], offsets: NDArray[np.int64]) -> NDArray[np.int16]:
    """(N, 2K) descriptor: du then dv Sobel samples at the K (du, dv) offsets around each
    feature (the definition :func:`sobel_descriptors` is tested against)."""
    n = rows.shape[0]
    k = offsets.shape[0]
    out = np.empty((n, 2 * k), np.int16)
    for i in range(n):
        r = rows[i]
        c = cols[i]
        for j in range(k):
            out[i, j] = du[r + offsets[j, 1], c + offsets[j, 0]]
            out[i, k + j] = dv[r + offsets[j, 1], c + offsets[j, 0]]
    return out


@njit(cache=True, nogil=True)
def sobel_descriptors(du_raw: NDArray[np.int16], dv_raw: NDArray[np.int16],
                      rows: NDArray[np.int64], cols: NDArray[np.int64],
                      offsets: NDArray[np.int64]) -> NDArray[np.int16]:
    """:func:`descriptors` of features.sobel_images's scaled responses, taking the raw 5x5
    Sobel images and scaling only the sampled pixels (floor(x / 16), an arithmetic shift,
    clipped to int8's range): the whole-image floor division, clip and cast were a third of
    the features stage. Samples are read through flat offsets (the 2-D reads were most of
    this kernel's time)."""
    n = rows.shape[0]
    k = offsets.shape[0]
    w = du_raw.shape[1]
    du = du_raw.ravel()
    dv = dv_raw.ravel()
    flat = np.empty(k, np.int64)
    for j in range(k):
        flat[j] = offsets[j, 1] * w + offsets[j, 0]
    out = np.empty((n, 2 * k), np.int16)
    for i in range(n):
        base = rows[i] * w + cols[i]
        for j in range(k):
            a = np.int32(du[base + flat[j]]) >> 4
            b = np.int32(dv[base + flat[j]]) >> 4
            out[i, j] = np.int16(min(max(a, -128), 127))
            out[i, k + j] = np.int16(min(max(b, -128), 127))
    return out


@njit(cache=True, nogil=True)
def match_windows(src_desc: NDArray[np.int16], src_cls: NDArray[np.int64],
                  src_idx: NDArray[np.int64], lo_u: NDArray[np.int64], hi_u: NDArray[np.int64],
                  lo_v: NDArray[np.int64], hi_v: NDArray[np.int64], keys: NDArray[np.int64],
                  sorted_dst: NDArray[np.int64], dst_uv: NDArray[np.int64],
                  dst_desc: NDArray[np.int16], nrows: int, ncols: int, cell_w: int,
                  cell_h: int) -> NDArray[np.int64]:
    """Best-SAD destination per source window (first minimum in grid-row, key order), -1 when
    the window holds no candidate of the source's class. keys are the sorted destination keys
    (class * nrows + row cell) * ncols + column cell."""
    n = src_idx.shape[0]
    nd = src_desc.shape[1]
    out = np.full(n, -1, np.int64)
    nk = keys.shape[0]
    if nk == 0:
        return out
    # start[k]: first position whose key is >= k (searchsorted, left), for every key value up
    # to the largest, built in one pass instead of two binary searches per grid row and source
    top = keys[nk - 1] + 1
    start = np.empty(top + 1, np.int64)
    q = 0
    for k in range(top + 1):
        while q < nk and keys[q] < k:
            q += 1
        start[k] = q
    # destination positions in key order: the candidate scan reads them contiguously
    su = np.empty(nk, np.int64)
    sv = np.empty(nk, np.int64)
    for q in range(nk):
        su[q] = dst_uv[sorted_dst[q], 0]
        sv[q] = dst_uv[sorted_dst[q], 1]
    for i in range(n):
        if hi_v[i] < 0 or hi_u[i] < 0 or lo_u[i] > hi_u[i] or lo_v[i] > hi_v[i]:
            continue
        r0 = min(max(lo_v[i] // cell_h, 0), nrows - 1)
        r1 = min(max(hi_v[i] // cell_h, 0), nrows - 1)
        c0 = min(max(lo_u[i] // cell_w, 0), ncols - 1)
        c1 = min(max(hi_u[i] // cell_w, 0), ncols - 1)
        s = src_idx[i]
        lu = lo_u[i]
        hu = hi_u[i]
        lv = lo_v[i]
        hv = hi_v[i]
        best = 1 << 40
        bj = -1
        for row in range(r0, r1 + 1):
            base = (src_cls[s] * nrows + row) * ncols
            ka = base + c0
            kb = base + c1 + 1
            a = nk if ka > top else start[ka]
            b = nk if kb > top else start[kb]
            for p in range(a, b):
                u = su[p]
                v = sv[p]
                if u < lu or u > hu or v < lv or v > hv:
                    continue
                j = sorted_dst[p]
                sad = 0
                for k in range(nd):
                    sad += abs(np.int64(src_desc[s, k]) - np.int64(dst_desc[j, k]))
                if sad < best:
                    best = sad
                    bj = j
        out[i] = bj
    return out


@njit(cache=True, nogil=True)
def match_windows_grid(src_desc: NDArray[np.int16], src_cls: NDArray[np.int64],
                       src_idx: NDArray[np.int64], lo_u: NDArray[np.int64],
                       hi_u: NDArray[np.int64], lo_v: NDArray[np.int64], hi_v: NDArray[np.int64],
                       cand: NDArray[np.int64], dst_uv: NDArray[np.int64],
                       dst_cls: NDArray[np.int64], dst_desc: NDArray[np.int16], cell_w: int,
                       cell_h: int) -> NDArray[np.int64]:
    """:func:`match_windows` with the destination table built here: each candidate's key
    (class * nrows + row cell) * ncols + column cell, put in key order by a counting sort,
    which keeps equal keys in candidate order as the stable argsort it replaces did (the
    numpy set-up was half of the matching stage's time at VGA)."""
    nc = cand.shape[0]
    max_u = 0
    max_v = 0
    for q in range(nc):
        max_u = max(max_u, dst_uv[cand[q], 0])
        max_v = max(max_v, dst_uv[cand[q], 1])
    ncols = max_u // cell_w + 2
    nrows = max_v // cell_h + 2
    key = np.empty(nc, np.int64)
    top = 0
    for q in range(nc):
        j = cand[q]
        key[q] = (dst_cls[j] * nrows + dst_uv[j, 1] // cell_h) * ncols + dst_uv[j, 0] // cell_w
        top = max(top, key[q])
    count = np.zeros(top + 2, np.int64)
    for q in range(nc):
        count[key[q] + 1] += 1
    for k in range(1, top + 2):
        count[k] += count[k - 1]
    keys = np.empty(nc, np.int64)
    sorted_dst = np.empty(nc, np.int64)
    for q in range(nc):
        pos = count[key[q]]
        count[key[q]] = pos + 1
        keys[pos] = key[q]
        sorted_dst[pos] = cand[q]
    return match_windows(src_desc, src_cls, src_idx, lo_u, hi_u, lo_v, hi_v, keys, sorted_dst,
                         dst_uv, dst_desc, nrows, ncols, cell_w, cell_h)


@njit(cache=True, nogil=True)
def subpixel(resp: NDArray[np.float32], rows: NDArray[np.int64], cols: NDArray[np.int64]
             ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Parabola vertex through the response at -1, 0, +1 in each axis (float64), 0 where the
    curvature is below 1e-9 in magnitude, clipped to +-0.5 (features._subpixel's numpy
    expressions, one pass instead of a dozen temporaries)."""
    m = rows.shape[0]
    du = np.empty(m)
    dv = np.empty(m)
    for i in range(m):
        r = rows[i]
        c = cols[i]
        x0 = np.float64(resp[r, c])
        left = np.float64(resp[r, c - 1])
        right = np.float64(resp[r, c + 1])
        top = np.float64(resp[r - 1, c])
        bot = np.float64(resp[r + 1, c])
        den_u = left - 2.0 * x0 + right
        den_v = top - 2.0 * x0 + bot
        a = 0.5 * (left - right) / den_u if abs(den_u) > 1e-9 else 0.0
        b = 0.5 * (top - bot) / den_v if abs(den_v) > 1e-9 else 0.0
        # np.clip: NaN stays NaN
        du[i] = -0.5 if a < -0.5 else (0.5 if a > 0.5 else a)
        dv[i] = -0.5 if b < -0.5 else (0.5 if b > 0.5 else b)
    return du, dv


@njit(cache=True, nogil=True)
def _lower_median(values: NDArray[np.float64], order: NDArray[np.int64], start: int, size: int,
                  buf: NDArray[np.float64]) -> float:
    """values[order[start + j]], j < size, sorted (NaN last, as np.sort / np.lexsort), at
    (size - 1) // 2; insertion sort for the usual small group."""
    for j in range(size):
        buf[j] = values[order[start + j]]
    if size > 24:
        part = buf[:size]
        part.sort()
        return part[(size - 1) // 2]
    for j in range(1, size):
        x = buf[j]
        i = j - 1
        # move x before every element it sorts before (x < y, or y NaN and x not)
        while i >= 0 and (x < buf[i] or (buf[i] != buf[i] and x == x)):
            buf[i + 1] = buf[i]
            i -= 1
        buf[i + 1] = x
    return buf[(size - 1) // 2]


@njit(cache=True, nogil=True)
def group_consistent(key: NDArray[np.int64], order: NDArray[np.int64],
                     fu: NDArray[np.float64], fv: NDArray[np.float64], dd: NDArray[np.float64],
                     flow_tol: float, disp_tol: float, min_group: int) -> NDArray[np.bool_]:
    """matching.neighbour_consistent's test: per key group the lower median of fu, fv and dd
    (the value at (size - 1) // 2 of the sorted group, NaN last as np.lexsort puts it); an
    element is kept when |fu - med| + |fv - med| <= flow_tol and |dd - med| <= disp_tol, or
    when its group has fewer than min_group elements. order: key's argsort (numpy's is faster
    than numba's)."""
    m = key.shape[0]
    ok = np.zeros(m, np.bool_)
    if m == 0:
        return ok
    buf = np.empty(m)
    start = 0
    while start < m:
        k = key[order[start]]
        end = start + 1
        while end < m and key[order[end]] == k:
            end += 1
        size = end - start
        mu = _lower_median(fu, order, start, size, buf)
        mv = _lower_median(fv, order, start, size, buf)
        md = _lower_median(dd, order, start, size, buf)
        small = size < min_group
        for j in range(start, end):
            e = order[j]
            ok[e] = ((abs(fu[e] - mu) + abs(fv[e] - mv) <= flow_tol)
                     and (abs(dd[e] - md) <= disp_tol)) or small
        start = end
    return ok


@njit(cache=True, nogil=True)
def _bilinear(img: NDArray[np.uint8], u: float, v: float) -> float:
    u0 = math.floor(u)
    v0 = math.floor(v)
    fu = u - u0
    fv = v - v0
    a = img[v0, u0] * (1.0 - fu) + img[v0, u0 + 1] * fu
    b = img[v0 + 1, u0] * (1.0 - fu) + img[v0 + 1, u0 + 1] * fu
    return a * (1.0 - fv) + b * fv


@njit(cache=True, nogil=True)
def _source_patch(src_img: NDArray[np.uint8], su: int, sv: int, half: int,
                  src: NDArray[np.float64], gu: NDArray[np.float64], gv: NDArray[np.float64]
                  ) -> tuple[float, float, float, float]:
    """The zero-mean source patch into src and its zero-mean central-difference gradients into
    gu, gv; returns the Lucas-Kanade normal matrix (aa, bb, cc) and its determinant."""
    side = 2 * half + 1
    npx = side * side
    mean = 0.0
    for a in range(side):
        for b in range(side):
            x = float(src_img[sv - half + a, su - half + b])
            src[a * side + b] = x
            mean += x
    mean /= npx
    for k in range(npx):
        src[k] -= mean
    mgu = 0.0
    mgv = 0.0
    for a in range(side):
        for b in range(side):
            r = sv - half + a
            c = su - half + b
            g1 = 0.5 * (float(src_img[r, c + 1]) - float(src_img[r, c - 1]))
            g2 = 0.5 * (float(src_img[r + 1, c]) - float(src_img[r - 1, c]))
            gu[a * side + b] = g1
            gv[a * side + b] = g2
            mgu += g1
            mgv += g2
    mgu /= npx
    mgv /= npx
    aa = 0.0
    bb = 0.0
    cc = 0.0
    for k in range(npx):
        gu[k] -= mgu
        gv[k] -= mgv
        aa += gu[k] * gu[k]
        bb += gu[k] * gv[k]
        cc += gv[k] * gv[k]
    return aa, bb, cc, aa * cc - bb * bb


@njit(cache=True, nogil=True)
def _refine_view(src: NDArray[np.float64], gu: NDArray[np.float64], gv: NDArray[np.float64],
                 aa: float, bb: float, cc: float, det: float, dst_img: NDArray[np.uint8],
                 du_i: int, dv_i: int, half: int, search: int, lk_steps: int, subpixel: bool,
                 reg: NDArray[np.float64], row_w: NDArray[np.float64],
                 row_ww: NDArray[np.float64], acc: NDArray[np.float64],
                 cost: NDArray[np.float64], t: NDArray[np.float64]
                 ) -> tuple[bool, float, float]:
    """One destination of one source patch (:func:`refine`): (ok, u, v)."""
    side = 2 * half + 1
    npx = side * side
    ns = 2 * search + 1
    span = side + ns - 1
    r0 = dv_i - search - half
    c0 = du_i - search - half
    for a in range(span):
        for b in range(span):
            reg[a, b] = float(dst_img[r0 + a, c0 + b])
    # sum and sum of squares of each shifted window: integers far below 2^53, so box
    # sums give the very same doubles as the per-pixel loops did
    for a in range(span):
        for sx in range(ns):
            t1 = 0.0
            t2 = 0.0
            for b in range(side):
                x = reg[a, sx + b]
                t1 += x
                t2 += x * x
            row_w[a, sx] = t1
            row_ww[a, sx] = t2
    for sy in range(ns):
        # the cross term is not exact: each shift's sum keeps the (a, b) order, the
        # shifts only run side by side
        if ns == 7:
            # the default +-3 search: seven independent sums in registers
            q0 = q1 = q2 = q3 = q4 = q5 = q6 = 0.0
            for a in range(side):
                ra = reg[sy + a]
                for b in range(side):
                    wv = src[a * side + b]
                    q0 += ra[b] * wv
                    q1 += ra[b + 1] * wv
                    q2 += ra[b + 2] * wv
                    q3 += ra[b + 3] * wv
                    q4 += ra[b + 4] * wv
                    q5 += ra[b + 5] * wv
                    q6 += ra[b + 6] * wv
            acc[0] = q0
            acc[1] = q1
            acc[2] = q2
            acc[3] = q3
            acc[4] = q4
            acc[5] = q5
            acc[6] = q6
        else:
            for sx in range(ns):
                acc[sx] = 0.0
            for a in range(side):
                ra = reg[sy + a]
                for b in range(side):
                    wv = src[a * side + b]
                    for sx in range(ns):
                        acc[sx] += ra[sx + b] * wv
        for sx in range(ns):
            s_w = 0.0
            s_ww = 0.0
            for a in range(side):
                s_w += row_w[sy + a, sx]
                s_ww += row_ww[sy + a, sx]
            cost[sy, sx] = s_ww - s_w * s_w / npx - 2.0 * acc[sx]
    bv = 0
    bu = 0
    bc = cost[0, 0]
    for sy in range(ns):
        for sx in range(ns):
            if cost[sy, sx] < bc:
                bc = cost[sy, sx]
                bv = sy
                bu = sx
    if bu == 0 or bu == ns - 1 or bv == 0 or bv == ns - 1:
        return False, 0.0, 0.0
    c0_ = cost[bv, bu]
    cl = cost[bv, bu - 1]
    cr = cost[bv, bu + 1]
    ct = cost[bv - 1, bu]
    cb = cost[bv + 1, bu]
    den_u = cl - 2 * c0_ + cr
    den_v = ct - 2 * c0_ + cb
    off_u = 0.0
    off_v = 0.0
    if subpixel:
        if den_u > 1e-6:
            off_u = min(max(0.5 * (cl - cr) / den_u, -0.5), 0.5)
        if den_v > 1e-6:
            off_v = min(max(0.5 * (ct - cb) / den_v, -0.5), 0.5)
    pu = du_i + (bu - search) + off_u
    pv = dv_i + (bv - search) + off_v
    if subpixel and lk_steps > 0 and det > 1e-6 * max(aa * cc, 1e-12):
        for _ in range(lk_steps):
            tm = 0.0
            for a in range(side):
                for b in range(side):
                    x = _bilinear(dst_img, pu + (b - half), pv + (a - half))
                    t[a * side + b] = x
                    tm += x
            tm /= npx
            eu = 0.0
            ev = 0.0
            for k in range(npx):
                r = src[k] - (t[k] - tm)
                eu += gu[k] * r
                ev += gv[k] * r
            st_u = (cc * eu - bb * ev) / det
            st_v = (aa * ev - bb * eu) / det
            if (math.isfinite(st_u) and math.isfinite(st_v) and abs(st_u) < 1.0
                    and abs(st_v) < 1.0):
                pu += st_u
                pv += st_v
    return True, pu, pv


@njit(cache=True, nogil=True)
def refine_views(src_img: NDArray[np.uint8], src_uv: NDArray[np.int64],
                 dst_imgs: tuple[NDArray[np.uint8], ...], dst_uvs: tuple[NDArray[np.float64], ...],
                 half: int, search: int, lk_steps: int, subpixel: bool
                 ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Zero-mean SSD of the (2 half + 1)^2 source patch over +-search integer shifts, parabola
    vertex, then lk_steps Lucas-Kanade steps with the source patch's gradients (refine.py),
    in every destination image: the source patch and its gradients are computed once per
    match for all of them. dst_uvs[v] (m, 2) px in dst_imgs[v]; returns (V, m, 2) positions
    and (V, m) ok flags."""
    m = src_uv.shape[0]
    nv = len(dst_imgs)
    out = np.empty((nv, m, 2))
    ok = np.zeros((nv, m), np.bool_)
    for v in range(nv):
        out[v] = dst_uvs[v]
    hs, ws = src_img.shape
    margin = half + search + 2 * lk_steps + 2
    side = 2 * half + 1
    npx = side * side
    ns = 2 * search + 1
    span = side + ns - 1
    src = np.empty(npx)
    gu = np.empty(npx)
    gv = np.empty(npx)
    t = np.empty(npx)
    cost = np.empty((ns, ns))
    # the destination's search region as floats, and its per-shift window sums
    reg = np.empty((span, span))
    row_w = np.empty((span, ns))
    row_ww = np.empty((span, ns))
    acc = np.empty(ns)
    for i in range(m):
        su = src_uv[i, 0]
        sv = src_uv[i, 1]
        if not (margin <= su < ws - margin and margin <= sv < hs - margin):
            continue
        patch = False
        aa = bb = cc = det = 0.0
        for v in range(nv):
            h, w = dst_imgs[v].shape
            du_i = int(np.rint(dst_uvs[v][i, 0]))
            dv_i = int(np.rint(dst_uvs[v][i, 1]))
            if not (margin <= du_i < w - margin and margin <= dv_i < h - margin):
                continue
            if not patch:
                aa, bb, cc, det = _source_patch(src_img, su, sv, half, src, gu, gv)
                patch = True
            good, pu, pv = _refine_view(src, gu, gv, aa, bb, cc, det, dst_imgs[v], du_i, dv_i,
                                        half, search, lk_steps, subpixel, reg, row_w, row_ww,
                                        acc, cost, t)
            if good:
                ok[v, i] = True
                out[v, i, 0] = pu
                out[v, i, 1] = pv
    return out, ok


@njit(cache=True, nogil=True)
def refine(src_img: NDArray[np.uint8], src_uv: NDArray[np.int64], dst_img: NDArray[np.uint8],
           dst_uv: NDArray[np.float64], half: int, search: int, lk_steps: int,
           subpixel: bool) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """:func:`refine_views` into one destination image."""
    out, ok = refine_views(src_img, src_uv, (dst_img,), (dst_uv,), half, search, lk_steps,
                           subpixel)
    return out[0], ok[0]


@njit(cache=True, nogil=True)
def _rotate_into(wx: float, wy: float, wz: float, R: NDArray[np.float64],
                 K: NDArray[np.float64], E: NDArray[np.float64]) -> None:
    """R <- exp([w]x) @ R in place (K, E: 3x3 scratch), without temporaries or BLAS calls.
    The matrix products are the fused multiply-add chains (k in order) that OpenBLAS's dgemm
    computes for them here: bit-equal to the np.dot version on x86-64 with FMA, checked in
    test_kernels.py."""
    _so3_exp_into(wx, wy, wz, K, E)
    for j in range(3):
        r0 = R[0, j]
        r1 = R[1, j]
        r2 = R[2, j]
        for i in range(3):
            R[i, j] = _fma(E[i, 2], r2, _fma(E[i, 1], r1, E[i, 0] * r0))


@njit(cache=True, nogil=True)
def _left_rotate(wx: float, wy: float, wz: float, R: NDArray[np.float64]
                 ) -> NDArray[np.float64]:
    """exp([w]x) @ R as a new array (:func:`_rotate_into`)."""
    out = R.copy()
    _rotate_into(wx, wy, wz, out, np.empty((3, 3)), np.empty((3, 3)))
    return out


@njit(cache=True, nogil=True)
def _so3_exp_into(wx: float, wy: float, wz: float, K: NDArray[np.float64],
                  E: NDArray[np.float64]) -> None:
    """E <- exp of the rotation vector w: I + a K + b (K K), K = [w]x (Rodrigues; the
    element-wise sums in numpy's order; K is scratch)."""
    th = math.sqrt(wx * wx + wy * wy + wz * wz)
    if th < 1e-8:
        a = 1.0
        b = 0.5
    else:
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / (th * th)
    K[0, 0] = 0.0
    K[0, 1] = -wz
    K[0, 2] = wy
    K[1, 0] = wz
    K[1, 1] = 0.0
    K[1, 2] = -wx
    K[2, 0] = -wy
    K[2, 1] = wx
    K[2, 2] = 0.0
    for i in range(3):
        for j in range(3):
            kk = _fma(K[i, 2], K[2, j], _fma(K[i, 1], K[1, j], K[i, 0] * K[0, j]))
            E[i, j] = ((1.0 if i == j else 0.0) + a * K[i, j]) + b * kk


@njit(cache=True, nogil=True)
def _solve6(M: NDArray[np.float64], x: NDArray[np.float64]) -> tuple[NDArray[np.float64], bool]:
    """Gaussian elimination with partial pivoting on a 6x6 system, in place: M is destroyed,
    x becomes the solution (returned too)."""
    n = 6
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(M[i, k]) > abs(M[p, k]):
                p = i
        if abs(M[p, k]) < 1e-300:
            return x, False
        if p != k:
            for j in range(n):
                tmp = M[k, j]
                M[k, j] = M[p, j]
                M[p, j] = tmp
            tmp = x[k]
            x[k] = x[p]
            x[p] = tmp
        for i in range(k + 1, n):
            fct = M[i, k] / M[k, k]
            for j in range(k, n):
                M[i, j] -= fct * M[k, j]
            x[i] -= fct * x[k]
    for k in range(n - 1, -1, -1):
        s = x[k]
        for j in range(k + 1, n):
            s -= M[k, j] * x[j]
        x[k] = s / M[k, k]
    return x, True


@njit(cache=True, nogil=True)
def inlier_mask(f: float, cu: float, cv: float, base: float, X: NDArray[np.float64],
                obs: NDArray[np.float64], R: NDArray[np.float64], t: NDArray[np.float64],
                thr2: float) -> NDArray[np.bool_]:
    """Points X (n, 3) whose summed squared (u_l, v_l, u_r, v_r) residual after (R, t) is
    below thr2, px^2; a point at or behind z = 1 mm never is (motion._residual_sq < thr2,
    without its (1, n, 4) temporaries). Not shared with ransac_hypotheses's inlier count,
    which multiplies by 1 / z where this divides by z: each keeps the rounding of the numpy
    code it replaced, so the output stays bit-identical."""
    n = X.shape[0]
    out = np.zeros(n, np.bool_)
    for i in range(n):
        px = R[0, 0] * X[i, 0] + R[0, 1] * X[i, 1] + R[0, 2] * X[i, 2] + t[0]
        py = R[1, 0] * X[i, 0] + R[1, 1] * X[i, 1] + R[1, 2] * X[i, 2] + t[1]
        pz = R[2, 0] * X[i, 0] + R[2, 1] * X[i, 1] + R[2, 2] * X[i, 2] + t[2]
        if pz <= _MIN_Z_M:
            continue
        d0 = obs[i, 0] - (f * px / pz + cu)
        d1 = obs[i, 1] - (f * py / pz + cv)
        d2 = obs[i, 2] - (f * (px - base) / pz + cu)
        d3 = obs[i, 3] - (f * py / pz + cv)
        out[i] = d0 * d0 + d1 * d1 + d2 * d2 + d3 * d3 < thr2
    return out


@njit(cache=True, nogil=True)
def gauss_newton_one(f: float, cu: float, cv: float, base: float, X: NDArray[np.float64],
                     obs: NDArray[np.float64], w: NDArray[np.float64], R0: NDArray[np.float64],
                     t0: NDArray[np.float64], iters: int
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Gauss-Newton on the weighted (u_l, v_l, u_r, v_r) residual of points X (n, 3) moved by
    (R, t), left perturbation R <- exp(dw) R, t <- t + dt (motion.gauss_newton, one system)."""
    R = R0.copy()
    t = t0.copy()
    n = X.shape[0]
    wmax2 = 0.0
    for i in range(n):
        wmax2 = max(wmax2, w[i] * w[i])
    damp = 1e-9 * (1.0 + wmax2)
    J = np.empty((4, 6))
    # work arrays reused across iterations (the solve consumes them in place)
    JtJ = np.empty((6, 6))
    Jtr = np.empty(6)
    K = np.empty((3, 3))
    E = np.empty((3, 3))
    for _ in range(iters):
        for a in range(6):
            Jtr[a] = 0.0
            for b in range(6):
                JtJ[a, b] = 0.0
        for i in range(n):
            qx = R[0, 0] * X[i, 0] + R[0, 1] * X[i, 1] + R[0, 2] * X[i, 2]
            qy = R[1, 0] * X[i, 0] + R[1, 1] * X[i, 1] + R[1, 2] * X[i, 2]
            qz = R[2, 0] * X[i, 0] + R[2, 1] * X[i, 1] + R[2, 2] * X[i, 2]
            px = qx + t[0]
            py = qy + t[1]
            z = max(qz + t[2], _MIN_Z_M)
            iz = 1.0 / z
            r0 = obs[i, 0] - (f * px * iz + cu)
            r1 = obs[i, 1] - (f * py * iz + cv)
            r2 = obs[i, 2] - (f * (px - base) * iz + cu)
            r3 = obs[i, 3] - (f * py * iz + cv)
            # A (4x3) d(pixels)/dP; rows 0..3
            a00 = f * iz
            a02 = -f * px * iz * iz
            a12 = -f * py * iz * iz
            a22 = -f * (px - base) * iz * iz
            # dP/dw = -[q]x, dP/dt = I
            # -[q]x = [[0, qz, -qy], [-qz, 0, qx], [qy, -qx, 0]]
            for row in range(4):
                if row == 0:
                    ax, ay, az = a00, 0.0, a02
                elif row == 2:
                    ax, ay, az = a00, 0.0, a22
                else:
                    ax, ay, az = 0.0, a00, a12
                J[row, 0] = ay * (-qz) + az * qy
                J[row, 1] = ax * qz + az * (-qx)
                J[row, 2] = ax * (-qy) + ay * qx
                J[row, 3] = ax
                J[row, 4] = ay
                J[row, 5] = az
            wi = w[i]
            w2 = wi * wi
            rr = (r0, r1, r2, r3)
            for row in range(4):
                for a in range(6):
                    ja = J[row, a] * w2
                    Jtr[a] += ja * rr[row]
                    for b in range(a, 6):
                        JtJ[a, b] += ja * J[row, b]
        for a in range(6):
            JtJ[a, a] += damp
            for b in range(a):
                JtJ[a, b] = JtJ[b, a]
        step, good = _solve6(JtJ, Jtr)
        if not good:
            break
        big = 0.0
        for a in range(6):
            if not math.isfinite(step[a]):
                step[a] = 0.0
            big = max(big, abs(step[a]))
        _rotate_into(step[0], step[1], step[2], R, K, E)
        t[0] += step[3]
        t[1] += step[4]
        t[2] += step[5]
        if big < 1e-8:
            break
    return R, t


@njit(cache=True, nogil=True)
def ransac_hypotheses(f: float, cu: float, cv: float, base: float, X: NDArray[np.float64],
                      obs: NDArray[np.float64], w: NDArray[np.float64],
                      draws: NDArray[np.int64], R0: NDArray[np.float64],
                      t0: NDArray[np.float64], iters: int, thr2: float
                      ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Per draw: Gauss-Newton on its 3 points from (R0[h], t0[h]), then the number of all n
    points whose summed squared stereo residual is below thr2 (-1 for a non-finite solve)."""
    h = draws.shape[0]
    n = X.shape[0]
    counts = np.zeros(h, np.int64)
    Rs = np.empty((h, 3, 3))
    ts = np.empty((h, 3))
    Xd = np.empty((3, 3))
    od = np.empty((3, 4))
    wd = np.empty(3)
    for k in range(h):
        for j in range(3):
            d = draws[k, j]
            Xd[j] = X[d]
            od[j] = obs[d]
            wd[j] = w[d]
        R, t = gauss_newton_one(f, cu, cv, base, Xd, od, wd, R0[k], t0[k], iters)
        Rs[k] = R
        ts[k] = t
        finite = True
        for a in range(3):
            if not math.isfinite(t[a]):
                finite = False
            for b in range(3):
                if not math.isfinite(R[a, b]):
                    finite = False
        if not finite:
            counts[k] = -1
            continue
        c = 0
        for i in range(n):
            px = R[0, 0] * X[i, 0] + R[0, 1] * X[i, 1] + R[0, 2] * X[i, 2] + t[0]
            py = R[1, 0] * X[i, 0] + R[1, 1] * X[i, 1] + R[1, 2] * X[i, 2] + t[1]
            pz = R[2, 0] * X[i, 0] + R[2, 1] * X[i, 1] + R[2, 2] * X[i, 2] + t[2]
            if pz <= _MIN_Z_M:
                continue
            iz = 1.0 / pz
            e0 = obs[i, 0] - (f * px * iz + cu)
            e1 = obs[i, 1] - (f * py * iz + cv)
            e2 = obs[i, 2] - (f * (px - base) * iz + cu)
            e3 = obs[i, 3] - (f * py * iz + cv)
            if e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3 < thr2:
                c += 1
        counts[k] = c
    return counts, Rs, ts


def warm_up() -> None:
    """Compile (or load from the cache) every kernel on tiny inputs."""
    img = np.zeros((40, 40), np.uint8)
    img[::3, ::2] = 200
    resp = img.astype(np.float32) - 100.0
    rows, cols, _ = nms(resp, 2, 10.0, 8)
    offs = np.zeros((2, 2), np.int64)
    desc = sobel_descriptors(img.astype(np.int16), img.astype(np.int16), rows, cols, offs)
    idx = np.arange(len(rows), dtype=np.int64)
    uv = np.stack([cols, rows], axis=1)
    z = np.zeros(len(rows), np.int64)
    match_windows_grid(desc, z, idx, uv[:, 0] - 2, uv[:, 0] + 2, uv[:, 1] - 2, uv[:, 1] + 2,
                       idx, uv, z, desc, 8, 8)
    subpixel(resp, rows, cols)
    fl = np.linspace(-1.0, 1.0, len(rows))
    gk = rows // 8
    group_consistent(gk, np.argsort(gk), fl, fl, fl, 1.0, 1.0, 3)
    pts = np.array([[20, 20]], np.int64)
    refine_views(img, pts, (img, img, img), (pts.astype(np.float64),) * 3, 3, 3, 1, True)
    X = np.array([[0.0, 0.0, 5.0], [1.0, 0.0, 6.0], [0.0, 1.0, 7.0]])
    obs = np.zeros((3, 4))
    draws = np.array([[0, 1, 2]], np.int64)
    ransac_hypotheses(500.0, 300.0, 200.0, 0.12, X, obs, np.ones(3), draws,
                      np.eye(3)[None].copy(), np.zeros((1, 3)), 2, 4.0)
    inlier_mask(500.0, 300.0, 200.0, 0.12, X, obs, np.eye(3), np.zeros(3), 4.0)
    gauss_newton_one(500.0, 300.0, 200.0, 0.12, X, obs, np.ones(3), np.eye(3), np.zeros(3), 1)
    from mario_vo.window import warm_up as warm_up_window

    warm_up_window()
