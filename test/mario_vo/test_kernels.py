"""The compiled kernels against plain-numpy references on random inputs: a speed-up must not
change a single output (values, dtype and order)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mario_vo import kernels


def _ref_nms(resp: np.ndarray, n: int, tau: float, border: int
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The definition: a pixel of the block grid is a maximum if > tau and no pixel of its
    (2n+1)^2 window is larger (NaN never is), a minimum likewise; minima first, each in
    libviso2's block order (blocks row-major, pixels row-major within a block)."""
    h, w = resp.shape
    step = n + 1
    found: dict[bool, list[tuple[int, int]]] = {False: [], True: []}
    for r0 in range(border, h - border, step):
        for c0 in range(border, w - border, step):
            for r in range(r0, min(r0 + step, h - border)):
                for c in range(c0, min(c0 + step, w - border)):
                    x = resp[r, c]
                    win = resp[r - n:r + n + 1, c - n:c + n + 1]
                    if x > tau and not np.any(win > x):
                        found[True].append((r, c))
                    if x < -tau and not np.any(win < x):
                        found[False].append((r, c))
    pts = found[False] + found[True]
    rows = np.array([p[0] for p in pts], np.int64)
    cols = np.array([p[1] for p in pts], np.int64)
    flag = np.array([False] * len(found[False]) + [True] * len(found[True]), np.bool_)
    return rows, cols, flag


def _responses(rng: np.random.Generator, shape: tuple[int, int], kind: str) -> np.ndarray:
    if kind == "plateaus":
        # few levels: ties inside blocks and across block edges everywhere
        return rng.integers(-4, 5, shape).astype(np.float32) * 20.0
    if kind == "nan":
        resp = rng.normal(0.0, 60.0, shape).astype(np.float32)
        resp[rng.random(shape) < 0.05] = np.nan
        return resp
    # integer-valued like the filter responses of a uint8 image (occasional ties)
    return np.round(rng.normal(0.0, 60.0, shape)).astype(np.float32)


@pytest.mark.parametrize("kind", ["filter", "plateaus", "nan"])
@pytest.mark.parametrize(("n", "border"), [(1, 1), (2, 4), (3, 8), (3, 3), (4, 8)])
def test_nms_matches_the_window_definition(kind: str, n: int, border: int) -> None:
    rng = np.random.default_rng([ord(kind[0]), n, border])
    for shape in ((37, 53), (60, 45), (2 * border + 3, 2 * border + 1)):
        resp = _responses(rng, shape, kind)
        for tau in (25.0, 0.0):
            got = kernels.nms(resp, n, tau, border)
            want = _ref_nms(resp, n, tau, border)
            for g, e in zip(got, want, strict=True):
                assert g.dtype == e.dtype
                np.testing.assert_array_equal(g, e)
            # the per-candidate block scan (kept for windows leaving the image) agrees too
            for g, e in zip(kernels._nms_blocks(resp, n, tau, border), want, strict=True):
                np.testing.assert_array_equal(g, e)


def test_nms_of_an_image_without_room_for_a_block_is_empty() -> None:
    for shape in ((16, 40), (40, 16), (10, 10)):
        rows, cols, flag = kernels.nms(np.ones(shape, np.float32) * 99, 3, 1.0, 8)
        assert len(rows) == len(cols) == len(flag) == 0


