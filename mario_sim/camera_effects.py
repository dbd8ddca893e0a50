"""What a real camera in an orchard adds to the rendered image (pure numpy + OpenCV).

Applied to each rendered frame, with the frame's metric depth and the camera's motion:

- **canopy shade**: a ground shade map is precomputed by casting the sun's direction
  through every canopy ellipsoid; each pixel's world point, projected along the sun onto
  the ground, looks the map up. The sunlit share of the brightness (``SUN_SHARE``) is
  removed where it is shaded. (MuJoCo's own shadow maps doubled the render time under
  software GL; this costs a few milliseconds and shades the ground, trunks and posts.)
- **light along the route**: the sun's strength varies by ±``light_variation`` as passing
  clouds, a smooth function of the camera's position.
- **auto-exposure** with a first-order lag: the gain chases the one that restores the
  rendered image's mean brightness, with time constant τ; entering shade the frame is
  first dark, then recovers.
- **motion blur**: each pixel's image-plane velocity (the image Jacobian of a static
  point, from the camera's twist and the pixel's depth) times the exposure time is the
  streak the pixel is averaged along.
- **noise that grows in the dark**: per-pixel std g·(σ₀ + σ_dark·(1 − L/255)), with the
  exposure gain g and the pre-gain brightness L.
- **a lens the calibration did not quite undo** (:class:`LensResidual`): a radial
  distortion k₁ left in the "rectified" images, which VO, trusting the published pinhole,
  does not know about. Off in every preset: its size must come from the real camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtri

from mario_description.worlds import Tree

#: Share of a sunlit surface's brightness that comes from the sun (the rest is sky and
#: fill light): the twin's sun diffuse 0.8 against the headlight and fill 0.7.
SUN_SHARE = 0.55
#: Direction the sunlight travels (world frame, unit), as the twin's "sun" light.
SUN_DIR = np.array([-0.4, -0.3, -1.0]) / np.linalg.norm([-0.4, -0.3, -1.0])


@dataclass(frozen=True, eq=False)
class ShadeMap:
    """Canopy shade on the ground plane: ``shade[r, c]`` in [0, 1] at (x0 + c·cell, y0 + r·cell)."""

    x0_m: float
    y0_m: float
    cell_m: float
    shade: NDArray[np.float32]

    @classmethod
    def from_trees(cls, trees: tuple[Tree, ...], extent_m: tuple[float, float, float, float],
                   rng: np.random.Generator, cell_m: float = 0.05,
                   leaf_gaps: float = 0.3) -> ShadeMap:
        """Cast the sun through each canopy ellipsoid onto z = 0.

        ``leaf_gaps``: the fraction of light that gets through the foliage in blotches
        (dappled shade), as seeded noise.
        """
        x0, x1, y0, y1 = extent_m
        nc, nr = int((x1 - x0) / cell_m) + 1, int((y1 - y0) / cell_m) + 1
        shade = np.zeros((nr, nc), dtype=np.float32)
        d = SUN_DIR
        toward_sun = -d
        for tree in trees:
            r = tree.canopy_radius_m
            centre = np.array([tree.x_m, tree.y_m, tree.trunk_height_m + 0.7 * r])
            radii = np.array([r, r, 1.1 * r])
            foot = centre[:2] - centre[2] / toward_sun[2] * toward_sun[:2]  # on z = 0
            reach = 1.2 * r * (1 + abs(toward_sun[:2]).max() / toward_sun[2])
            c0, c1 = (int((foot[0] - reach - x0) / cell_m), int((foot[0] + reach - x0) / cell_m))
            r0, r1 = (int((foot[1] - reach - y0) / cell_m), int((foot[1] + reach - y0) / cell_m))
            c0, r0 = max(c0, 0), max(r0, 0)
            c1, r1 = min(c1, nc - 1), min(r1, nr - 1)
            if c1 < c0 or r1 < r0:
                continue
            gx, gy = np.meshgrid(x0 + cell_m * np.arange(c0, c1 + 1),
                                 y0 + cell_m * np.arange(r0, r1 + 1))
            # ray p(t) = g + t·toward_sun hits the ellipsoid when the quadratic has roots
            o = (np.stack([gx, gy, np.zeros_like(gx)], -1) - centre) / radii
            u = toward_sun / radii
            a = u @ u
            b = 2 * (o @ u)
            c = np.einsum("...i,...i", o, o) - 1
            hit = b * b - 4 * a * c > 0
            shade[r0:r1 + 1, c0:c1 + 1] = np.maximum(shade[r0:r1 + 1, c0:c1 + 1], hit)
        if leaf_gaps > 0 and shade.any():
            gaps = rng.random((max(nr // 8, 2), max(nc // 8, 2))).astype(np.float32)
            gaps = cv2.resize(gaps, (nc, nr), interpolation=cv2.INTER_CUBIC)
            shade *= np.clip(1 - leaf_gaps * 2 * gaps, 0, 1)
        shade = cv2.GaussianBlur(shade, (0, 0), 0.08 / cell_m)  # penumbra: the sun is a disc
        return cls(float(x0), float(y0), cell_m, shade)

    def at(self, xyz_m: NDArray[np.float64]) -> NDArray[np.float32]:
        """Shade at world points (..., 3): projected along the sun onto z = 0 (0 off the map)."""
        t = xyz_m[..., 2] / SUN_DIR[2]
        gx = (xyz_m[..., 0] - t * SUN_DIR[0] - self.x0_m) / self.cell_m
        gy = (xyz_m[..., 1] - t * SUN_DIR[1] - self.y0_m) / self.cell_m
        return cv2.remap(self.shade, gx.astype(np.float32), gy.astype(np.float32),
                         cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)

    def on_pixels(self, depth_m: NDArray[np.float32], x: NDArray[np.float32],
                  y: NDArray[np.float32], pose_world: NDArray[np.float64],
                  ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """``at(world_points(depth, x, y, pose))`` and the points' world height, per pixel.

        Both are affine in the depth along each pixel's ray, so they cost a multiply-add per
        pixel on coefficients linear in (x, y), instead of the (H, W, 3) world points (about
        a quarter of a field-conditions HD720 pair before, docs/sim.md)."""
        r, t = pose_world[:3, :3], pose_world[:3, 3]
        # world p = d·(R·[x, y, 1]) + t; its ground cell along the sun: (p_xy − p_z/s_z·s_xy
        # − origin) / cell, and its height p_z: each is d·(a·x + b·y + c) + e
        k = np.array([SUN_DIR[0] / SUN_DIR[2], SUN_DIR[1] / SUN_DIR[2]])
        rows = np.stack([(r[0] - k[0] * r[2]) / self.cell_m, (r[1] - k[1] * r[2]) / self.cell_m,
                         r[2]])
        offs = np.array([(t[0] - k[0] * t[2] - self.x0_m) / self.cell_m,
                         (t[1] - k[1] * t[2] - self.y0_m) / self.cell_m, t[2]])
        gx, gy, z = (_affine_along_rays(depth_m, x, y, row, off)
                     for row, off in zip(rows, offs, strict=True))
        shade = cv2.remap(self.shade, gx, gy, cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
        return shade, z


def _affine_along_rays(depth_m: NDArray[np.float32], x: NDArray[np.float32],
                       y: NDArray[np.float32], abc: NDArray[np.float64],
                       e: float) -> NDArray[np.float32]:
    """d·(a·x + b·y + c) + e per pixel, in float32 without (H, W, 3) temporaries."""
    out = x * np.float32(abc[0])
    out += y * np.float32(abc[1])
    out += np.float32(abc[2])
    out *= depth_m
    out += np.float32(e)
    return out


def pixel_rays(width: int, height: int, f_px: float, cu_px: float,
               cv_px: float) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Normalised image coordinates x = (u − c_u)/f, y = (v − c_v)/f of every pixel (H, W)."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float32), np.arange(height, dtype=np.float32))
    return (u - cu_px) / f_px, (v - cv_px) / f_px


def world_points(depth_m: NDArray[np.float32], x: NDArray[np.float32], y: NDArray[np.float32],
                 pose_world: NDArray[np.float64]) -> NDArray[np.float32]:
    """World xyz (H, W, 3) of each pixel from its depth (z along the optical axis)."""
    r, t = pose_world[:3, :3].astype(np.float32), pose_world[:3, 3].astype(np.float32)
    cam = np.stack([x * depth_m, y * depth_m, depth_m], -1)
    return cam @ r.T + t


def image_flow_px_s(depth_m: NDArray[np.float32], x: NDArray[np.float32],
                    y: NDArray[np.float32], f_px: float, v_cam_m_s: NDArray[np.float64],
                    w_cam_rad_s: NDArray[np.float64],
                    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Image-plane velocity (u̇, v̇) px/s of static points seen by a moving camera.

    The image Jacobian of a point at depth Z with normalised coordinates (x, y), camera
    twist (v, ω) in the optical frame: ẋ = (−v_x + x v_z)/Z + x y ω_x − (1 + x²) ω_y + y ω_z,
    ẏ = (−v_y + y v_z)/Z + (1 + y²) ω_x − x y ω_y − x ω_z.
    """
    f = np.float32(f_px)
    vx, vy, vz = (np.float32(c) * f for c in v_cam_m_s)
    wx, wy, wz = (np.float32(c) * f for c in w_cam_rad_s)
    inv_z = np.maximum(depth_m, np.float32(0.05))
    np.reciprocal(inv_z, out=inv_z)
    xy = x * y
    # in place, f folded into the twist: an HD720 frame's flow in half the time
    xd = x * vz
    xd -= vx
    xd *= inv_z
    xd += wx * xy
    xd -= wy * (x * x)
    xd += wz * y
    xd -= wy
    yd = y * vz
    yd -= vy
    yd *= inv_z
    yd += wx * (y * y)
    yd -= wy * xy
    yd -= wz * x
    yd += wx
    return xd, yd


