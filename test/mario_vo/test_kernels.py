"""The compiled kernels against plain-numpy references on random inputs: a speed-up must not
change a single output (values, dtype and order)."""

from __future__ import annotations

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