def _ref_refine(src_img: np.ndarray, src_uv: np.ndarray, dst_img: np.ndarray,
                dst_uv: np.ndarray, half: int, search: int, lk_steps: int, subpixel: bool
                ) -> tuple[np.ndarray, np.ndarray]:
    """kernels.refine in numpy: zero-mean SSD over the integer shifts (sequential sums where
    the order rounds: np.cumsum), parabola vertex, Lucas-Kanade steps."""
    def seq(x: np.ndarray) -> float:
        return float(np.cumsum(x.ravel())[-1])

    out = dst_uv.astype(np.float64).copy()
    ok = np.zeros(len(src_uv), bool)
    h, w = dst_img.shape
    hs, ws = src_img.shape
    margin = half + search + 2 * lk_steps + 2
    side = 2 * half + 1
    npx = side * side
    ns = 2 * search + 1
    for i, ((su, sv), (fu, fv)) in enumerate(zip(src_uv, dst_uv, strict=True)):
        du, dv = int(np.rint(fu)), int(np.rint(fv))
        if not (margin <= du < w - margin and margin <= dv < h - margin
                and margin <= su < ws - margin and margin <= sv < hs - margin):
            continue
        src = src_img[sv - half:sv + half + 1, su - half:su + half + 1].astype(np.float64)
        src = (src - seq(src) / npx).ravel()
        cost = np.empty((ns, ns))
        for sy in range(ns):
            for sx in range(ns):
                r0, c0 = dv - search + sy - half, du - search + sx - half
                x = dst_img[r0:r0 + side, c0:c0 + side].astype(np.float64).ravel()
                s_w, s_ww = x.sum(), (x * x).sum()     # integers: exact in any order
                cost[sy, sx] = s_ww - s_w * s_w / npx - 2.0 * seq(x * src)
        bv, bu = np.unravel_index(np.argmin(cost), cost.shape)
        if bu in (0, ns - 1) or bv in (0, ns - 1):
            continue
        c, cl, cr = cost[bv, bu], cost[bv, bu - 1], cost[bv, bu + 1]
        ct, cb = cost[bv - 1, bu], cost[bv + 1, bu]
        den_u, den_v = cl - 2 * c + cr, ct - 2 * c + cb
        off_u = min(max(0.5 * (cl - cr) / den_u, -0.5), 0.5) if subpixel and den_u > 1e-6 else 0
        off_v = min(max(0.5 * (ct - cb) / den_v, -0.5), 0.5) if subpixel and den_v > 1e-6 else 0
        pu, pv = du + (bu - search) + off_u, dv + (bv - search) + off_v
        ok[i] = True
        if subpixel and lk_steps > 0:
            img = src_img.astype(np.float64)
            rs, cs = slice(sv - half, sv + half + 1), slice(su - half, su + half + 1)
            gu = (0.5 * (img[rs, su - half + 1:su + half + 2] - img[rs, su - half - 1:su + half])
                  ).ravel()
            gv = (0.5 * (img[sv - half + 1:sv + half + 2, cs] - img[sv - half - 1:sv + half, cs])
                  ).ravel()
            gu, gv = gu - seq(gu) / npx, gv - seq(gv) / npx
            aa, bb, cc = seq(gu * gu), seq(gu * gv), seq(gv * gv)
            det = aa * cc - bb * bb
            if det > 1e-6 * max(aa * cc, 1e-12):
                d = dst_img.astype(np.float64)
                for _ in range(lk_steps):
                    uu = pu + np.arange(-half, half + 1)[None, :].repeat(side, 0)
                    vv = pv + np.arange(-half, half + 1)[:, None].repeat(side, 1)
                    u0, v0 = np.floor(uu).astype(int), np.floor(vv).astype(int)
                    a_u, a_v = uu - u0, vv - v0
                    top = d[v0, u0] * (1.0 - a_u) + d[v0, u0 + 1] * a_u
                    bot = d[v0 + 1, u0] * (1.0 - a_u) + d[v0 + 1, u0 + 1] * a_u
                    t = (top * (1.0 - a_v) + bot * a_v).ravel()
                    r = src - (t - seq(t) / npx)
                    eu, ev = seq(gu * r), seq(gv * r)
                    st_u, st_v = (cc * eu - bb * ev) / det, (aa * ev - bb * eu) / det
                    if np.isfinite(st_u) and np.isfinite(st_v) and abs(st_u) < 1 and abs(st_v) < 1:
                        pu += st_u
                        pv += st_v
        out[i] = pu, pv
    return out, ok


@pytest.mark.parametrize(("half", "search", "lk", "subpixel"),
                         [(3, 3, 1, True), (3, 3, 0, True), (3, 3, 1, False), (2, 2, 2, True),
                          (3, 4, 1, True)])
