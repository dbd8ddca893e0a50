"""ANFIS (eqs 7.7-7.11) and hybrid learning, against hand computation and known surfaces."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mario_drift.anfis import Anfis, StepSizeRule, rmse, train_hybrid


def test_forward_pass_matches_a_hand_computed_2x2_example():
    # 2 inputs x 2 MFs: centres 0 and 1, sigma 0.5; input (0.25, 0.5)
    m = Anfis(centres=[[0.0, 1.0], [0.0, 1.0]], sigmas=[[0.5, 0.5], [0.5, 0.5]],
              consequents=[[1.0, 0.0, 0.0],    # rule (U11, U21): Z = A1
                           [0.0, 1.0, 0.0],    # rule (U11, U22): Z = A2
                           [0.0, 0.0, 2.0],    # rule (U12, U21): Z = 2
                           [1.0, 1.0, 1.0]])   # rule (U12, U22): Z = A1 + A2 + 1
    # eq 7.7 by hand: exp(-(x-c)^2 / (2 * 0.25))
    u11 = math.exp(-(0.25**2) / 0.5)        # 0.88250
    u12 = math.exp(-(0.75**2) / 0.5)        # 0.32465
    u21 = math.exp(-(0.5**2) / 0.5)         # 0.60653
    u22 = u21
    a = [u11 * u21, u11 * u22, u12 * u21, u12 * u22]          # eq 7.8
    s = sum(a)
    nb = [v / s for v in a]                                     # eq 7.9 (Jang)
    z = [0.25, 0.5, 2.0, 1.75]                                  # eq 7.10 per rule
    expected = sum(w * zi for w, zi in zip(nb, z, strict=True))  # eq 7.11
    assert m.predict(np.array([0.25, 0.5]))[0] == pytest.approx(expected, rel=1e-12)
    # by hand: α = (0.53526, 0.53526, 0.19691, 0.19691), Σα = 1.46435,
    # ᾱ = (0.36553, 0.36553, 0.13447, 0.13447): Z = 0.09138 + 0.18276 + 0.26894 + 0.23532
    assert expected == pytest.approx(0.77841, abs=1e-5)
    np.testing.assert_allclose(m.normalised_firing(np.array([[0.25, 0.5]]))[0], nb, rtol=1e-12)


def test_least_squares_recovers_known_consequents_on_noise_free_data():
    rng = np.random.default_rng(3)
    m = Anfis.initial(2, 5)
    truth = rng.normal(size=(25, 3))
    x = rng.uniform(0, 1, size=(2000, 2))
    y = Anfis(m.centres, m.sigmas, truth).predict(x)
    m.fit_consequents(x, y)
    np.testing.assert_allclose(m.consequents, truth, atol=1e-6)


def test_premise_gradient_matches_finite_differences():
    rng = np.random.default_rng(4)
    m = Anfis.initial(2, 3)
    m.consequents = rng.normal(size=m.consequents.shape)
    x = rng.uniform(0, 1, size=(200, 2))
    y = np.sin(3 * x[:, 0]) + x[:, 1]
    g_c, g_s = m.premise_gradient(x, y)

    def loss(mm: Anfis) -> float:
        return 0.5 * float(np.mean((mm.predict(x) - y) ** 2))

    h = 1e-6
    for arr_name, grad in (("centres", g_c), ("sigmas", g_s)):
        for idx in [(0, 0), (0, 2), (1, 1)]:
            p, q = m.copy(), m.copy()
            getattr(p, arr_name)[idx] += h
            getattr(q, arr_name)[idx] -= h
            fd = (loss(p) - loss(q)) / (2 * h)
            assert grad[idx] == pytest.approx(fd, rel=1e-4, abs=1e-9)


def test_hybrid_training_lowers_the_error_on_a_nonlinear_surface():
    rng = np.random.default_rng(5)

    def surface(x):
        return 1.0 - 0.3 * np.exp(-((x[:, 0] - 0.3) ** 2 + (x[:, 1] - 0.7) ** 2) / 0.02) \
            + 0.1 * np.sin(6 * x[:, 0])

    x = rng.uniform(0, 1, size=(800, 2))
    xv = rng.uniform(0, 1, size=(300, 2))
    y, yv = surface(x), surface(xv)
    init = Anfis.initial(2, 5)
    ls_only = init.copy()
    ls_only.fit_consequents(x, y)
    trained, hist = train_hybrid(init, x, y, xv, yv, epochs=80, patience=200)
    # the gradient pass on the premises improves on least squares alone (epoch 0)
    assert hist.train_rmse[-1] < 0.8 * hist.train_rmse[0]
    assert rmse(trained.predict(xv), yv) < 0.8 * rmse(ls_only.predict(xv), yv)
    assert not np.allclose(trained.centres, init.centres)


def test_early_stopping_returns_the_best_validation_epoch():
    rng = np.random.default_rng(6)
    x = rng.uniform(0, 1, size=(60, 2))
    y = x[:, 0] + rng.normal(0, 0.3, size=60)        # mostly noise: overfits quickly
    xv = rng.uniform(0, 1, size=(200, 2))
    yv = xv[:, 0]
    model, hist = train_hybrid(Anfis.initial(2, 5), x, y, xv, yv, epochs=300, patience=10)
    assert hist.val_rmse[hist.best_epoch] == min(hist.val_rmse)
    assert rmse(model.predict(xv), yv) == pytest.approx(min(hist.val_rmse), rel=1e-9)


@pytest.mark.parametrize(("errors", "factor"), [
    ([5, 4, 3, 2, 1], 1.1),          # 4 straight decreases
    ([1, 2, 1, 2, 1], 0.9),          # up-down twice: oscillation
    ([5, 4, 3, 2, 3], 1.0),
    ([1, 2, 3, 4, 5], 1.0),
    ([3, 2, 1], 1.0),                # too short to tell
])
def test_jang_step_size_rule(errors, factor):
    assert StepSizeRule().next(0.01, errors) == pytest.approx(0.01 * factor)


def test_bad_shapes_and_values_are_refused():
    with pytest.raises(ValueError, match="consequents"):
        Anfis(np.zeros((2, 5)), np.ones((2, 5)), np.zeros((24, 3)))
    with pytest.raises(ValueError, match="positive widths"):
        Anfis(np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        Anfis.initial().predict(np.zeros((3, 3)))
