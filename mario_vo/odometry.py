"""Frame-to-frame stereo odometry (thesis ch. 7, libviso2 VisualOdometryStereo::process).

``StereoOdometry.process(left, right)`` takes one rectified grayscale pair and returns a
``FrameResult``: the increment T_k (previous -> current left optical frame), the chained pose
C_k = C_{k-1} T_k^-1 (eq 7.2), the inlier percentage, the reprojection error (eqs 7.4-7.5), the
match count and a covariance. A bad pair yields ``failed=True`` with a reason; the pose is then
left as it was and the next good pair starts matching afresh.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from mario_vo.camera import StereoCamera
from mario_vo.errors import StereoImageError
from mario_vo.features import Features, detect
from mario_vo.geometry import (
    chain_pose,
    invert_transform,
    orthonormalize,
    project_stereo,
    reprojection_error,
    triangulate,
)
from mario_vo.matching import (
    IntArray,
    bucket,
    circular_match,
    neighbour_consistent,
    sparse_selection,
)
from mario_vo.motion import MotionEstimate, estimate_motion
from mario_vo.params import VoParams
from mario_vo.refine import refine_views
from mario_vo.window import SlidingWindow

Array = NDArray[np.float64]


@dataclass(frozen=True)
class FrameResult:
    """One stereo pair's outcome.

    T_k: (4, 4) increment, X_cur = R X_prev + t (identity on failure); pose: (4, 4) C_k of the
    left optical frame in the first frame's; covariance: (6, 6) of T_k's left-perturbation twist
    (rho m, phi rad), NaN on failure; matches: circular matches after bucketing (RANSAC input);
    inliers; inlier_pct = 100 inliers / matches; reprojection_error_px: eq 7.5 over the inliers;
    ms: processing time; failed / reason.
    """

    T_k: Array
    pose: Array
    covariance: Array
    matches: int
    inliers: int
    inlier_pct: float
    reprojection_error_px: float
    ms: float
    failed: bool
    reason: str
    features_left: int = 0
    features_right: int = 0


def to_gray(image: NDArray[np.uint8], encoding: str = "mono8") -> NDArray[np.uint8]:
    """A (H, W) uint8 grayscale image from mono8 / rgb8 / bgr8 arrays, C-contiguous and
    writable. numba specialises the kernels on those flags: a read-only message buffer (what
    a ROS Image or a bag gives) made a drive's VO compile a second copy of ``refine_views``
    at its second frame, 15 s under load, after :func:`mario_vo.kernels.warm_up` had
    compiled the writable one (a CI drive lost four pairs to it on 22 Dec)."""
    img = np.asarray(image)
    if img.dtype != np.uint8:
        msg = f"images must be uint8, got dtype {img.dtype}"
        raise StereoImageError(msg)
    if img.ndim == 3 and img.shape[2] == 3:
        code = cv2.COLOR_BGR2GRAY if encoding.lower().startswith("bgr") else cv2.COLOR_RGB2GRAY
        return cv2.cvtColor(np.ascontiguousarray(img), code)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim == 2:
        if img.flags.c_contiguous and img.flags.writeable:
            return img
        return np.array(img, order="C")  # a copy: about 30 µs for a VGA image
    msg = f"images must be (H, W) or (H, W, 3), got shape {img.shape}"
    raise StereoImageError(msg)


@dataclass(frozen=True)
class _Matches:
    """Matches of one attempt: X (M, 3) previous points, obs (M, 4) current (u_l, v_l, u_r,
    v_r), uv_pl / uv_pr (M, 2) previous views, idx_pl / idx_cl feature indices of the previous
    and current left views."""

    X: Array
    obs: Array
    uv_pl: Array
    uv_pr: Array
    idx_pl: IntArray
    idx_cl: IntArray


@dataclass
class _Reference:
    cam: StereoCamera
    left: Features
    right: Features
    left_img: NDArray[np.uint8]
    right_img: NDArray[np.uint8]


@dataclass
class _Keyframe:
    """The pair later pairs are matched against (keyframe_max_frames > 1), its pose C and how
    many pairs have been matched against it."""

    ref: _Reference
    pose: Array
    matched: int = 0


@dataclass
class StereoOdometry:
    """Stateful stereo VO (pure numpy/OpenCV): call ``process`` once per rectified pair."""

    camera: StereoCamera
    params: VoParams = field(default_factory=VoParams)
    pose: Array = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        self._ref: _Reference | None = None
        self._key: _Keyframe | None = None
        self._last_T: Array | None = None
        self._last_matches = 0
        self._rng = np.random.default_rng(self.params.seed)
        self._fid = -1
        p = self.params
        self._window = (SlidingWindow(self.camera, size=p.window_size, iters=p.window_iters,
                                      huber_px=p.window_huber_px,
                                      drop_px=p.inlier_threshold_px, reweighting=p.reweighting)
                        if p.window_size >= 3 else None)

    @property
    def has_reference(self) -> bool:
        """Whether the next pair will be matched against a stored one."""
        return self._ref is not None

    def reseed(self, key: int) -> None:
        """Take the RANSAC and bucketing draws from (``params.seed``, ``key``) from here on:
        with the frame's stamp as key a frame's draws no longer depend on how many frames
        (or failed ones) came before it. A negative key (a stamp before the epoch) is taken
        modulo 2⁶⁴: numpy's seeds must be non-negative."""
        self._rng = np.random.default_rng([self.params.seed, key % 2**64])

    def reset(self) -> None:
        """Forget the reference pair (the next pair initialises); the pose is kept."""
        self._ref = None
        self._key = None
        self._last_T = None

    def _fail(self, t0: float, reason: str, nl: int = 0, nr: int = 0, matches: int = 0
              ) -> FrameResult:
        self._last_T = None
        self._key = None
        if self._window is not None:
            # the window restarts at this frame, anchored (fixed) at the unchanged pose
            self._window.reset(self._fid, invert_transform(self.pose))
        return FrameResult(np.eye(4), self.pose.copy(), np.full((6, 6), np.nan), matches, 0,
                           0.0, float("nan"), (time.perf_counter() - t0) * 1e3, True, reason,
                           nl, nr)

    def _bad_image(self, img: NDArray[np.uint8], side: str) -> str | None:
        sample = np.ascontiguousarray(img[::4, ::4])
        std = float(cv2.meanStdDev(sample)[1][0, 0])  # numpy's std took 4x as long
        if std < self.params.blank_std:
            kind = "black" if float(sample.mean()) < self.params.black_mean else "blank"
            return f"{kind} {side} image (grey std {std:.2f} < {self.params.blank_std})"
        return None

    def _circle(self, ref: _Reference, cur: _Reference,
                subsets: tuple[IntArray, IntArray, IntArray, IntArray] | None,
                predict: Array | None) -> _Matches:
        """Circular matches -> checked, bucketed, refined (previous points (M, 3), current
        obs (M, 4), the four views and the feature indices)."""
        p = self.params
        cam = ref.cam
        fl, fr = cur.left, cur.right
        scale = 2 if p.half_resolution else 1
        radius = p.match_radius // scale
        tol_g = max(1, -(-p.match_disp_tolerance // scale))
        slack_g = max(1, int(np.ceil(p.match_predict_tolerance / scale)))

        predict_right = None
        if predict is not None:
            T = predict

            def predict_right(i0: IntArray, m1: IntArray) -> Array:
                X = triangulate(cam, ref.left.uv[i0, 0], ref.left.uv[i0, 1],
                                ref.right.uv[m1, 0])
                ok = np.isfinite(X[:, 2])
                X = np.where(ok[:, None], X, 1.0)
                P = X @ T[:3, :3].T + T[:3, 3]
                ok &= P[:, 2] > 0.05
                uv4 = project_stereo(cam, P)
                return np.where(ok[:, None], uv4 / scale, np.nan)

        quad = circular_match(ref.left, ref.right, fl, fr, max_disp=radius, tol=tol_g,
                              radius=radius, slack=slack_g, predict_right=predict_right,
                              subsets=subsets)
        idx_pl, idx_cl = quad.prev_left, quad.cur_left
        uv_pl = ref.left.uv[idx_pl]
        uv_pr = ref.right.uv[quad.prev_right]
        uv_cl = fl.uv[idx_cl]
        uv_cr = fr.uv[quad.cur_right]
        tol = float(p.match_disp_tolerance)
        good = ((uv_pl[:, 0] - uv_pr[:, 0] >= p.min_disparity_px)
                & (uv_cl[:, 0] - uv_cr[:, 0] >= p.min_disparity_px)
                & (np.abs(uv_pl[:, 1] - uv_pr[:, 1]) <= tol)
                & (np.abs(uv_cl[:, 1] - uv_cr[:, 1]) <= tol))
        sel = np.nonzero(good)[0]
        if subsets is None:
            consistent = neighbour_consistent(uv_pl[sel], uv_cl[sel],
                                              uv_pl[sel, 0] - uv_pr[sel, 0],
                                              uv_cl[sel, 0] - uv_cr[sel, 0], p.match_binsize // 2,
                                              p.outlier_flow_tolerance, p.outlier_disp_tolerance)
            sel = sel[consistent]
            priority = None
            if self._window is not None:
                # matches that continue a live track are kept first (long tracks)
                priority = self._window.track_lengths(idx_pl[sel])
            keep = bucket(uv_pl[sel], p.bucket_width, p.bucket_height, p.max_features,
                          self._rng, priority=priority)
            sel = sel[keep]
        uv_pl, uv_pr, uv_cl, uv_cr = uv_pl[sel], uv_pr[sel], uv_cl[sel], uv_cr[sel]
        idx_pl, idx_cl = idx_pl[sel], idx_cl[sel]
        if subsets is None and p.refinement > 0:
            uv_pl, uv_pr, uv_cl, uv_cr, ok = self._refine(ref, cur, uv_pl, uv_pr, uv_cl, uv_cr)
            idx_pl, idx_cl = idx_pl[ok], idx_cl[ok]
        X = triangulate(cam, uv_pl[:, 0], uv_pl[:, 1], uv_pr[:, 0])
        obs = np.column_stack([uv_cl[:, 0], uv_cl[:, 1], uv_cr[:, 0], uv_cr[:, 1]])
        return _Matches(X, obs, uv_pl, uv_pr, idx_pl, idx_cl)

    def _dense(self, ref: _Reference, cur: _Reference, T_pred: Array
               ) -> tuple[_Matches, MotionEstimate]:
        """Dense circular matching around T_pred's prediction, then RANSAC + refinement."""
        p = self.params
        m = self._circle(ref, cur, subsets=None, predict=T_pred)
        X, obs = m.X, m.obs
        if len(X) < p.min_matches:
            return m, MotionEstimate(np.eye(4), np.zeros(len(X), bool),
                                     np.full((6, 6), np.nan), float("nan"), False)
        est = estimate_motion(ref.cam, X, obs, ransac_iters=p.ransac_iters,
                              inlier_threshold_px=p.inlier_threshold_px, gn_iters=p.gn_iters,
                              ransac_gn_iters=p.ransac_gn_iters, reweighting=p.reweighting,
                              min_inliers=p.min_matches, rng=self._rng, T_init=T_pred,
                              final_huber_px=p.final_huber_px)
        return m, est

    def _trustworthy(self, attempt: tuple[_Matches, MotionEstimate]) -> bool:
        """A constant-velocity attempt is kept when it matched at least half as many features
        as the last good frame and half of them are inliers; else the sparse pass runs."""
        m, est = attempt
        n = len(m.X)
        return bool(est.ok and n >= 0.5 * self._last_matches
                    and est.inliers.sum() >= 0.5 * n)

    def _refine(self, ref: _Reference, cur: _Reference, uv_pl: Array, uv_pr: Array,
                uv_cl: Array, uv_cr: Array
                ) -> tuple[Array, Array, Array, Array, NDArray[np.bool_]]:
        """All views against the integer previous-left position; drop matches that do not
        refine (minimum on the search border) and re-check the stereo rows."""
        sub = self.params.refinement >= 2
        src = np.rint(uv_pl).astype(np.int64)
        (pr, ok1), (cl, ok2), (cr, ok3) = refine_views(
            ref.left_img, src, [(ref.right_img, uv_pr), (cur.left_img, uv_cl),
                                (cur.right_img, uv_cr)], sub)
        pl = src.astype(np.float64)
        tol = float(self.params.match_disp_tolerance)
        ok = (ok1 & ok2 & ok3 & (np.abs(pl[:, 1] - pr[:, 1]) <= tol)
              & (np.abs(cl[:, 1] - cr[:, 1]) <= tol)
              & (pl[:, 0] - pr[:, 0] >= self.params.min_disparity_px)
              & (cl[:, 0] - cr[:, 0] >= self.params.min_disparity_px))
        return pl[ok], pr[ok], cl[ok], cr[ok], ok

    def process(self, left: NDArray[np.uint8], right: NDArray[np.uint8],
                camera: StereoCamera | None = None) -> FrameResult:
        """Estimate the motion from the previous good pair to this one (grayscale uint8)."""
        t0 = time.perf_counter()
        p = self.params
        self._fid += 1
        left = to_gray(left)
        right = to_gray(right)
        if camera is not None and camera != self.camera:
            self.camera = camera
            if self._ref is not None:
                self.reset()
                return self._fail(t0, "camera model changed; matching restarts")
        cam = self.camera
        if left.shape != right.shape:
            self.reset()
            return self._fail(t0, f"size mismatch: left {left.shape[1]}x{left.shape[0]}, "
                                  f"right {right.shape[1]}x{right.shape[0]}")
        if left.shape != (cam.height, cam.width):
            self.reset()
            return self._fail(t0, f"image size {left.shape[1]}x{left.shape[0]} does not match "
                                  f"the camera model {cam.width}x{cam.height}")
        for img, side in ((left, "left"), (right, "right")):
            bad = self._bad_image(img, side)
            if bad:
                self.reset()
                return self._fail(t0, bad)
        fl = detect(left, p.nms_n, p.nms_tau, p.half_resolution)
        fr = detect(right, p.nms_n, p.nms_tau, p.half_resolution)
        ref = self._ref
        cur = _Reference(cam, fl, fr, left, right)
        self._ref = cur
        if ref is None:
            return self._fail(t0, "no previous pair (initialising)", len(fl), len(fr))
        scale = 2 if p.half_resolution else 1
        attempt = None
        key = self._key
        if key is None:   # after a failure or a reset: the previous pair
            key = self._key = _Keyframe(ref, self.pose.copy())
        keyed = None
        if key.ref is not ref and self._last_T is not None:
            # a keyframe further back: match it at the motion predicted since it; when that
            # does not hold, the previous pair becomes the keyframe and is matched below
            T_pred = orthonormalize(self._last_T @ invert_transform(self.pose) @ key.pose)
            keyed = self._dense(key.ref, cur, T_pred)
            if self._trustworthy(keyed):
                attempt = keyed
            else:
                keyed = None
                key = self._key = _Keyframe(ref, self.pose.copy())
        cv_attempt = None
        if attempt is None and self._last_T is not None:
            # constant-velocity prediction first; the sparse pass only when it does not hold
            cv_attempt = self._dense(ref, cur, self._last_T)
            if self._trustworthy(cv_attempt):
                attempt = cv_attempt
        if attempt is None:
            sparse = tuple(sparse_selection(f, max(4, p.match_binsize // scale))
                           for f in (ref.left, ref.right, fl, fr))
            ms = self._circle(ref, cur, subsets=sparse, predict=None)
            X_s, obs_s = ms.X, ms.obs
            T_pred = None
            if len(X_s) >= p.min_matches:
                est_s = estimate_motion(cam, X_s, obs_s, ransac_iters=p.sparse_ransac_iters,
                                        inlier_threshold_px=p.inlier_threshold_px,
                                        gn_iters=p.gn_iters, ransac_gn_iters=p.ransac_gn_iters,
                                        reweighting=p.reweighting, min_inliers=p.min_matches,
                                        rng=self._rng, T_init=self._last_T)
                if est_s.ok:
                    T_pred = est_s.T
            if T_pred is not None:
                attempt = self._dense(ref, cur, T_pred)
            # keep whichever attempt explains more matches
            if cv_attempt is not None and cv_attempt[1].ok and (
                    attempt is None or not attempt[1].ok
                    or cv_attempt[1].inliers.sum() > attempt[1].inliers.sum()):
                attempt = cv_attempt
            if attempt is None:
                return self._fail(t0, f"sparse pass found no consistent motion "
                                      f"({len(X_s)} matches)", len(fl), len(fr), len(X_s))
        m, est = attempt
        X, uv_cl = m.X, m.obs[:, :2]
        n = len(X)
        if n < p.min_matches:
            return self._fail(t0, f"too few matches ({n} < {p.min_matches})", len(fl), len(fr), n)
        if not est.ok:
            return self._fail(t0, f"too few inliers (< {p.min_matches} of {n} matches)",
                              len(fl), len(fr), n)
        n_in = int(est.inliers.sum())
        eps = reprojection_error(cam, est.T, X[est.inliers], uv_cl[est.inliers])
        T_k = est.T
        if keyed is not None:
            # est.T is keyframe -> current: the pose comes from the keyframe's, and T_k is
            # the increment from the previous pose to it
            # (orthonormalised: these products would otherwise compound rounding off SO(3)
            # from pair to pair, through the prediction, into metres within a few hundred)
            pose = orthonormalize(chain_pose(key.pose, est.T))
            T_k = orthonormalize(invert_transform(pose) @ self.pose)
            self.pose = pose
        elif self._window is not None:
            inl = est.inliers
            self._window.add_frame(self._fid, est.T, m.idx_pl[inl], m.idx_cl[inl],
                                   m.uv_pl[inl], m.uv_pr[inl], m.obs[inl])
            W_k = self._window.refine_window().W_cur
            # the increment that chains the published pose to the refined one; the pose is
            # taken from the window itself (chaining W_k C_{k-1} through invert_transform
            # would double any rounding non-orthogonality every frame)
            T_k = W_k @ self.pose
            self.pose = invert_transform(W_k)
        else:
            self.pose = chain_pose(self.pose, T_k)
        key.matched += 1
        if key.matched >= p.keyframe_max_frames:
            self._key = _Keyframe(cur, self.pose.copy())
        self._last_T = T_k if keyed is not None else est.T
        self._last_matches = n
        return FrameResult(T_k, self.pose.copy(), est.covariance, n, n_in, 100.0 * n_in / n,
                           eps, (time.perf_counter() - t0) * 1e3, False, "", len(fl), len(fr))
