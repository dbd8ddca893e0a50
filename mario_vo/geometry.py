"""Stereo geometry: triangulation (eq 7.1), projection, reprojection error (eqs 7.4-7.5), SE(3).

Convention: the increment T_k = [R_k t_k; 0 1] maps a point from the previous left-camera optical
frame into the current one, X_k = R_k X_{k-1} + t_k (libviso2's getMotion()), and the camera pose
chains as C_k = C_{k-1} T_k^-1 (eq 7.2). Eq 7.4 prints X_k = R_k^T X_{k-1} + R_k^T t_k, which is
neither this T_k nor its inverse (the inverse is R_k^T X - R_k^T t_k); the error below moves the
previous points with the same T_k that maps them, which is what eq 7.4 intends.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mario_vo.camera import StereoCamera

Array = NDArray[np.float64]


def triangulate(cam: StereoCamera, u_left: Array, v_left: Array, u_right: Array) -> Array:
    """Eq 7.1: d = u_l - u_r, Z = b f / d, X = Z (u_l - c_u) / f, Y = Z (v_l - c_v) / f.

    Inputs (N,) px; returns (N, 3) points in the left optical frame, m (inf Z where d <= 0).
    """
    d = np.asarray(u_left, dtype=np.float64) - np.asarray(u_right, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(d > 0.0, cam.baseline_m * cam.f_px / d, np.inf)
        x = z * (np.asarray(u_left, dtype=np.float64) - cam.cu_px) / cam.f_px
        y = z * (np.asarray(v_left, dtype=np.float64) - cam.cv_px) / cam.f_px
    return np.stack([x, y, z], axis=-1)


def project_stereo(cam: StereoCamera, points: Array) -> Array:
    """Project (..., 3) left-optical points into both cameras: (..., 4) = u_l, v_l, u_r, v_r px.

    The right camera sits at x = +b in the left optical frame, so u_r = f (X - b) / Z + c_u.
    """
    pts = np.asarray(points, dtype=np.float64)
    x, y, z = pts[..., 0], pts[..., 1], pts[..., 2]
    inv_z = 1.0 / z
    u_l = cam.f_px * x * inv_z + cam.cu_px
    v = cam.f_px * y * inv_z + cam.cv_px
    u_r = cam.f_px * (x - cam.baseline_m) * inv_z + cam.cu_px
    return np.stack([u_l, v, u_r, v], axis=-1)


def transform_points(T: Array, points: Array) -> Array:
    """X' = R X + t for (4, 4) T and (N, 3) points."""
    return np.asarray(points) @ T[:3, :3].T + T[:3, 3]


def reprojection_error(cam: StereoCamera, T_k: Array, points_prev: Array,
                       uv_cur: Array) -> float:
    """Eqs 7.4-7.5: mean pixel distance between current left features (N, 2) and the previous
    3-D points (N, 3, m) moved by T_k and projected into the current left image."""
    if len(points_prev) == 0:
        return float("nan")
    moved = transform_points(T_k, points_prev)
    proj = project_stereo(cam, moved)[:, :2]
    return float(np.mean(np.linalg.norm(np.asarray(uv_cur) - proj, axis=1)))


def skew(w: Array) -> Array:
    """(..., 3) vectors to (..., 3, 3) cross-product matrices [w]x."""
    w = np.asarray(w, dtype=np.float64)
    out = np.zeros((*w.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -w[..., 2], w[..., 1]
    out[..., 1, 0], out[..., 1, 2] = w[..., 2], -w[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -w[..., 1], w[..., 0]
    return out


def so3_exp(w: Array) -> Array:
    """Rodrigues: (..., 3) rotation vectors, rad, to (..., 3, 3) rotation matrices."""
    w = np.asarray(w, dtype=np.float64)
    theta = np.linalg.norm(w, axis=-1)[..., None, None]
    K = skew(w)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0, np.sin(safe) / safe)
    b = np.where(small, 0.5, (1.0 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * K + b * (K @ K)


def so3_log(R: Array) -> Array:
    """(3, 3) rotation matrix to its rotation vector, rad (angle in [0, pi])."""
    cos_theta = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    theta = float(np.arccos(cos_theta))
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if theta < 1e-8:
        return 0.5 * v
    if np.pi - theta < 1e-6:
        # near pi: axis from the symmetric part
        M = (R + np.eye(3)) / 2.0
        axis = np.sqrt(np.clip(np.diag(M), 0.0, None))
        k = int(np.argmax(axis))
        axis = M[k] / max(axis[k], 1e-12)
        axis /= np.linalg.norm(axis)
        return theta * axis
    return theta / (2.0 * np.sin(theta)) * v


def make_transform(R: Array, t: Array) -> Array:
    """(3, 3) R and (3,) t to a (4, 4) homogeneous transform."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def invert_transform(T: Array) -> Array:
    """Inverse of a (4, 4) rigid transform."""
    R = T[:3, :3]
    return make_transform(R.T, -R.T @ T[:3, 3])


def orthonormalize(T: Array) -> Array:
    """(4, 4) T with its rotation replaced by the nearest rotation matrix (SVD). Products
    that mix a pose with the inverse of another (invert_transform assumes R^-1 = R^T) feed
    any rounding off SO(3) back into themselves; this stops it growing."""
    U, _, Vt = np.linalg.svd(T[:3, :3])
    R = U @ Vt
    if np.linalg.det(R) < 0.0:
        R = U @ np.diag([1.0, 1.0, -1.0]) @ Vt
    return make_transform(R, T[:3, 3])


def chain_pose(C_prev: Array, T_k: Array) -> Array:
    """Eq 7.2: C_k = C_{k-1} T_k^-1 (camera pose in the world from the point-mapping increment)."""
    return C_prev @ invert_transform(T_k)


def rotation_angle_rad(R: Array) -> float:
    """Angle of a (3, 3) rotation, rad."""
    return float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))
