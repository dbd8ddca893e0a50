"""Stereo motion from 3-D to 2-D correspondences: 3-point RANSAC + Gauss-Newton (libviso2
viso_stereo.cpp: estimateMotion / updateParameters), vectorised over RANSAC hypotheses.

Unknowns: the increment T_k (X_cur = R X_prev + t, see geometry.py) with a left perturbation
R <- exp(dw) R, t <- t + dt. Residual: observed minus predicted (u_l, v_l, u_r, v_r) of the
previous 3-D points moved by T_k; optional libviso2 weights 1 / (|u_l - c_u| / c_u + 0.05).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mario_vo import kernels
from mario_vo.camera import StereoCamera
from mario_vo.geometry import make_transform, skew, so3_exp

Array = NDArray[np.float64]
_MIN_Z_M = 1e-3


@dataclass(frozen=True)
class MotionEstimate:
    """Result of RANSAC + refinement.

    T: (4, 4) increment; inliers: (M,) bool over the input matches; covariance: (6, 6) of the
    left-perturbation twist (rho_xyz m, phi_xyz rad) of T; rms_px: inlier residual RMS per
    coordinate, px; ok: False when no hypothesis had enough inliers or the solve diverged.
    """

    T: Array
    inliers: NDArray[np.bool_]
    covariance: Array
    rms_px: float
    ok: bool


def _predict(cam: StereoCamera, R: Array, t: Array, X: Array) -> tuple[Array, Array]:
    """Moved points P = R X + t (H, n, 3) and predicted (H, n, 4) stereo pixels."""
    P = X @ np.swapaxes(R, 1, 2) + t[:, None, :]
    z = np.maximum(P[..., 2], _MIN_Z_M)
    f = cam.f_px
    u_l = f * P[..., 0] / z + cam.cu_px
    v = f * P[..., 1] / z + cam.cv_px
    u_r = f * (P[..., 0] - cam.baseline_m) / z + cam.cu_px
    return P, np.stack([u_l, v, u_r, v], axis=-1)


def _jacobian(cam: StereoCamera, P: Array, t: Array) -> Array:
    """d(predicted pixels)/d(dw, dt): (H, n, 4, 6)."""
    f = cam.f_px
    x, y = P[..., 0], P[..., 1]
    z = np.maximum(P[..., 2], _MIN_Z_M)
    iz = 1.0 / z
    A = np.zeros((*P.shape[:-1], 4, 3))
    A[..., 0, 0] = f * iz
    A[..., 0, 2] = -f * x * iz * iz
    A[..., 1, 1] = f * iz
    A[..., 1, 2] = -f * y * iz * iz
    A[..., 2, 0] = f * iz
    A[..., 2, 2] = -f * (x - cam.baseline_m) * iz * iz
    A[..., 3, :] = A[..., 1, :]
    B = np.zeros((*P.shape[:-1], 3, 6))
    B[..., :, :3] = -skew(P - t[:, None, :])
    B[..., 0, 3] = B[..., 1, 4] = B[..., 2, 5] = 1.0
    return A @ B


def gauss_newton(cam: StereoCamera, X: Array, obs: Array, weights: Array,
                 R0: Array, t0: Array, iters: int) -> tuple[Array, Array]:
    """Batched Gauss-Newton on the weighted stereo reprojection residual.

    X: (H, n, 3) previous points, m; obs: (H, n, 4) observed current pixels; weights (H, n);
    R0 (H, 3, 3), t0 (H, 3) start. Returns refined (R, t).
    """
    R, t = R0.copy(), t0.copy()
    h = X.shape[0]
    w2 = (weights**2)[..., None]
    damping = 1e-9 * np.eye(6)
    for _ in range(iters):
        P, pred = _predict(cam, R, t, X)
        r = (obs - pred) * weights[..., None]            # (H, n, 4)
        J = _jacobian(cam, P, t)                        # (H, n, 4, 6)
        Jw = J * weights[..., None, None]
        Jf = Jw.reshape(h, -1, 6)
        JfT = np.swapaxes(Jf, 1, 2)
        JtJ = JfT @ Jf + damping * (1.0 + w2.max())
        Jtr = (JfT @ r.reshape(h, -1, 1))[..., 0]
        try:
            step = np.linalg.solve(JtJ, Jtr[..., None])[..., 0]
        except np.linalg.LinAlgError:
            step = np.zeros((h, 6))
        step = np.where(np.isfinite(step), step, 0.0)
        R = so3_exp(step[:, :3]) @ R
        t = t + step[:, 3:]
        if np.max(np.abs(step)) < 1e-8:
            break
    return R, t


def _residual_sq(cam: StereoCamera, R: Array, t: Array, X: Array, obs: Array) -> Array:
    """Summed squared (u_l, v_l, u_r, v_r) residual, px^2: (H, N) for H hypotheses, X (N, 3)
    (the definition kernels.inlier_mask is tested against)."""
    P, pred = _predict(cam, R, t, X[None])
    sq = np.sum((obs[None] - pred) ** 2, axis=-1)
    sq[P[..., 2] <= _MIN_Z_M] = np.inf
    return sq


def estimate_motion(cam: StereoCamera, X_prev: Array, obs_cur: Array, *, ransac_iters: int,
                    inlier_threshold_px: float, gn_iters: int, ransac_gn_iters: int,
                    reweighting: bool,
                    min_inliers: int, rng: np.random.Generator,
                    T_init: Array | None = None, final_huber_px: float = 0.0) -> MotionEstimate:
    """3-point RANSAC with Gauss-Newton per draw, then Gauss-Newton on all inliers.

    X_prev: (N, 3) previous points, m; obs_cur: (N, 4) current (u_l, v_l, u_r, v_r), px.
    T_init: optional start (e.g. the previous increment); libviso2 starts from zero motion and
    so do half of the draws here when it is given. Each draw gets ransac_gn_iters Gauss-Newton
    steps (enough to count its inliers); the inlier set gets up to 2 gn_iters. With
    final_huber_px > 0 the inliers (unchanged: the gate is inlier_threshold_px) are refitted
    with Huber weights on their residual norms (:func:`huber_refit`).
    """
    n = len(X_prev)
    fail = MotionEstimate(np.eye(4), np.zeros(n, bool), np.full((6, 6), np.nan), float("nan"),
                          False)
    if n < max(3, min_inliers):
        return fail
    if reweighting:
        w = 1.0 / (np.abs(obs_cur[:, 0] - cam.cu_px) / abs(cam.cu_px) + 0.05)
    else:
        w = np.ones(n)
    h = ransac_iters
    draws = np.argpartition(rng.random((h, n)), 3, axis=1)[:, :3]
    R0 = np.broadcast_to(np.eye(3), (h, 3, 3)).copy()
    t0 = np.zeros((h, 3))
    if T_init is not None:
        R0[h // 2:] = T_init[:3, :3]
        t0[h // 2:] = T_init[:3, 3]
    thr2 = inlier_threshold_px**2
    X_c = np.ascontiguousarray(X_prev, np.float64)
    obs_c = np.ascontiguousarray(obs_cur, np.float64)
    counts, R, t = kernels.ransac_hypotheses(cam.f_px, cam.cu_px, cam.cv_px, cam.baseline_m,
                                             X_c, obs_c, np.ascontiguousarray(w, np.float64),
                                             np.ascontiguousarray(draws, np.int64), R0, t0,
                                             ransac_gn_iters, thr2)
    best = int(np.argmax(counts))
    if counts[best] < min_inliers:
        return fail
    Rb, tb = R[best:best + 1], t[best:best + 1]
    intrinsics = (cam.f_px, cam.cu_px, cam.cv_px, cam.baseline_m)
    inl = kernels.inlier_mask(*intrinsics, X_c, obs_c, Rb[0], tb[0], thr2)
    for _ in range(2):
        R1, t1 = kernels.gauss_newton_one(*intrinsics, X_c[inl], obs_c[inl], w[inl], Rb[0],
                                          tb[0], gn_iters)
        Rb, tb = R1[None], t1[None]
        inl_new = kernels.inlier_mask(*intrinsics, X_c, obs_c, R1, t1, thr2)
        if inl_new.sum() < min_inliers:
            break
        same = np.array_equal(inl_new, inl)
        inl = inl_new
        if same:
            break
    if final_huber_px > 0.0 and inl.sum() >= min_inliers:
        Rh, th = huber_refit(cam, X_c[inl], obs_c[inl], w[inl], Rb[0], tb[0],
                             final_huber_px)
        Rb, tb = Rh[None], th[None]
    if inl.sum() < min_inliers or not np.all(np.isfinite(Rb)) or not np.all(np.isfinite(tb)):
        return fail
    cov, rms = _covariance(cam, Rb, tb, X_prev[inl], obs_cur[inl], w[inl])
    return MotionEstimate(make_transform(Rb[0], tb[0]), inl, cov, rms, True)


def huber_refit(cam: StereoCamera, X: Array, obs: Array, w: Array, R: Array, t: Array,
                huber_px: float, rounds: int = 3, gn_iters: int = 3) -> tuple[Array, Array]:
    """Iteratively reweighted Gauss-Newton with a Huber loss on each point's stereo residual
    norm e = |(u_l, v_l, u_r, v_r) observed - predicted|: weight 1 for e <= huber_px, else
    huber_px / e on the squared residual (so the residual weight gets its square root).

    libviso2 fits its inliers by plain least squares; with a 2 px gate and ~0.4 px typical
    residuals, a few inliers near the gate pull the fit. Each round starts from the last
    (converged) solution, so a few Gauss-Newton steps per round suffice. Returns (R, t)."""
    intrinsics = (cam.f_px, cam.cu_px, cam.cv_px, cam.baseline_m)
    for _ in range(rounds):
        _, pred = _predict(cam, R[None], t[None], X[None])
        e = np.linalg.norm(obs - pred[0], axis=1)
        h = np.where(e <= huber_px, 1.0, huber_px / np.maximum(e, 1e-12))
        R, t = kernels.gauss_newton_one(*intrinsics, X, obs,
                                        np.ascontiguousarray(w * np.sqrt(h)), R, t, gn_iters)
    return R, t


def _covariance(cam: StereoCamera, R: Array, t: Array, X: Array, obs: Array, w: Array
                ) -> tuple[Array, float]:
    """Covariance of the weighted Gauss-Newton estimate as the left-perturbation twist
    (rho, phi) of T, and the per-coordinate residual RMS, px.

    With residual weights w (libviso2's) the estimate minimises |W^(1/2) r|^2, W = diag(w^2);
    for pixel noise of variance sigma^2 (from the unweighted residuals, 4n - 6 dof) its
    covariance is the sandwich (J^T W J)^-1 J^T W^2 J (J^T W J)^-1 sigma^2, which reduces to
    sigma^2 (J^T J)^-1 without weights.
    """
    P, pred = _predict(cam, R, t, X[None])
    r = (obs[None] - pred).reshape(-1)
    J = _jacobian(cam, P, t).reshape(-1, 6)
    dof = max(r.size - 6, 1)
    sigma2 = float(r @ r) / dof
    wr = np.repeat(w**2, 4)                      # W per residual row
    try:
        A_inv = np.linalg.inv(J.T @ (J * wr[:, None]))
        B = J.T @ (J * (wr**2)[:, None])
        cov_dw_dt = sigma2 * A_inv @ B @ A_inv
    except np.linalg.LinAlgError:
        cov_dw_dt = np.full((6, 6), np.nan)
    # twist of T: phi = dw, rho = dt + [t]x dw  ->  xi = G (dw, dt)
    G = np.zeros((6, 6))
    G[:3, :3] = skew(t[0])
    G[:3, 3:] = np.eye(3)
    G[3:, :3] = np.eye(3)
    return G @ cov_dw_dt @ G.T, float(np.sqrt(float(r @ r) / max(r.size, 1)))