def motion_blur(img: NDArray[np.float32], du_px: NDArray[np.float32],
                dv_px: NDArray[np.float32], max_samples: int = 8) -> NDArray[np.float32]:
    """Average each pixel along its streak (du, dv) px, centred on the pixel."""
    length = float(np.max(np.hypot(du_px, dv_px)))
    if length < 0.3:
        return img
    n = int(min(max_samples, max(2, math.ceil(length))))
    h, w = img.shape[:2]
    u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    out = np.zeros_like(img)
    for s in np.linspace(-0.5, 0.5, n, dtype=np.float32):
        out += cv2.remap(img, u + s * du_px, v + s * dv_px, cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)
    return out / n


class AutoExposure:
    """Exposure gain that follows the gain restoring the nominal brightness, lagged by τ."""

    def __init__(self, tau_s: float) -> None:
        self.tau_s = tau_s
        self.gain: float | None = None

    def update(self, wanted_gain: float, dt_s: float) -> float:
        """Advance by ``dt_s`` towards ``wanted_gain``; the first frame starts settled."""
        wanted = float(np.clip(wanted_gain, 0.25, 8.0))
        if self.gain is None or self.tau_s <= 0:
            self.gain = wanted
        else:
            self.gain += (wanted - self.gain) * (1 - math.exp(-dt_s / self.tau_s))
        return self.gain


