"""robot_localization's UKF variant on filterpy's UnscentedKalmanFilter and sigma points. Pure.

Same state, model, configuration, measurement handling and gates as :class:`mario_fusion.ekf.Ekf`
(``filter_type: ukf`` picks it; rl's ``alpha``, ``kappa``, ``beta`` set the sigma points).
Merwe's scaled sigma points (van der Merwe 2004; robot_localization's ukf.cpp): λ = α²(n + κ) − n,
2n + 1 points x, x ± columns of √((n + λ) P); weights Wm₀ = λ/(n + λ), Wc₀ = Wm₀ + 1 − α² + β,
Wᵢ = 1/(2(n + λ)). Prediction propagates every point through the EKF's transfer function
(eq 6.1) and adds Q·dt (robot_localization: processNoiseCovariance · delta); correction is
filterpy's update (K = Pxz S⁻¹, P −= K S Kᵀ). Angle members are averaged and differenced on
the circle. The Mahalanobis gate uses filterpy's S = Pzz + R before the update is applied.
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
from numpy.typing import NDArray

from mario_fusion.ekf import (
    _ANGLE_MASK,
    STATE_SIZE,
    Correction,
    Ekf,
    Measurement,
    _limit_step,
    measurement_covariance,
)
from mario_fusion.geometry import TAU

_ANGLE_IDX = np.flatnonzero(_ANGLE_MASK)


def _wrap(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return (a + math.pi) % TAU - math.pi


def _residual_x(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    d = np.subtract(a, b)
    d[..., _ANGLE_IDX] = _wrap(d[..., _ANGLE_IDX])
    return d


def _mean_x(sigmas: NDArray[np.float64], wm: NDArray[np.float64]) -> NDArray[np.float64]:
    ref = sigmas[0]
    return ref + wm @ _residual_x(sigmas, ref)


def propagate(sigmas: NDArray[np.float64], dt_s: float) -> NDArray[np.float64]:
    """Every row of ``sigmas`` (m, 15) moved ``dt_s`` by the EKF's model (eq 6.1), vectorised."""
    s = sigmas
    roll, pitch, yaw = s[:, 3], s[:, 4], s[:, 5]
    sr, cr, sp, cp = np.sin(roll), np.cos(roll), np.sin(pitch), np.cos(pitch)
    sy, cy = np.sin(yaw), np.cos(yaw)
    R = np.empty((len(s), 3, 3))
    R[:, 0] = np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=1)
    R[:, 1] = np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=1)
    R[:, 2] = np.stack([-sp, cp * sr, cp * cr], axis=1)
    d = dt_s
    out = s.copy()
    lin = s[:, 6:9] * d + s[:, 12:15] * (0.5 * d * d)
    out[:, 0:3] += np.einsum("nij,nj->ni", R, lin)
    vr, vp, vy = s[:, 9], s[:, 10], s[:, 11]
    tp, cpi = sp / cp, 1.0 / cp
    out[:, 3] += (vr + sr * tp * vp + cr * tp * vy) * d
    out[:, 4] += (cr * vp - sr * vy) * d
    out[:, 5] += (sr * cpi * vp + cr * cpi * vy) * d
    out[:, 6:9] += s[:, 12:15] * d
    return out


