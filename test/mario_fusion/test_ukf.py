"""The UKF's own shortcuts against filterpy, the library it is built on (no data needed)."""

from __future__ import annotations

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from mario_fusion.ekf import STATE_SIZE
from mario_fusion.ukf import Ukf, _mean_x, _residual_x, _SigmaPoints, propagate


def _state_and_covariance(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    x = rng.normal(0.0, 0.5, STATE_SIZE)
    x[3:6] = [0.1, -0.2, 3.0]  # roll, pitch, yaw (yaw near the ±π seam)
    a = rng.normal(0.0, 0.1, (STATE_SIZE, STATE_SIZE))
    return x, a @ a.T + 1e-3 * np.eye(STATE_SIZE)


def test_sigma_points_are_filterpys_merwe_points() -> None:
    rng = np.random.default_rng(0)
    for alpha, kappa, beta in ((0.001, 0.0, 2.0), (0.5, 1.0, 2.0)):
        x, P = _state_and_covariance(rng)
        ours = _SigmaPoints(STATE_SIZE, alpha=alpha, beta=beta, kappa=kappa)
        theirs = MerweScaledSigmaPoints(STATE_SIZE, alpha=alpha, beta=beta, kappa=kappa)
        np.testing.assert_allclose(ours.sigma_points(x, P), theirs.sigma_points(x, P),
                                   rtol=0, atol=1e-12)


def test_predict_is_filterpys_predict_with_the_ekf_transfer_function() -> None:
    rng = np.random.default_rng(1)
    x, P = _state_and_covariance(rng)
    q = np.diag(rng.uniform(0.001, 0.05, STATE_SIZE))
    alpha, kappa, beta, dt = 0.3, 0.0, 2.0, 0.04
    ours = Ukf(q, P, alpha=alpha, kappa=kappa, beta=beta)
    ours.state, ours.covariance = x.copy(), P.copy()
    ours.predict(dt)
    theirs = UnscentedKalmanFilter(
        dim_x=STATE_SIZE, dim_z=1, dt=dt, hx=None,
        fx=lambda s, d: propagate(s[None, :], d)[0],
        points=MerweScaledSigmaPoints(STATE_SIZE, alpha=alpha, beta=beta, kappa=kappa),
        x_mean_fn=_mean_x, residual_x=_residual_x)
    theirs.x, theirs.P, theirs.Q = x.copy(), P.copy(), q * dt
    theirs.predict()
    # Ukf wraps the angles after a step (as the EKF does); compare on the circle
    np.testing.assert_allclose(_residual_x(ours.state, theirs.x), 0.0, atol=1e-12)
    np.testing.assert_allclose(ours.covariance, theirs.P, rtol=1e-10, atol=1e-14)