def noise_sigma(pre_gain: NDArray[np.float32], gain: float, base_std: float,
                dark_std: float) -> NDArray[np.float32]:
    """Per-pixel noise std (grey levels) after the exposure gain: g·(σ₀ + σ_dark·(1 − L/255))."""
    return gain * (base_std + dark_std * (1 - np.clip(pre_gain, 0, 255) / 255.0))


#: The 2^16 equal-probability quantiles of N(0, 1). Looking one up per pixel with 16 random
#: bits is about 5x cheaper than numpy's Gaussian sampler on an HD720 image (docs/sim.md); the
#: tails stop at +-4.3 sigma, which image noise in grey levels never needs.
_NORMAL_QUANTILES = ndtri((np.arange(2**16) + 0.5) / 2**16).astype(np.float32)


def pixel_noise(rng: np.random.Generator, shape: tuple[int, ...]) -> NDArray[np.float32]:
    """Independent standard-normal samples, one per pixel (from the quantile table)."""
    n = math.prod(shape)
    idx = np.frombuffer(rng.bytes(2 * n), dtype=np.uint16).reshape(shape)
    return np.take(_NORMAL_QUANTILES, idx)


def add_noise_u8(img: NDArray[np.uint8], std: float,
                 rng: np.random.Generator) -> NDArray[np.uint8]:
    """``img`` plus Gaussian noise of ``std`` grey levels, clipped to 0..255 and truncated."""
    out = pixel_noise(rng, img.shape)
    out *= np.float32(std)
    out += img
    np.clip(out, 0, 255, out=out)
    return out.astype(np.uint8)


