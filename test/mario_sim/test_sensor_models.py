"""Sensor models: Gauss-Markov bias statistics (eqs 4.1-4.2), geodesy, quantisation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mario_sim import sensor_models as sm


def test_gauss_markov_has_the_stationary_std_and_correlation_time():
    gm = sm.GaussMarkov(sigma=0.1, tau_s=5.0)
    rng = np.random.default_rng(1)
    b = gm.initial(2000, rng)
    dt = 0.5
    series = []
    for _ in range(40):
        b = gm.step(b, dt, rng)
        series.append(b.copy())
    s = np.array(series)
    assert s.std() == pytest.approx(0.1, rel=0.05)
    # lag-1 autocorrelation of a first-order process = exp(−dt/τ)
    rho = np.mean(s[1:] * s[:-1]) / np.mean(s * s)
    assert rho == pytest.approx(math.exp(-dt / 5.0), abs=0.02)


def test_imu_at_rest_reads_truth_plus_bounded_noise():
    model = sm.ImuModel(sm.ImuNoise(), np.random.default_rng(0))
    quat = np.array([1.0, 0, 0, 0])
    g = np.array([0, 0, 9.81])
    samples = [model.measure(np.zeros(3), g, quat, 0.02) for _ in range(500)]
    gyro = np.array([s[0] for s in samples])
    accel = np.array([s[1] for s in samples])
    assert np.abs(gyro.mean(0)).max() < 0.01
    np.testing.assert_allclose(accel.mean(0), g, atol=0.08)
    q = np.array([s[2] for s in samples])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0)
    yaw = 2 * np.arctan2(q[:, 3], q[:, 0])
    assert np.abs(yaw).max() < math.radians(6)


def test_enu_geodetic_round_trip_and_scale():
    datum = sm.GeodeticDatum(53.0, -6.0, 50.0)
    lat, _lon, alt = sm.enu_to_geodetic(0.0, 1000.0, 2.0, datum)
    # one arc-minute of latitude is one nautical mile (1852 m) to 0.3 %
    assert (lat - 53.0) * 60 * 1852 == pytest.approx(1000.0, rel=3e-3)
    e, n, u = sm.geodetic_to_enu(*sm.enu_to_geodetic(123.0, -45.0, 1.5, datum), datum)
    assert (e, n, u) == pytest.approx((123.0, -45.0, 1.5), abs=1e-6)
    assert alt == pytest.approx(52.0)


def test_quantise_to_servo_ticks():
    tick = math.radians(0.325)
    np.testing.assert_allclose(sm.quantise(np.array([0.4 * tick, 0.6 * tick]), tick), [0, tick])


def test_bad_noise_figures_are_refused():
    with pytest.raises(ValueError, match="gyro_noise_rad_s"):
        sm.ImuNoise(gyro_noise_rad_s=-1.0)


# -- noise statistics against their parameters (eqs 4.1-4.2) -------------------------------
# An ensemble of independent IMUs at rest: the output y_k = b_k + w_k of one axis has the
# autocovariance C(0) = σ_B² + σ_w² and C(L) = σ_B² exp(−L·dt/τ) for L > 0 (white noise w,
# first-order Gauss-Markov bias b). The figures are chosen so that all three show within a
# few seconds of samples; the model is the twin's, only the numbers differ from the Razor's.
_DT_S = 0.02
_NOISE = sm.ImuNoise(gyro_noise_rad_s=0.01, gyro_bias_rad_s=0.02, gyro_bias_tau_s=1.0,
                     accel_noise_m_s2=0.05, accel_bias_m_s2=0.1, accel_bias_tau_s=2.0)


def _rest_series(n_models: int = 300, n_samples: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """(models, samples, 3) gyro and accel readings of IMUs at rest, gravity removed."""
    g = np.array([0.0, 0.0, 9.81])
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    gyro = np.empty((n_models, n_samples, 3))
    accel = np.empty((n_models, n_samples, 3))
    for m in range(n_models):
        model = sm.ImuModel(_NOISE, np.random.default_rng(1000 + m))
        for k in range(n_samples):
            gyro[m, k], a, _ = model.measure(np.zeros(3), g, quat, _DT_S)
            accel[m, k] = a - g
    return gyro, accel


def _autocovariance(y: np.ndarray, lag: int) -> float:
    """Ensemble autocovariance at ``lag`` samples, pooled over models, time and axes."""
    return float(np.mean(y[:, lag:] * y[:, : y.shape[1] - lag])) if lag else float(np.mean(y * y))


@pytest.fixture(scope="module")
def rest_series() -> tuple[np.ndarray, np.ndarray]:
    return _rest_series()


@pytest.mark.parametrize(("axis", "white", "sigma_b", "tau_s"), [
    (0, _NOISE.gyro_noise_rad_s, _NOISE.gyro_bias_rad_s, _NOISE.gyro_bias_tau_s),
    (1, _NOISE.accel_noise_m_s2, _NOISE.accel_bias_m_s2, _NOISE.accel_bias_tau_s),
])
def test_imu_white_noise_bias_and_time_constant_match_their_parameters(
        rest_series, axis, white, sigma_b, tau_s):
    y = rest_series[axis]
    c0, c1 = _autocovariance(y, 0), _autocovariance(y, 1)
    lag = round(0.5 * tau_s / _DT_S)
    c_lag = _autocovariance(y, lag)
    # white noise: the part of the variance that is gone one sample later (σ_w per sample;
    # its density is σ_w·√dt, here 0.01 rad/s · √0.02 s = 1.4e-3 rad/s/√Hz)
    bias_var_at_1 = sigma_b ** 2 * math.exp(-_DT_S / tau_s)
    assert c0 - c1 == pytest.approx(white ** 2 + sigma_b ** 2 - bias_var_at_1, rel=0.1)
    # bias: the stationary standard deviation σ_B (what is still correlated one step later)
    assert math.sqrt(c1 * math.exp(_DT_S / tau_s)) == pytest.approx(sigma_b, rel=0.1)
    # Gauss-Markov time constant from the decay between lag 1 and lag τ/2
    tau_measured = (lag - 1) * _DT_S / math.log(c1 / c_lag)
    assert tau_measured == pytest.approx(tau_s, rel=0.2)
    # bias random walk: Var[y(k+L) − y(k)] = 2σ_w² + 2σ_B²(1 − e^(−L·dt/τ)) (eq 4.2's N_B)
    steps = y[:, lag:] - y[:, :-lag]
    expected = 2 * white ** 2 + 2 * sigma_b ** 2 * (1 - math.exp(-lag * _DT_S / tau_s))
    assert float(np.mean(steps ** 2)) == pytest.approx(expected, rel=0.1)


def test_gps_fix_noise_matches_its_standard_deviations():
    noise, datum = sm.GpsNoise(horizontal_m=0.015, vertical_m=0.03), sm.GeodeticDatum()
    rng = np.random.default_rng(7)
    truth = np.array([12.0, -3.0, 0.5])
    enu = np.array([sm.geodetic_to_enu(*sm.gps_measure(truth, noise, datum, rng), datum)
                    for _ in range(4000)])
    err = enu - truth
    np.testing.assert_allclose(err.mean(0), 0.0, atol=0.003)
    np.testing.assert_allclose(err[:, :2].std(0), noise.horizontal_m, rtol=0.06)
    assert err[:, 2].std() == pytest.approx(noise.vertical_m, rel=0.06)
    # independent draws: no correlation from one fix to the next
    assert abs(np.corrcoef(err[1:, 0], err[:-1, 0])[0, 1]) < 0.06
