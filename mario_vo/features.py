"""libviso2-style features: 5x5 blob and checkerboard filters, NMS into four classes, Sobel
descriptors (libviso2 matcher.cpp: computeFeatures / nonMaximumSuppression / computeDescriptors).

All work is whole-image OpenCV filtering plus numpy indexing: no per-feature Python loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from mario_vo import kernels

#: libviso2's 5x5 blob filter (filter::blob5x5).
BLOB_5X5 = np.array([[-1, -1, -1, -1, -1],
                     [-1, +1, +1, +1, -1],
                     [-1, +1, +8, +1, -1],
                     [-1, +1, +1, +1, -1],
                     [-1, -1, -1, -1, -1]], dtype=np.float32)
#: libviso2's 5x5 corner (checkerboard) filter (filter::checkerboard5x5).
CHECKER_5X5 = np.array([[-1, -1, 0, +1, +1],
                        [-1, -1, 0, +1, +1],
                        [+0, +0, 0, +0, +0],
                        [+1, +1, 0, -1, -1],
                        [+1, +1, 0, -1, -1]], dtype=np.float32)

#: Descriptor sample offsets (du, dv) around a feature; each is read from both Sobel images,
#: 16 x 2 = 32 bytes like libviso2's descriptor.
_OFFSETS = np.array([(-1, -1), (1, -1), (-1, 1), (1, 1), (-3, 0), (3, 0), (0, -3), (0, 3),
                     (-3, -3), (3, -3), (-3, 3), (3, 3), (-5, 0), (5, 0), (0, -5), (0, 5)],
                    dtype=np.int64)
#: Pixels kept free at the border so every descriptor sample is inside the image.
BORDER_PX = 8
DESCRIPTOR_BYTES = 32

#: Feature classes (matches only within a class).
BLOB_MIN, BLOB_MAX, CORNER_MIN, CORNER_MAX = 0, 1, 2, 3


@dataclass(frozen=True)
class Features:
    """Features of one image.

    uv: (N, 2) sub-pixel positions, px (full resolution); cls: (N,) int class 0..3;
    response: (N,) |filter response|; desc: (N, 32) int16 descriptor;
    grid_uv: (N, 2) int positions on the matching grid (half resolution if enabled).
    """

    uv: NDArray[np.float64]
    cls: NDArray[np.int64]
    response: NDArray[np.float32]
    desc: NDArray[np.int16]
    grid_uv: NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.uv.shape[0])


def _nms(resp: NDArray[np.float32], n: int, tau: float
         ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
    """Local maxima above tau and minima below -tau in a (2n+1)^2 window: rows, cols, is_max
    (a compiled scan: the dilate/erode version spent most of its time on whole-image masks)."""
    return kernels.nms(np.ascontiguousarray(resp, dtype=np.float32), int(n), float(tau),
                       BORDER_PX)


def _subpixel(resp: NDArray[np.float32], rows: NDArray[np.int64], cols: NDArray[np.int64]
              ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Parabola through the response at -1, 0, +1 in each axis: sub-pixel offsets (|.| <= 0.5)
    (compiled: the numpy version was a dozen small temporaries per call)."""
    return kernels.subpixel(resp, np.ascontiguousarray(rows, np.int64),
                            np.ascontiguousarray(cols, np.int64))


def sobel_images(img: NDArray[np.uint8]) -> tuple[NDArray[np.int16], NDArray[np.int16]]:
    """Horizontal and vertical 5x5 Sobel responses, scaled into int16 byte range like libviso2."""
    du = cv2.Sobel(img, cv2.CV_16S, 1, 0, ksize=5)
    dv = cv2.Sobel(img, cv2.CV_16S, 0, 1, ksize=5)
    # libviso2 stores saturate(sobel / 4 + 128) as uint8; keep the offset-free value in int16
    du = np.clip(du // 16, -128, 127).astype(np.int16)
    dv = np.clip(dv // 16, -128, 127).astype(np.int16)
    return du, dv


def detect(img: NDArray[np.uint8], nms_n: int, nms_tau: float,
           half_resolution: bool = False) -> Features:
    """Blob + corner features of a grayscale image with descriptors, in four classes.

    With half_resolution the filters, NMS and descriptors run on the 2x down-sampled image and
    positions are doubled; refine.py then refines matched positions at full resolution (libviso2's
    half_resolution + refinement).
    """
    work = cv2.pyrDown(img) if half_resolution else img
    f = work.astype(np.float32)
    blob = cv2.filter2D(f, cv2.CV_32F, BLOB_5X5, borderType=cv2.BORDER_REPLICATE)
    corner = cv2.filter2D(f, cv2.CV_32F, CHECKER_5X5, borderType=cv2.BORDER_REPLICATE)
    # half-resolution responses are smaller by the down-sampling's smoothing: keep tau comparable
    tau = nms_tau * (0.5 if half_resolution else 1.0)
    br, bc, bmax = _nms(blob, nms_n, tau)
    cr, cc, cmax = _nms(corner, nms_n, tau)
    rows = np.concatenate([br, cr])
    cols = np.concatenate([bc, cc])
    cls = np.concatenate([bmax.astype(np.int64), 2 + cmax.astype(np.int64)])
    resp_b = blob[br, bc]
    resp_c = corner[cr, cc]
    response = np.abs(np.concatenate([resp_b, resp_c]))
    du_b, dv_b = _subpixel(blob, br, bc)
    du_c, dv_c = _subpixel(corner, cr, cc)
    sub_u = np.concatenate([du_b, du_c])
    sub_v = np.concatenate([dv_b, dv_c])
    # the descriptor samples of sobel_images(work), scaled only where they are sampled
    desc = kernels.sobel_descriptors(cv2.Sobel(work, cv2.CV_16S, 1, 0, ksize=5),
                                     cv2.Sobel(work, cv2.CV_16S, 0, 1, ksize=5), rows, cols,
                                     _OFFSETS)
    if half_resolution:
        # pyrDown keeps the even full-resolution pixels: half (i) is full (2 i)
        uv = np.stack([2.0 * (cols + sub_u), 2.0 * (rows + sub_v)], axis=1)
    else:
        uv = np.stack([cols + sub_u, rows + sub_v], axis=1)
    return Features(uv=uv, cls=cls, response=response.astype(np.float32),
                    desc=desc, grid_uv=np.stack([cols, rows], axis=1))
