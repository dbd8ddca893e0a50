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
from dataclasses import dataclass, field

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


@dataclass
class SlidingWindow:
    """Feature tracks and the last ``size`` poses (world -> camera) of a stereo VO."""

    camera: StereoCamera
    size: int = 5
    iters: int = 4
    huber_px: float = 1.0
    drop_px: float = 2.0
    reweighting: bool = True
    frames: list[int] = field(default_factory=list)
    poses: dict[int, Array] = field(default_factory=dict)
    tracks: dict[int, list[tuple[int, Array]]] = field(default_factory=dict)
    live: dict[int, int] = field(default_factory=dict)
    _next_track: int = 0

    def reset(self, fid: int, W: Array) -> None:
        """Start afresh at frame fid with pose W (world -> camera), fixed; no tracks."""
        self.frames = [fid]
        self.poses = {fid: np.array(W, dtype=np.float64)}
        self.tracks = {}
        self.live = {}

    def track_lengths(self, idx_prev_left: NDArray[np.int64]) -> NDArray[np.int64]:
        """Observation count of the live track each previous-left feature continues (0: none)."""
        out = np.zeros(len(idx_prev_left), np.int64)
        for i, f in enumerate(idx_prev_left.tolist()):
            tid = self.live.get(f)
            if tid is not None:
                out[i] = len(self.tracks[tid])
        return out

    def add_frame(self, fid: int, T_k: Array, idx_pl: NDArray[np.int64],
                  idx_cl: NDArray[np.int64], uv_pl: Array, uv_pr: Array, obs: Array) -> None:
        """Append frame fid: its pose from the newest one and the increment T_k (previous ->
        current), and the inlier matches (feature indices, previous left/right views (M, 2),
        current (u_l, v_l, u_r, v_r) (M, 4)) as track observations."""
        prev = self.frames[-1]
        self.poses[fid] = T_k @ self.poses[prev]
        self.frames.append(fid)
        live: dict[int, int] = {}
        for m in range(len(idx_pl)):
            tid = self.live.get(int(idx_pl[m]))
            o = obs[m]
            if tid is not None:
                track = self.tracks.get(tid)
                if track is not None and track[-1][0] == prev:
                    d = track[-1][1][:2] - uv_pl[m]
                    if abs(d[0]) <= 2.0 and abs(d[1]) <= 2.0:
                        track.append((fid, o + np.array([d[0], d[1], d[0], d[1]])))
                        live[int(idx_cl[m])] = tid
                        continue
            tid = self._next_track
            self._next_track += 1
            first = np.array([uv_pl[m, 0], uv_pl[m, 1], uv_pr[m, 0], uv_pr[m, 1]])
            self.tracks[tid] = [(prev, first), (fid, o.copy())]
            live[int(idx_cl[m])] = tid
        self.live = live
        while len(self.frames) > self.size:
            old = self.frames.pop(0)
            del self.poses[old]
        first_fid = self.frames[0]
        for tid in list(self.tracks):
            track = self.tracks[tid]
            while track and track[0][0] < first_fid:
                track.pop(0)
            if len(track) < 2:
                del self.tracks[tid]

    def drop_track_of(self, feature_index: int) -> None:
        """Close the live track ending at this newest-frame feature (it fails a check)."""
        tid = self.live.pop(int(feature_index), None)
        if tid is not None:
            self.tracks.pop(tid, None)

    def refine_window(self) -> WindowResult:
        """Levenberg-Marquardt on the window; returns the refined newest pose."""
        cam = self.camera
        fids = self.frames
        col = {f: k for k, f in enumerate(fids)}
        nfr = len(fids)
        R = np.empty((nfr, 3, 3))
        t = np.empty((nfr, 3))
        for k, f in enumerate(fids):
            R[k] = self.poses[f][:3, :3]
            t[k] = self.poses[f][:3, 3]
        tids = list(self.tracks)
        W_cur = self.poses[fids[-1]]
        if nfr < 3 or not tids:
            return WindowResult(W_cur, float("nan"), float("nan"), len(tids), 0, 0, 0)
        obs_f, obs_p, rows = [], [], []
        X = np.empty((len(tids), 3))
        for p, tid in enumerate(tids):
            track = self.tracks[tid]
            for f, o in track:
                obs_f.append(col[f])
                obs_p.append(p)
                rows.append(o)
            # initial point from the newest observation (nearest, best depth)
            f, o = track[-1]
            xc = triangulate(cam, np.array([o[0]]), np.array([o[1]]), np.array([o[2]]))[0]
            j = col[f]
            X[p] = R[j].T @ (xc - t[j])
        obs_f_a = np.array(obs_f, np.int64)
        obs_p_a = np.array(obs_p, np.int64)
        obs_a = np.array(rows)
        finite = np.all(np.isfinite(X), axis=1)
        counts = np.bincount(obs_p_a, minlength=len(tids))
        p_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        if self.reweighting:
            w = 1.0 / (np.abs(obs_a[:, 0] - cam.cu_px) / abs(cam.cu_px) + 0.05)
        else:
            w = np.ones(len(obs_a))
        w = np.where(finite[obs_p_a], w, 0.0)
        X = np.where(finite[:, None], X, 0.0)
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
        bad = {tids[p] for p in bad_p.tolist()}
        for tid in bad:
            del self.tracks[tid]
        if bad:
            self.live = {k: v for k, v in self.live.items() if v not in bad}
        return WindowResult(self.poses[fids[-1]], cost0, cost, len(tids), len(obs_a),
                            len(bad), it)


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