def light_scale(xy_m: NDArray[np.float64], variation: float, wavelength_m: float,
                phase_rad: float) -> float:
    """Sun strength along the route: 1 ± ``variation``, smooth over ``wavelength_m`` (clouds)."""
    if variation <= 0:
        return 1.0
    k = 2 * math.pi / wavelength_m
    x, y = float(xy_m[0]), float(xy_m[1])
    return 1.0 + variation * math.sin(k * x + phase_rad) * math.cos(0.6 * k * y + 0.5 * phase_rad)


def sharpness(img: NDArray[np.uint8] | NDArray[np.float32]) -> float:
    """Variance of the Laplacian: falls as an image blurs."""
    grey = img if img.ndim == 2 else cv2.cvtColor(np.asarray(img, np.uint8), cv2.COLOR_RGB2GRAY)
    return float(cv2.Laplacian(np.asarray(grey, np.float32), cv2.CV_32F).var())


class LensResidual:
    """A radial distortion left in a rectified image: the point the pinhole puts at
    normalised (x, y) = ((u − c_u)/f, (v − c_v)/f) appears at (x, y)·(1 + k₁r²), r² = x² + y².

    The maps are built once (the first-order inverse, (x, y)·(1 − k₁r²), sampled
    bilinearly); :meth:`apply` costs one ``cv2.remap`` per image. docs/vo.md, *libviso2's
    residual weights*, is why it exists: the twin's exact pinhole is the one place it differs
    from a real camera where VO's edge weights matter.
    """

    def __init__(self, width: int, height: int, f_px: float, cu_px: float, cv_px: float,
                 k1: float) -> None:
        self.k1 = k1
        u, v = np.meshgrid(np.arange(width, dtype=np.float64),
                           np.arange(height, dtype=np.float64))
        x, y = (u - cu_px) / f_px, (v - cv_px) / f_px
        scale = 1.0 - k1 * (x * x + y * y)
        self._map_u = (cu_px + f_px * x * scale).astype(np.float32)
        self._map_v = (cv_px + f_px * y * scale).astype(np.float32)

    @property
    def corner_shift_px(self) -> float:
        """The largest displacement in the image (at a corner), px."""
        h, w = self._map_u.shape
        u, v = np.meshgrid(np.arange(w), np.arange(h))
        return float(np.hypot(self._map_u - u, self._map_v - v).max())

    def apply(self, img: NDArray[np.float32] | NDArray[np.uint8]
              ) -> NDArray[np.float32] | NDArray[np.uint8]:
        """The image as the lens shows it."""
        return cv2.remap(img, self._map_u, self._map_v, cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)