def test_refine_matches_the_numpy_reference(half: int, search: int, lk: int,
                                            subpixel: bool) -> None:
    rng = np.random.default_rng([half, search, lk])
    import cv2

    src = np.clip(cv2.GaussianBlur(rng.normal(128, 60, (70, 90)), (0, 0), 1.5), 0, 255
                  ).astype(np.uint8)
    dst = np.roll(src, (1, 2), axis=(0, 1))
    dst = np.clip(dst.astype(int) + rng.integers(-3, 4, dst.shape), 0, 255).astype(np.uint8)
    flat = np.full_like(src, 90)              # flat patches: equal costs, minimum on a border
    m = 40
    src_uv = np.column_stack([rng.integers(0, 90, m), rng.integers(0, 70, m)]).astype(np.int64)
    dst_uv = src_uv + np.array([2.0, 1.0]) + rng.uniform(-1.4, 1.4, (m, 2))
    for d in (dst, flat):
        got = kernels.refine(src, src_uv, d, dst_uv, half, search, lk, subpixel)
        want = _ref_refine(src, src_uv, d, dst_uv, half, search, lk, subpixel)
        assert got[1].any() or d is flat
        np.testing.assert_array_equal(got[1], want[1])
        np.testing.assert_array_equal(got[0], want[0])
    # several destinations at once (the source patch computed once): each view as alone,
    # with the positions of the other views out of the image in some matches
    far = dst_uv.copy()
    far[::3] = -50.0
    views = (dst, flat, dst)
    uvs = (dst_uv, dst_uv + 0.3, far)
    out, ok = kernels.refine_views(src, src_uv, views, uvs, half, search, lk, subpixel)
    for v in range(3):
        want = _ref_refine(src, src_uv, views[v], uvs[v], half, search, lk, subpixel)
        np.testing.assert_array_equal(ok[v], want[1])
        np.testing.assert_array_equal(out[v], want[0])


def _ref_match_windows(src_desc: np.ndarray, src_cls: np.ndarray, src_idx: np.ndarray,
                       lo_u: np.ndarray, hi_u: np.ndarray, lo_v: np.ndarray, hi_v: np.ndarray,
                       dst_uv: np.ndarray, dst_cls: np.ndarray, dst_desc: np.ndarray,
                       cand: np.ndarray, order_key: np.ndarray) -> np.ndarray:
    """Brute force: among the destinations of the source's class inside its window, the first
    minimum SAD in key order (class, grid row, grid column; stable)."""
    order = cand[np.argsort(order_key, kind="stable")]
    out = np.full(len(src_idx), -1, np.int64)
    for i, s in enumerate(src_idx):
        u, v = dst_uv[order, 0], dst_uv[order, 1]
        inside = order[(dst_cls[order] == src_cls[s]) & (u >= lo_u[i]) & (u <= hi_u[i])
                       & (v >= lo_v[i]) & (v <= hi_v[i])]
        if len(inside):
            sad = np.abs(dst_desc[inside].astype(np.int64) - src_desc[s].astype(np.int64)
                         ).sum(axis=1)
            out[i] = inside[np.argmin(sad)]
    return out


def test_match_windows_matches_brute_force() -> None:
    from mario_vo.features import Features
    from mario_vo.matching import match_windows

    rng = np.random.default_rng(7)

    def feats(k: int) -> Features:
        uv = np.column_stack([rng.integers(0, 120, k), rng.integers(0, 50, k)]).astype(np.int64)
        # few descriptor levels: SAD ties are common, so the tie order is checked
        desc = rng.integers(-2, 3, (k, 32)).astype(np.int16)
        return Features(uv=uv.astype(np.float64), cls=rng.integers(0, 4, k).astype(np.int64),
                        response=np.ones(k, np.float32), desc=desc, grid_uv=uv)

    for trial in range(6):
        src, dst = feats(300), feats(350)
        idx = rng.permutation(300)[:200].astype(np.int64)
        cu, cv = src.grid_uv[idx, 0], src.grid_uv[idx, 1]
        ru = rng.integers(0, 30, len(idx))
        rv = rng.integers(0, 6, len(idx))
        lo_u, hi_u, lo_v, hi_v = cu - ru, cu + ru // (1 + trial % 2), cv - rv, cv + rv
        hi_u[:5] = lo_u[:5] - 1                      # empty windows
        cell_w, cell_h = (8, 3) if trial % 2 else (25, 8)
        dst_idx = None if trial < 3 else np.sort(rng.permutation(350)[:200]).astype(np.int64)
        got = match_windows(src, idx, dst, lo_u, hi_u, lo_v, hi_v, cell_w, cell_h,
                            dst_idx=dst_idx)
        cand = np.arange(350, dtype=np.int64) if dst_idx is None else dst_idx
        d_uv = dst.grid_uv[cand]
        ncols = int(d_uv[:, 0].max()) // cell_w + 2
        nrows = int(d_uv[:, 1].max()) // cell_h + 2
        key = (dst.cls[cand] * nrows + d_uv[:, 1] // cell_h) * ncols + d_uv[:, 0] // cell_w
        want = _ref_match_windows(src.desc, src.cls, idx, lo_u, hi_u, lo_v, hi_v, dst.grid_uv,
                                  dst.cls, dst.desc, cand, key)
        assert (want >= 0).sum() > 50
        np.testing.assert_array_equal(got, want)


def test_sobel_descriptors_equal_the_descriptors_of_the_scaled_sobel_images() -> None:
    """Scaling only the sampled pixels gives what scaling the whole image gave: floor(x / 16)
    clipped to int8's range (negative responses and saturation included)."""
    import cv2

    from mario_vo.features import _OFFSETS, BORDER_PX, sobel_images

    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (60, 90)).astype(np.uint8)
    img[20:40, 30:60] = 255  # a hard edge: responses beyond +-127 * 16 saturate
    rows = rng.integers(BORDER_PX, 60 - BORDER_PX, 200).astype(np.int64)
    cols = rng.integers(BORDER_PX, 90 - BORDER_PX, 200).astype(np.int64)
    du, dv = sobel_images(img)
    want = kernels.descriptors(du, dv, rows, cols, _OFFSETS)
    got = kernels.sobel_descriptors(cv2.Sobel(img, cv2.CV_16S, 1, 0, ksize=5),
                                    cv2.Sobel(img, cv2.CV_16S, 0, 1, ksize=5), rows, cols,
                                    _OFFSETS)
    assert got.dtype == want.dtype == np.int16
    assert (want == 127).any() and (want == -128).any() and (want < 0).mean() > 0.3
    np.testing.assert_array_equal(got, want)


