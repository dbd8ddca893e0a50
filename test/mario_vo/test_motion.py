"""3-point RANSAC + Gauss-Newton on synthetic 3-D/2-D correspondences with known motion."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mario_vo.camera import StereoCamera
from mario_vo.geometry import make_transform, project_stereo, rotation_angle_rad, so3_exp
from mario_vo.motion import estimate_motion

CAM = StereoCamera.zed_vga()


def _scene(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.column_stack([rng.uniform(-4, 4, n), rng.uniform(-1.5, 0.5, n),
                            rng.uniform(2, 25, n)])


def _solve(X: np.ndarray, obs: np.ndarray, rng: np.random.Generator):
    return estimate_motion(CAM, X, obs, ransac_iters=200, inlier_threshold_px=2.0, gn_iters=12,
                           ransac_gn_iters=5, reweighting=True, min_inliers=6, rng=rng)


@settings(max_examples=15, deadline=None)
@given(st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3),
       st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3), st.integers(0, 1000))
def test_recovers_the_motion_despite_a_third_of_outliers(w: list[float], t: list[float],
                                                         seed: int) -> None:
    rng = np.random.default_rng(seed)
    X = _scene(rng, 150)
    T = make_transform(so3_exp(np.array(w)), np.array(t))
    obs = project_stereo(CAM, X @ T[:3, :3].T + T[:3, 3])
    obs += rng.normal(0, 0.2, obs.shape)
    bad = rng.random(150) < 0.33
    obs[bad] += rng.uniform(-40, 40, (int(bad.sum()), 4))
    est = _solve(X, obs, rng)
    assert est.ok
    # ~100 inliers at 0.2 px: unweighted least squares would be good to ~0.3 mrad; libviso2's
    # weights (x20 on the centre column, ~x1 at the borders) give up some roll precision
    # (hypothesis found 1.3 mrad at zero motion), so 3 mrad; a wrong solution is off by 10+
    assert np.linalg.norm(est.T[:3, 3] - T[:3, 3]) < 0.01
    assert rotation_angle_rad(est.T[:3, :3] @ T[:3, :3].T) < 3e-3
    assert not np.any(est.inliers & bad & (np.abs(obs - project_stereo(
        CAM, X @ T[:3, :3].T + T[:3, 3])).max(axis=1) > 3.0))
    assert est.inliers[~bad].mean() > 0.95


def test_too_few_points_fail() -> None:
    rng = np.random.default_rng(0)
    X = _scene(rng, 5)
    est = _solve(X, project_stereo(CAM, X), rng)
    assert not est.ok and np.all(np.isnan(est.covariance))


def test_covariance_matches_the_spread_of_repeated_estimates() -> None:
    """sigma^2 (J^T J)^-1 against a Monte Carlo of 40 noisy solves of the same motion:
    the predicted translation standard deviations agree within a factor of two (measured
    0.77-1.0; the plain sigma^2 (J^T J)^-1, which ignores libviso2's weights, gave 0.3-0.4)."""
    rng = np.random.default_rng(4)
    X = _scene(rng, 80)
    T = make_transform(so3_exp(np.array([0.0, 0.02, 0.0])), np.array([0.05, 0.0, -0.3]))
    clean = project_stereo(CAM, X @ T[:3, :3].T + T[:3, 3])
    ts, covs = [], []
    for _ in range(40):
        est = _solve(X, clean + rng.normal(0, 0.5, clean.shape), rng)
        ts.append(est.T[:3, 3])
        # the twist's rho = t + [t]x phi-part; at this small rotation rho ~ dt, close enough
        covs.append(est.covariance[:3, :3])
    empirical = np.std(np.array(ts), axis=0)
    predicted = np.sqrt(np.diag(np.mean(covs, axis=0)))
    ratio = predicted / empirical
    assert np.all((ratio > 0.5) & (ratio < 2.0)), (predicted, empirical)


def test_huber_final_fit_resists_inliers_pulled_near_the_gate() -> None:
    """15 of 80 points carry a coherent 1.2 px sideways shift in both images (norm 1.7 px,
    inside the 2 px gate, as a canopy edge sliding over the sky does): plain least squares
    (libviso2's fit) follows them; Huber weights at 0.5 px bound their pull, so the motion
    error falls (measured 0.5x over these seeds; an M-estimator's bias scales roughly with
    huber_px / e ~ 0.3, so 0.65x leaves room and still fails a fit that ignores the weights)."""
    errors: dict[float, list[float]] = {0.0: [], 0.5: []}
    for seed in range(10):
        rng = np.random.default_rng(seed)
        X = _scene(rng, 80)
        T = make_transform(so3_exp(np.array([0.0, 0.03, 0.0])), np.array([0.02, 0.0, -0.3]))
        obs = project_stereo(CAM, X @ T[:3, :3].T + T[:3, 3]) + rng.normal(0, 0.1, (80, 4))
        obs[:15, 0] += 1.2
        obs[:15, 2] += 1.2
        for huber_px in errors:
            est = estimate_motion(CAM, X, obs, ransac_iters=200, inlier_threshold_px=2.0,
                                  gn_iters=12, ransac_gn_iters=5, reweighting=True,
                                  min_inliers=6, rng=np.random.default_rng(seed),
                                  final_huber_px=huber_px)
            assert est.ok and est.inliers[:15].all()     # the gate keeps them in both fits
            errors[huber_px].append(rotation_angle_rad(est.T[:3, :3] @ T[:3, :3].T))
    plain, huber = np.mean(errors[0.0]), np.mean(errors[0.5])
    assert plain > 2e-4            # the shifted points do bias the plain fit (~ 1 mrad)
    assert huber < 0.65 * plain, (plain, huber)