def _ut(sigmas: NDArray[np.float64], wm: NDArray[np.float64], wc: NDArray[np.float64],
        noise: NDArray[np.float64], mean_fn, residual_fn
        ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """filterpy's unscented_transform, vectorised over the points (same formulas)."""
    x = mean_fn(sigmas, wm)
    y = residual_fn(sigmas, x)
    return x, (y.T * wc) @ y + noise


class _SigmaPoints(MerweScaledSigmaPoints):
    """filterpy's scaled sigma points, its 2n + 1 rows x, x + U_k, x − U_k (U = the upper
    Cholesky factor of (n + λ) P) built in one expression: filterpy's loop over the columns
    was a quarter of a UKF replay of robot_localization's bag 1."""

    def sigma_points(self, x, P):
        x = np.asarray(x, dtype=np.float64).reshape(self.n)
        lambda_ = self.alpha**2 * (self.n + self.kappa) - self.n
        U = self.sqrt((lambda_ + self.n) * np.atleast_2d(P))
        return np.vstack([x, x + U, x - U])


class _Ukf(UnscentedKalmanFilter):
    """filterpy's UKF with the cross variance in one vectorised call."""

    def cross_variance(self, x, z, sigmas_f, sigmas_h):
        dx = self.residual_x(sigmas_f, x)
        dz = self.residual_z(sigmas_h, z)
        return (dx.T * self.Wc) @ dz


def _no_fx(x: NDArray[np.float64], dt: float) -> NDArray[np.float64]:  # Ukf.predict propagates
    return x


class Ukf(Ekf):
    """The UKF with :class:`Ekf`'s interface (state, covariance, process, correct)."""

    def __init__(self, process_noise: NDArray[np.float64],
                 initial_covariance: NDArray[np.float64], two_d_mode: bool = False,
                 alpha: float = 0.001, kappa: float = 0.0, beta: float = 2.0) -> None:
        # x ± columns of the root (angles beyond ±π are fine: the model and the
        # residuals work on the circle).
        self.points = _SigmaPoints(STATE_SIZE, alpha=alpha, beta=beta, kappa=kappa)
        self._ukf = _Ukf(dim_x=STATE_SIZE, dim_z=1, dt=0.0, hx=None, fx=_no_fx,
                         points=self.points, x_mean_fn=_mean_x, residual_x=_residual_x)
        super().__init__(process_noise, initial_covariance, two_d_mode)

    def predict(self, dt_s: float) -> None:
        """Sigma points through the model, their weighted mean and covariance + Q·dt."""
        if dt_s <= 0.0:
            return
        # filterpy's predict with our transfer function, less its last step (sigma points
        # drawn again from the prior, which correct() draws itself from the current state)
        p = self.points
        sigmas_f = propagate(p.sigma_points(self.state, self.covariance), dt_s)
        self.state, self.covariance = _ut(sigmas_f, p.Wm, p.Wc, self.process_noise * dt_s,
                                          _mean_x, _residual_x)
        self._post_step()

    def correct(self, m: Measurement) -> Correction:
        """filterpy's update with h = the members in ``m.mask`` (gate first, as the EKF)."""
        if m.indices is not None and m.checked_covariance is not None:
            idx, R = m.indices, m.checked_covariance
        else:
            idx = np.flatnonzero(m.mask)
            R = measurement_covariance(m, idx) if idx.size else None
        if R is None or idx.size == 0:
            return Correction(False, "empty_mask")
        u = self._ukf
        u.x = self.state.copy()
        u.P = self.covariance.copy()
        u.sigmas_f = self.points.sigma_points(u.x, u.P)  # from the current (corrected) state
        angles = _ANGLE_MASK[idx]

        def residual_z(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
            d = np.subtract(a, b)
            if angles.any():
                d[..., angles] = _wrap(d[..., angles])
            return d

        def mean_z(sigmas: NDArray[np.float64], wm: NDArray[np.float64]) -> NDArray[np.float64]:
            ref = sigmas[0]
            return ref + wm @ residual_z(sigmas, ref)

        def hx(x: NDArray[np.float64]) -> NDArray[np.float64]:
            return x[idx]

        u.residual_z, u.z_mean = residual_z, mean_z
        sigmas_h = u.sigmas_f[:, idx]
        zp, S = _ut(sigmas_h, u.Wm, u.Wc, R, mean_z, residual_z)
        innovation = residual_z(m.z[idx], zp)
        try:
            S_inv = np.linalg.inv(S)
        except np.linalg.LinAlgError:
            return Correction(False, "singular_innovation")
        d2 = float(innovation.dot(S_inv.dot(innovation)))
        if not d2 < m.mahalanobis_threshold * m.mahalanobis_threshold:
            return Correction(False, "mahalanobis", d2)
        if m.max_step_m < math.inf:
            Pxz = u.cross_variance(u.x, zp, u.sigmas_f, sigmas_h)
            _, R = _limit_step(Pxz, S - R, R, innovation, Pxz @ S_inv, m.max_step_m)
        u.update(m.z[idx], R=R, hx=hx, UT=_ut)
        self.state = np.asarray(u.x, dtype=np.float64)
        self.covariance = np.asarray(u.P, dtype=np.float64)
        self._post_step()
        return Correction(True, None, d2)