def test_inlier_mask_matches_the_numpy_residual() -> None:
    """The compiled inlier test against motion._residual_sq: the same points pass, points
    behind the camera never do, on random motions and thresholds near typical residuals."""
    from mario_vo.camera import StereoCamera
    from mario_vo.geometry import so3_exp
    from mario_vo.motion import _predict, _residual_sq

    cam = StereoCamera.zed_vga()
    rng = np.random.default_rng(11)
    for _ in range(20):
        X = np.column_stack([rng.uniform(-4, 4, 400), rng.uniform(-2, 2, 400),
                             rng.uniform(-1, 20, 400)])       # some behind the camera
        R = so3_exp(rng.normal(0, 0.05, (1, 3)))
        t = rng.normal(0, 0.2, (1, 3))
        obs = _predict(cam, R, t, X[None])[1][0] + rng.normal(0, 1.5, (400, 4))
        thr2 = float(rng.uniform(4, 16))
        want = _residual_sq(cam, R, t, X, obs)[0] < thr2
        got = kernels.inlier_mask(cam.f_px, cam.cu_px, cam.cv_px, cam.baseline_m, X, obs,
                                  np.ascontiguousarray(R[0]), np.ascontiguousarray(t[0]), thr2)
        behind = (X @ R[0].T + t[0])[:, 2] <= 1e-3
        assert behind.any() and 50 < want.sum() < 350 and not got[behind].any()
        np.testing.assert_array_equal(got, want)


def test_subpixel_matches_the_numpy_expressions() -> None:
    rng = np.random.default_rng(3)
    resp = np.round(rng.normal(0, 40, (50, 60))).astype(np.float32)
    resp[10:20, 10:20] = 7.0                   # flat: zero curvature
    resp[30, 5:55] = np.linspace(-80, 80, 50)  # straight ridge: vertex off the clip range
    rows = rng.integers(1, 49, 500).astype(np.int64)
    cols = rng.integers(1, 59, 500).astype(np.int64)
    rows[:50], cols[:50] = rng.integers(10, 20, 50), rng.integers(10, 20, 50)
    rows[50:100], cols[50:100] = 30, rng.integers(6, 54, 50)
    c = resp[rows, cols].astype(np.float64)
    left, right = resp[rows, cols - 1].astype(np.float64), resp[rows, cols + 1].astype(np.float64)
    t, b = resp[rows - 1, cols].astype(np.float64), resp[rows + 1, cols].astype(np.float64)
    den_u, den_v = left - 2.0 * c + right, t - 2.0 * c + b
    with np.errstate(divide="ignore", invalid="ignore"):
        du = np.clip(np.where(np.abs(den_u) > 1e-9, 0.5 * (left - right) / den_u, 0.0), -.5, .5)
        dv = np.clip(np.where(np.abs(den_v) > 1e-9, 0.5 * (t - b) / den_v, 0.0), -.5, .5)
    got_u, got_v = kernels.subpixel(resp, rows, cols)
    np.testing.assert_array_equal(got_u, du)
    np.testing.assert_array_equal(got_v, dv)


