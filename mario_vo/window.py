"""Sliding-window refinement: feature tracks across frames and a local bundle adjustment of the
last N poses and their points on the stereo reprojection error (the multi-frame step that
libviso2 lacks; SOFT2 / ORB-SLAM2 gain most of their accuracy over frame-to-frame VO from it).

A track is born from an inlier match of two consecutive frames and lives while the next frame
matches its newest feature as an inlier again; a track that is not matched (it left the image,
failed the circle, the outlier check, RANSAC) or whose residual after the adjustment exceeds
``drop_px`` is closed and never extended again. Each frame's match refines the other views
against the *integer* previous-left position, so a continuing track's new observations are
shifted by the sub-pixel offset between that integer position and the track's own observation
(local translation, exact to ~0.01 px for the scale changes between frames).

The adjustment (``refine_window``): poses are world -> camera (R, t) with the left perturbation
of motion.py, points are world 3-D; the oldest pose in the window is fixed (gauge, and the
history before the window never moves). Residual per observation: the libviso2-weighted
(u_l, v_l, u_r, v_r) error with a Huber loss on its norm. Levenberg-Marquardt on the normal
equations with the points eliminated by the Schur complement (block-diagonal 3x3), which is
the sparse structure scipy's least_squares would exploit with a sparse Jacobian, at a fraction
of its per-call cost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from mario_vo.camera import StereoCamera
from mario_vo.geometry import make_transform, so3_exp, triangulate

Array = NDArray[np.float64]
_MIN_Z_M = 1e-3


@njit(cache=True, nogil=True)
def _residuals(f: float, cu: float, cv: float, b: float, R: Array, t: Array, X: Array,
               obs_f: NDArray[np.int64], obs_p: NDArray[np.int64], obs: Array) -> Array:
    """(K, 4) observed minus predicted stereo pixels."""
    k = obs_f.shape[0]
    out = np.empty((k, 4))
    for o in range(k):
        j = obs_f[o]
        p = obs_p[o]
        px = R[j, 0, 0] * X[p, 0] + R[j, 0, 1] * X[p, 1] + R[j, 0, 2] * X[p, 2] + t[j, 0]
        py = R[j, 1, 0] * X[p, 0] + R[j, 1, 1] * X[p, 1] + R[j, 1, 2] * X[p, 2] + t[j, 1]
        pz = R[j, 2, 0] * X[p, 0] + R[j, 2, 1] * X[p, 1] + R[j, 2, 2] * X[p, 2] + t[j, 2]
        iz = 1.0 / max(pz, _MIN_Z_M)
        out[o, 0] = obs[o, 0] - (f * px * iz + cu)
        out[o, 1] = obs[o, 1] - (f * py * iz + cv)
        out[o, 2] = obs[o, 2] - (f * (px - b) * iz + cu)
        out[o, 3] = obs[o, 3] - (f * py * iz + cv)
    return out


@njit(cache=True, nogil=True)
def robust_cost(res: Array, w: Array, huber_px: float) -> float:
    """Sum over observations of w^2 rho(|r|), rho the Huber loss (quadratic below huber_px)."""
    c = 0.0
    for o in range(res.shape[0]):
        e = math.sqrt(res[o, 0] ** 2 + res[o, 1] ** 2 + res[o, 2] ** 2 + res[o, 3] ** 2)
        rho = e * e if e <= huber_px else 2.0 * huber_px * e - huber_px * huber_px
        c += w[o] * w[o] * rho
    return c


@njit(cache=True, nogil=True)
def _inv3(A: Array) -> Array:
    a, b, c = A[0, 0], A[0, 1], A[0, 2]
    d, e, f = A[1, 0], A[1, 1], A[1, 2]
    g, h, i = A[2, 0], A[2, 1], A[2, 2]
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    out = np.empty((3, 3))
    if abs(det) < 1e-300:
        out[:] = 0.0
        return out
    inv = 1.0 / det
    out[0, 0] = (e * i - f * h) * inv
    out[0, 1] = (c * h - b * i) * inv
    out[0, 2] = (b * f - c * e) * inv
    out[1, 0] = (f * g - d * i) * inv
    out[1, 1] = (a * i - c * g) * inv
    out[1, 2] = (c * d - a * f) * inv
    out[2, 0] = (d * h - e * g) * inv
    out[2, 1] = (b * g - a * h) * inv
    out[2, 2] = (a * e - b * d) * inv
    return out


@njit(cache=True, nogil=True)
def reduced_system(f: float, cu: float, cv: float, b: float, R: Array, t: Array, X: Array,
                   obs_f: NDArray[np.int64], obs_p: NDArray[np.int64], obs: Array, w: Array,
                   free: NDArray[np.int64], n_free: int, p_start: NDArray[np.int64],
                   huber_px: float, lam: float
                   ) -> tuple[Array, Array, Array, Array, Array]:
    """Gauss-Newton normal equations with the points eliminated (Schur complement).

    Observations are sorted by point (p_start[p]..p_start[p+1]); free[j] is pose j's block in
    the reduced system or -1 (fixed). lam: Levenberg-Marquardt factor on the diagonals.
    Returns (S, g) of the pose system, and per point H_ll^-1 (M, 3, 3), g_l (M, 3), plus the
    per-observation pose-point blocks (K, 6, 3) for the back-substitution.
    """
    k = obs_f.shape[0]
    m = X.shape[0]
    S = np.zeros((6 * n_free, 6 * n_free))
    g = np.zeros(6 * n_free)
    Hll = np.zeros((m, 3, 3))
    gl = np.zeros((m, 3))
    Hpl = np.zeros((k, 6, 3))
    Jp = np.empty((4, 6))
    Jl = np.empty((4, 3))
    r = np.empty(4)
    for o in range(k):
        j = obs_f[o]
        p = obs_p[o]
        qx = R[j, 0, 0] * X[p, 0] + R[j, 0, 1] * X[p, 1] + R[j, 0, 2] * X[p, 2]
        qy = R[j, 1, 0] * X[p, 0] + R[j, 1, 1] * X[p, 1] + R[j, 1, 2] * X[p, 2]
        qz = R[j, 2, 0] * X[p, 0] + R[j, 2, 1] * X[p, 1] + R[j, 2, 2] * X[p, 2]
        px = qx + t[j, 0]
        py = qy + t[j, 1]
        z = max(qz + t[j, 2], _MIN_Z_M)
        iz = 1.0 / z
        r[0] = obs[o, 0] - (f * px * iz + cu)
        r[1] = obs[o, 1] - (f * py * iz + cv)
        r[2] = obs[o, 2] - (f * (px - b) * iz + cu)
        r[3] = obs[o, 3] - (f * py * iz + cv)
        e = math.sqrt(r[0] ** 2 + r[1] ** 2 + r[2] ** 2 + r[3] ** 2)
        W = w[o] * w[o] * (1.0 if e <= huber_px else huber_px / e)
        a00 = f * iz
        for row in range(4):
            if row == 0:
                ax, ay, az = a00, 0.0, -f * px * iz * iz
            elif row == 2:
                ax, ay, az = a00, 0.0, -f * (px - b) * iz * iz
            else:
                ax, ay, az = 0.0, a00, -f * py * iz * iz
            Jp[row, 0] = ay * (-qz) + az * qy
            Jp[row, 1] = ax * qz + az * (-qx)
            Jp[row, 2] = ax * (-qy) + ay * qx
            Jp[row, 3] = ax
            Jp[row, 4] = ay
            Jp[row, 5] = az
            for c in range(3):
                Jl[row, c] = ax * R[j, 0, c] + ay * R[j, 1, c] + az * R[j, 2, c]
        for a in range(3):
            s = 0.0
            for row in range(4):
                s += Jl[row, a] * r[row]
            gl[p, a] += W * s
            for c in range(3):
                s = 0.0
                for row in range(4):
                    s += Jl[row, a] * Jl[row, c]
                Hll[p, a, c] += W * s
        fi = free[j]
        if fi >= 0:
            base = 6 * fi
            for a in range(6):
                s = 0.0
                for row in range(4):
                    s += Jp[row, a] * r[row]
                g[base + a] += W * s
                for c in range(6):
                    s = 0.0
                    for row in range(4):
                        s += Jp[row, a] * Jp[row, c]
                    S[base + a, base + c] += W * s
                for c in range(3):
                    s = 0.0
                    for row in range(4):
                        s += Jp[row, a] * Jl[row, c]
                    Hpl[o, a, c] = W * s
    for a in range(6 * n_free):
        S[a, a] *= 1.0 + lam
    Hinv = np.empty((m, 3, 3))
    E = np.empty((6, 3))
    for p in range(m):
        H = Hll[p].copy()
        for a in range(3):
            H[a, a] = H[a, a] * (1.0 + lam) + 1e-12
        Hi = _inv3(H)
        Hinv[p] = Hi
        for oa in range(p_start[p], p_start[p + 1]):
            fa = free[obs_f[oa]]
            if fa < 0:
                continue
            for a in range(6):
                for c in range(3):
                    E[a, c] = (Hpl[oa, a, 0] * Hi[0, c] + Hpl[oa, a, 1] * Hi[1, c]
                               + Hpl[oa, a, 2] * Hi[2, c])
            for a in range(6):
                g[6 * fa + a] -= E[a, 0] * gl[p, 0] + E[a, 1] * gl[p, 1] + E[a, 2] * gl[p, 2]
            for ob in range(p_start[p], p_start[p + 1]):
                fb = free[obs_f[ob]]
                if fb < 0:
                    continue
                for a in range(6):
                    for c in range(6):
                        S[6 * fa + a, 6 * fb + c] -= (E[a, 0] * Hpl[ob, c, 0]
                                                      + E[a, 1] * Hpl[ob, c, 1]
                                                      + E[a, 2] * Hpl[ob, c, 2])
    return S, g, Hinv, gl, Hpl


@njit(cache=True, nogil=True)
def _back_substitute(dp: Array, Hinv: Array, gl: Array, Hpl: Array, obs_f: NDArray[np.int64],
                     free: NDArray[np.int64], p_start: NDArray[np.int64]) -> Array:
    m = gl.shape[0]
    dX = np.empty((m, 3))
    rhs = np.empty(3)
    for p in range(m):
        rhs[:] = gl[p]
        for o in range(p_start[p], p_start[p + 1]):
            fi = free[obs_f[o]]
            if fi < 0:
                continue
            for c in range(3):
                s = 0.0
                for a in range(6):
                    s += Hpl[o, a, c] * dp[6 * fi + a]
                rhs[c] -= s
        for c in range(3):
            dX[p, c] = Hinv[p, c, 0] * rhs[0] + Hinv[p, c, 1] * rhs[1] + Hinv[p, c, 2] * rhs[2]
    return dX


@dataclass
class WindowResult:
    """Outcome of one adjustment: the refined newest pose (world -> camera, 4x4), cost before /
    after, the number of points and observations used, the tracks dropped by the residual
    check and the iterations run."""

    W_cur: Array
    cost_before: float
    cost_after: float
    points: int
    observations: int
    dropped: int
    iterations: int


class SlidingWindow:
    """Feature tracks and the last ``size`` poses (world -> camera) of a stereo VO.

    Observations are kept as flat arrays (frame id, track id, (u_l, v_l, u_r, v_r)) so adding
    a frame and building the adjustment are a few vectorised passes; ``live`` maps the newest
    frame's left feature indices to the tracks they end.
    """

    def __init__(self, camera: StereoCamera, size: int = 5, iters: int = 4,
                 huber_px: float = 1.0, drop_px: float = 2.0, reweighting: bool = True) -> None:
        self.camera = camera
        self.size = size
        self.iters = iters
        self.huber_px = huber_px
        self.drop_px = drop_px
        self.reweighting = reweighting
        self.frames: list[int] = []
        self.poses: dict[int, Array] = {}
        self._next_track = 0
        self._clear_tracks()

    def _clear_tracks(self) -> None:
        self._obs_fid = np.empty(0, np.int64)
        self._obs_tid = np.empty(0, np.int64)
        self._obs_uv = np.empty((0, 4))
        self._live_feat = np.empty(0, np.int64)
        self._live_tid = np.empty(0, np.int64)
        self._live_uv = np.empty((0, 2))

    def reset(self, fid: int, W: Array) -> None:
        """Start afresh at frame fid with pose W (world -> camera), fixed; no tracks."""
        self.frames = [fid]
        self.poses = {fid: np.array(W, dtype=np.float64)}
        self._clear_tracks()

    @property
    def live(self) -> dict[int, int]:
        """Newest-frame left feature index -> the track it ends."""
        return dict(zip(self._live_feat.tolist(), self._live_tid.tolist(), strict=True))

    @property
    def tracks(self) -> dict[int, list[tuple[int, Array]]]:
        """Track id -> its observations in the window, oldest first (frame id, uv4)."""
        out: dict[int, list[tuple[int, Array]]] = {}
        for f, t, uv in zip(self._obs_fid.tolist(), self._obs_tid.tolist(), self._obs_uv,
                            strict=True):
            out.setdefault(t, []).append((f, uv))
        return out

    def _lookup(self, feats: NDArray[np.int64]) -> NDArray[np.int64]:
        """Row in the live arrays of each feature index, -1 where none."""
        out = np.full(len(feats), -1, np.int64)
        if len(self._live_feat) == 0 or len(feats) == 0:
            return out
        dense = np.full(max(int(self._live_feat.max()), int(feats.max())) + 1, -1, np.int64)
        dense[self._live_feat] = np.arange(len(self._live_feat))
        ok = feats >= 0
        out[ok] = dense[feats[ok]]
        return out

    def track_lengths(self, idx_prev_left: NDArray[np.int64]) -> NDArray[np.int64]:
        """Observation count of the live track each previous-left feature continues (0: none)."""
        idx = np.asarray(idx_prev_left, np.int64)
        row = self._lookup(idx)
        out = np.zeros(len(idx), np.int64)
        hit = row >= 0
        if hit.any():
            tid = self._live_tid[row[hit]]
            u, inv = np.unique(self._obs_tid, return_inverse=True)
            counts = np.bincount(inv, minlength=len(u))
            pos = np.searchsorted(u, tid)
            pos = np.minimum(pos, len(u) - 1)
            out[hit] = np.where(u[pos] == tid, counts[pos], 0)
        return out

    def add_frame(self, fid: int, T_k: Array, idx_pl: NDArray[np.int64],
                  idx_cl: NDArray[np.int64], uv_pl: Array, uv_pr: Array, obs: Array) -> None:
        """Append frame fid: its pose from the newest one and the increment T_k (previous ->
        current), and the inlier matches (feature indices, previous left/right views (M, 2),
        current (u_l, v_l, u_r, v_r) (M, 4)) as track observations."""
        prev = self.frames[-1]
        self.poses[fid] = T_k @ self.poses[prev]
        self.frames.append(fid)
        idx_pl = np.asarray(idx_pl, np.int64)
        m = len(idx_pl)
        obs = np.asarray(obs, np.float64).reshape(m, 4)
        row = self._lookup(idx_pl)
        cont = row >= 0
        d = np.zeros((m, 2))
        d[cont] = self._live_uv[row[cont]] - uv_pl[cont]
        cont &= np.all(np.abs(d) <= 2.0, axis=1)
        tid = np.empty(m, np.int64)
        tid[cont] = self._live_tid[row[cont]]
        n_new = int((~cont).sum())
        tid[~cont] = self._next_track + np.arange(n_new)
        self._next_track += n_new
        cur = obs + np.where(cont[:, None], np.column_stack([d, d]), 0.0)
        first = np.column_stack([uv_pl[~cont], uv_pr[~cont]])
        self._obs_fid = np.concatenate([self._obs_fid, np.full(n_new, prev, np.int64),
                                        np.full(m, fid, np.int64)])
        self._obs_tid = np.concatenate([self._obs_tid, tid[~cont], tid])
        self._obs_uv = np.concatenate([self._obs_uv, first, cur])
        self._live_feat = np.asarray(idx_cl, np.int64).copy()
        self._live_tid = tid
        self._live_uv = cur[:, :2].copy()
        while len(self.frames) > self.size:
            del self.poses[self.frames.pop(0)]
        keep = self._obs_fid >= self.frames[0]
        u, inv, counts = np.unique(self._obs_tid[keep], return_inverse=True, return_counts=True)
        keep[keep] = counts[inv] >= 2
        self._obs_fid, self._obs_tid = self._obs_fid[keep], self._obs_tid[keep]
        self._obs_uv = self._obs_uv[keep]
        del u

    def _drop(self, bad_tids: NDArray[np.int64]) -> None:
        keep = ~np.isin(self._obs_tid, bad_tids)
        self._obs_fid, self._obs_tid = self._obs_fid[keep], self._obs_tid[keep]
        self._obs_uv = self._obs_uv[keep]
        live = ~np.isin(self._live_tid, bad_tids)
        self._live_feat, self._live_tid = self._live_feat[live], self._live_tid[live]
        self._live_uv = self._live_uv[live]

    def drop_track_of(self, feature_index: int) -> None:
        """Close the live track ending at this newest-frame feature (it fails a check)."""
        row = self._lookup(np.array([feature_index], np.int64))[0]
        if row >= 0:
            self._drop(self._live_tid[row:row + 1])

    def refine_window(self) -> WindowResult:
        """Levenberg-Marquardt on the window; returns the refined newest pose."""
        cam = self.camera
        fids = self.frames
        nfr = len(fids)
        W_cur = self.poses[fids[-1]]
        if nfr < 3 or len(self._obs_tid) == 0:
            return WindowResult(W_cur, float("nan"), float("nan"), 0, 0, 0, 0)
        R = np.stack([self.poses[f][:3, :3] for f in fids])
        t = np.stack([self.poses[f][:3, 3] for f in fids])
        order = np.argsort(self._obs_tid, kind="stable")   # by track, then in time
        tids, obs_p_a, counts = np.unique(self._obs_tid[order], return_inverse=True,
                                          return_counts=True)
        obs_p_a = obs_p_a.astype(np.int64)
        obs_f_a = np.searchsorted(np.array(fids), self._obs_fid[order]).astype(np.int64)
        obs_a = np.ascontiguousarray(self._obs_uv[order])
        p_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        # initial points from each track's newest observation (nearest, best depth)
        last = p_start[1:] - 1
        nw = obs_a[last]
        jf = obs_f_a[last]
        xc = triangulate(cam, nw[:, 0], nw[:, 1], nw[:, 2])
        X = np.einsum("nji,nj->ni", R[jf], xc - t[jf])
        finite = np.all(np.isfinite(X), axis=1)
        if self.reweighting:
            w = 1.0 / (np.abs(obs_a[:, 0] - cam.cu_px) / abs(cam.cu_px) + 0.05)
        else:
            w = np.ones(len(obs_a))
        w = np.where(finite[obs_p_a], w, 0.0)
        X = np.ascontiguousarray(np.where(finite[:, None], X, 0.0))
        free = np.arange(-1, nfr - 1, dtype=np.int64)   # the oldest pose is fixed
        n_free = nfr - 1
        args = (cam.f_px, cam.cu_px, cam.cv_px, cam.baseline_m)
        res = _residuals(*args, R, t, X, obs_f_a, obs_p_a, obs_a)
        cost0 = cost = robust_cost(res, w, self.huber_px)
        lam = 1e-4
        it = 0
        bad_obs = ~finite[obs_p_a]
        for it in range(1, self.iters + 1):
            if it == self.iters // 2 + 1:
                # the residual check half-way: failing tracks stop pulling on the poses
                e = np.sqrt(np.sum(res**2, axis=1))
                bad_p = np.unique(obs_p_a[e > self.drop_px])
                if len(bad_p):
                    bad_obs |= np.isin(obs_p_a, bad_p)
                    w = np.where(bad_obs, 0.0, w)
                    cost = robust_cost(res, w, self.huber_px)
            S, g, Hinv, gl, Hpl = reduced_system(*args, R, t, X, obs_f_a, obs_p_a, obs_a, w,
                                                 free, n_free, p_start, self.huber_px, lam)
            try:
                dp = np.linalg.solve(S, g)
            except np.linalg.LinAlgError:
                break
            if not np.all(np.isfinite(dp)):
                break
            dX = _back_substitute(dp, Hinv, gl, Hpl, obs_f_a, free, p_start)
            R_new = R.copy()
            t_new = t.copy()
            steps = dp.reshape(n_free, 6)
            R_new[1:] = so3_exp(steps[:, :3]) @ R[1:]
            t_new[1:] = t[1:] + steps[:, 3:]
            X_new = X + dX
            res_new = _residuals(*args, R_new, t_new, X_new, obs_f_a, obs_p_a, obs_a)
            cost_new = robust_cost(res_new, w, self.huber_px)
            if cost_new < cost:
                R, t, X, res = R_new, t_new, X_new, res_new
                small = cost - cost_new < 1e-6 * cost
                cost = cost_new
                lam = max(lam / 10.0, 1e-7)
                if small and it > self.iters // 2:
                    break
            else:
                lam *= 10.0
        for k, f in enumerate(fids):
            self.poses[f] = make_transform(R[k], t[k])
        # tracks whose residual is still large anywhere in the window are closed for good
        e = np.sqrt(np.sum(res**2, axis=1))
        bad_p = np.unique(obs_p_a[(e > self.drop_px) | bad_obs])
        if len(bad_p):
            self._drop(tids[bad_p])
        return WindowResult(self.poses[fids[-1]], cost0, cost, len(tids), len(obs_a),
                            len(bad_p), it)


def warm_up() -> None:
    """Compile (or load from the cache) the adjustment's kernels on a tiny problem."""
    cam = StereoCamera(500.0, 320.0, 240.0, 0.12, 640, 480)
    win = SlidingWindow(cam, size=3)
    win.reset(0, np.eye(4))
    pts = np.array([[0.5, 0.2, 5.0], [-0.4, 0.1, 6.0], [0.1, -0.3, 4.0]])
    T = make_transform(np.eye(3), np.array([0.0, 0.0, -0.1]))
    pose = np.eye(4)
    prev_obs = None
    for fid in (1, 2):
        new_pose = T @ pose
        cur = pts @ new_pose[:3, :3].T + new_pose[:3, 3]
        prev = pts @ pose[:3, :3].T + pose[:3, 3]
        f, cu, cv, b = cam.f_px, cam.cu_px, cam.cv_px, cam.baseline_m
        o = np.column_stack([f * cur[:, 0] / cur[:, 2] + cu, f * cur[:, 1] / cur[:, 2] + cv,
                             f * (cur[:, 0] - b) / cur[:, 2] + cu,
                             f * cur[:, 1] / cur[:, 2] + cv])
        pl = np.column_stack([f * prev[:, 0] / prev[:, 2] + cu, f * prev[:, 1] / prev[:, 2] + cv])
        pr = np.column_stack([f * (prev[:, 0] - b) / prev[:, 2] + cu, pl[:, 1]])
        idx = np.arange(3, dtype=np.int64)
        win.add_frame(fid, T, idx, idx, pl if prev_obs is None else prev_obs[:, :2], pr, o)
        prev_obs = o
        pose = new_pose
    win.refine_window()