def test_group_consistent_matches_the_numpy_group_medians() -> None:
    from mario_vo.matching import _group_median

    rng = np.random.default_rng(11)
    for m, per in ((0, 1), (1, 1), (5, 2), (400, 6), (400, 60)):
        key = rng.integers(0, max(1, m // per), m).astype(np.int64) * 100_003
        # coarse values: ties (and -0.0 / 0.0) inside groups
        fu = np.round(rng.normal(0, 2, m) * 2) / 2
        fv = np.round(rng.normal(0, 2, m) * 2) / 2
        dd = np.round(rng.normal(0, 1, m) * 4) / 4
        fu[fu == 0] *= -1.0 if m % 2 else 1.0
        if per == 60:
            fv[rng.random(m) < 0.1] = np.nan      # NaN sorts last, as in np.lexsort
        for tol_f, tol_d, min_group in ((1.0, 0.5, 3), (0.0, 0.0, 1), (3.0, 2.0, 8)):
            want = np.zeros(0, bool)
            if m:
                mu, mv, md = (_group_median(key, x) for x in (fu, fv, dd))
                _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
                want = ((np.abs(fu - mu) + np.abs(fv - mv) <= tol_f) & (np.abs(dd - md) <= tol_d)
                        ) | (counts[inverse] < min_group)
            got = kernels.group_consistent(key, np.argsort(key, kind="stable"), fu, fv, dd,
                                           tol_f, tol_d, min_group)
            np.testing.assert_array_equal(got, want)


def test_left_rotate_matches_numpy_so3_exp_times_r() -> None:
    """The Gauss-Newton update R <- exp([w]x) R, as the kernel had it through np.dot (BLAS):
    eye + a K + b (K @ K), then @ R; bit-equal, small and large angles."""
    rng = np.random.default_rng(5)
    for scale in (1e-10, 1e-4, 0.05, 1.0, 3.0):
        for _ in range(200):
            w = rng.normal(0, scale, 3)
            R = np.linalg.qr(rng.normal(size=(3, 3)))[0] * rng.uniform(0.5, 2.0)
            th = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
            a, b = (1.0, 0.5) if th < 1e-8 else (math.sin(th) / th,
                                                 (1.0 - math.cos(th)) / (th * th))
            K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
            want = (np.eye(3) + a * K + b * (K @ K)) @ R
            np.testing.assert_array_equal(kernels._left_rotate(w[0], w[1], w[2], R), want)


def test_frames_from_read_only_buffers_compile_nothing_after_warm_up() -> None:
    """What a drive's VO node does: warm up, then take images from message buffers (read-only
    arrays). numba specialises on the writable flag, so before ``to_gray`` copied such images
    the second frame compiled a second ``refine_views`` (15 s under load: a CI drive's twin
    lapsed waiting for VO and four pairs were lost)."""
    from numba.core.registry import CPUDispatcher

    from mario_vo import window
    from mario_vo.camera import StereoCamera
    from mario_vo.odometry import StereoOdometry
    from mario_vo.synthetic import render_sequence

    kernels.warm_up()
    compiled = {f"{mod.__name__}.{name}": f for mod in (kernels, window)
                for name, f in vars(mod).items() if isinstance(f, CPUDispatcher)}
    before = {name: len(f.signatures) for name, f in compiled.items()}
    camera = StereoCamera(350.0, 336.0, 188.0, 0.12, 672, 376)  # the twin's VGA camera
    vo = StereoOdometry(camera)
    results = []
    for left, right, _ in render_sequence(camera, 4):
        left.setflags(write=False)
        right.setflags(write=False)
        results.append(vo.process(left, right))
    assert [r.failed for r in results] == [True, False, False, False]  # the first initialises
    grown = {name: len(f.signatures) - before[name] for name, f in compiled.items()
             if len(f.signatures) > before[name]}
    assert grown == {}, f"compiled after warm_up: {grown}"
