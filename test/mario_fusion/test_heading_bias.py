"""The heading filter with bias states: it learns a wheel yaw-rate bias the AHRS reveals.

Synthetic drives with known errors, drawn from the twin's own sensor models
(mario_sim.sensor_models: the AHRS's Gauss-Markov yaw error and the gyro's bias), so the
golden figures are physics: a constant yaw-rate bias integrates linearly, the AHRS error
is bounded by its stationary σ.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mario_fusion.config import parse_heading_bias, parse_params
from mario_fusion.errors import FusionConfigError
from mario_fusion.fusion import FusionCore
from mario_fusion.geometry import quaternion_from_rpy
from mario_fusion.heading_bias import (
    HeadingBiasConfig,
    HeadingBiasFilter,
    HeadingModelBank,
    heading_filter,
)
from mario_fusion.measurements import ImuMeasurement, OdometryMeasurement
from mario_fusion.offline import run_filter
from mario_sim.sensor_models import GaussMarkov, ImuNoise

RATE_HZ = 50.0
AHRS = ImuNoise()


def _rms(error_rad: np.ndarray) -> float:
    wrapped = (error_rad + math.pi) % (2 * math.pi) - math.pi
    return float(np.sqrt(np.mean(wrapped ** 2)))


def _yaw_rate(t_s: np.ndarray) -> np.ndarray:
    """A drive of straight runs and turns: 0.3 rad/s for 5 s in every 30 s."""
    return np.where((t_s % 30.0) < 5.0, 0.3, 0.0)


def _drive(duration_s: float, wheel_bias_radps: float, seed: int
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, true heading, wheel yaw rate, relative AHRS yaw) sampled at 50 Hz."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / RATE_HZ
    t = np.arange(0.0, duration_s, dt)
    omega = _yaw_rate(t)
    psi = np.concatenate([[0.0], np.cumsum(omega[:-1]) * dt])
    wander = GaussMarkov(AHRS.yaw_error_rad, AHRS.yaw_error_tau_s)
    b = wander.initial(1, rng)
    ahrs = np.empty_like(t)
    for k in range(t.size):
        ahrs[k] = psi[k] + b[0] + rng.normal(0.0, AHRS.yaw_noise_rad)
        b = wander.step(b, dt, rng)
    ahrs -= ahrs[0]  # relative to the first sample, as the filter takes it
    # Each wheel sample is the mean rate since the previous one, as differenced odometry is.
    mean_rate = np.concatenate([[omega[0]], omega[:-1]])
    wheels = mean_rate + wheel_bias_radps + rng.normal(0.0, 0.001, t.size)
    return t, psi, wheels, ahrs


def _integrated(wheels: np.ndarray) -> np.ndarray:
    """The heading the wheels alone give (their samples are means since the previous one)."""
    return np.concatenate([[0.0], np.cumsum(wheels[1:]) / RATE_HZ])


def _config() -> HeadingBiasConfig:
    config = parse_heading_bias({
        "heading_bias.heading_source": "imu0", "heading_bias.rate_sources": ["odom0"],
        "heading_bias.rate_noise": [0.001], "heading_bias.rate_bias_walk": [1e-7],
        "heading_bias.rate_bias_sigma": [0.003]}, ["odom0", "imu0"])
    assert config is not None
    return config


def _run(t: np.ndarray, wheels: np.ndarray,
         ahrs: np.ndarray) -> tuple[np.ndarray, HeadingBiasFilter]:
    hb = HeadingBiasFilter(_config())
    out = np.empty_like(t)
    for k in range(t.size):
        hb.add_rate("odom0", t[k], wheels[k])
        out[k] = hb.add_heading(t[k], ahrs[k])[0]
    return out, hb


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_wheel_bias_is_learned_and_taken_out(seed: int) -> None:
    bias = 0.003  # rad/s: the field twin's imperfect wheels (docs/fusion.md)
    t, psi, wheels, ahrs = _drive(300.0, bias, seed)
    out, hb = _run(t, wheels, ahrs)
    late = t > 100.0
    wheel_heading = _integrated(wheels)
    err_filter = _rms((out - psi)[late])
    err_wheels = _rms((wheel_heading - psi)[late])  # 0.3 … 0.9 rad
    err_ahrs = _rms((ahrs - psi)[late])
    assert err_wheels > 0.3
    assert err_filter < err_ahrs            # better than the AHRS it is anchored to
    assert err_filter < 2.5 * AHRS.yaw_error_rad
    # Within 2σ of the filter's own uncertainty (0.8 mrad/s after 300 s of a 15 mrad wander)
    sigma = math.sqrt(hb.covariance[4, 4])
    assert hb.rate_bias("odom0") == pytest.approx(bias, abs=min(2.0 * sigma, 1.5e-3))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_good_wheels_smooth_the_ahrs(seed: int) -> None:
    t, psi, wheels, ahrs = _drive(120.0, 0.0, seed)
    out, _ = _run(t, wheels, ahrs)
    err_filter = _rms(out - psi)
    err_ahrs = _rms(ahrs - psi)
    # The AHRS's white noise (6 mrad per sample) is gone; its wander is shared.
    assert err_filter < err_ahrs
    # No step beyond the turn rate's (plus the noise).
    assert np.abs(np.diff(np.unwrap(out))).max() < 0.3 / RATE_HZ + 0.004


def test_the_first_heading_is_the_zero_and_carries_no_information() -> None:
    hb = HeadingBiasFilter(_config())
    psi, var = hb.add_heading(0.0, 0.4)   # whatever the AHRS said first
    assert psi == 0.0 and var < 1e-6
    hb.add_rate("odom0", 0.02, 0.0)
    assert hb.add_heading(0.02, 0.0)[0] == pytest.approx(0.0, abs=1e-3)


def test_a_rate_that_says_it_is_poor_is_barely_used() -> None:
    """A failed VO frame publishes a zero twist with a huge variance: it must not steer ψ."""
    results = []
    for stated in (0.0, 1.0):
        hb = HeadingBiasFilter(_config())
        hb.add_heading(0.0, 0.0)
        for k in range(1, 26):               # half a second of a wrong 0.5 rad/s rate
            hb.add_rate("odom0", k / RATE_HZ, 0.5, stated)
        results.append(hb.add_heading(26 / RATE_HZ, 0.0)[0])
    assert results[0] > 0.1                  # trusted at 1 mrad/s: 0.25 rad of false turn
    assert abs(results[1]) < 0.01            # stated 1 rad/s: the AHRS holds ψ


def test_nan_samples_change_nothing() -> None:
    hb = HeadingBiasFilter(_config())
    hb.add_heading(0.0, 0.0)
    hb.add_rate("odom0", 0.02, math.nan)
    psi, _ = hb.add_heading(0.04, math.nan)
    assert math.isfinite(psi) and np.isfinite(hb.state).all()


def _params(**extra: object) -> dict[str, object]:
    base: dict[str, object] = {
        "frequency": 50.0, "two_d_mode": True,
        "odom0": "/wheel/odom", "odom0_differential": True,
        "odom0_config": [True, True, False, False, False, True] + [False] * 9,
        "imu0": "/imu/data", "imu0_relative": True,
        "imu0_config": [False] * 5 + [True] + [False] * 9,
        "heading_bias": {"heading_source": "imu0", "rate_sources": ["odom0"],
                         "rate_noise": [0.001], "rate_bias_walk": [1e-7],
                         "rate_bias_sigma": [0.003]},
    }
    base.update(extra)
    return base


def test_the_fusion_core_fuses_the_filtered_heading() -> None:
    """Wheel odometry (differential) + AHRS (relative) with heading_bias: its heading wins."""
    t, psi, wheels, ahrs = _drive(120.0, 0.003, 3)
    records: list[object] = []
    wheel_heading = 0.0
    for k in range(t.size):
        q = [0.0, 0.0, math.sin(wheel_heading / 2), math.cos(wheel_heading / 2)]
        records.append(OdometryMeasurement(
            "odom0", float(t[k]), orientation_xyzw=np.array(q),
            angular_velocity_radps=np.array([0.0, 0.0, wheels[k]]),
            pose_covariance=np.eye(6) * 1e-4, twist_covariance=np.eye(6) * 1e-4))
        wheel_heading += wheels[k] / RATE_HZ
        qa = [0.0, 0.0, math.sin(ahrs[k] / 2), math.cos(ahrs[k] / 2)]
        records.append(ImuMeasurement("imu0", float(t[k]) + 1e-4, frame_id="base_link",
                                      orientation_xyzw=np.array(qa),
                                      orientation_covariance=np.eye(3) * 4.4e-4))
    config = parse_params(_params())
    assert config.heading_bias is not None and not config.unknown_parameters
    times, states, _ = run_filter(config, records)
    fused = np.interp(t, times, np.unwrap(states[:, 5]))
    alone, _ = _run(t, wheels, ahrs)
    wheel_heading = _integrated(wheels)
    assert _rms(fused - alone) < 2e-3           # the EKF's yaw is the heading filter's
    assert _rms(fused - psi) < 0.1 * _rms(wheel_heading - psi)


@pytest.mark.parametrize(("extra", "words"), [
    ({"heading_bias": {"rate_sources": ["odom0"]}}, "heading_source is required"),
    ({"heading_bias": {"heading_source": "imu0", "rate_sources": ["odom3"]}}, "not configured"),
    ({"heading_bias": {"heading_source": "imu0", "rate_sources": ["odom0"], "tau": 5}},
     "unknown heading_bias parameters"),
    ({"heading_bias": {"heading_source": "imu0", "rate_sources": ["odom0"],
                       "rate_noise": [0.1, 0.2]}}, "one entry per rate source"),
    ({"heading_bias": {"heading_source": "imu0", "rate_sources": ["odom0"],
                       "bias_tau": -1}}, "must be > 0"),
    ({"imu0_relative": False}, "must fuse its yaw relative"),
])
def test_bad_heading_bias_parameters_are_refused(extra: dict[str, object], words: str) -> None:
    with pytest.raises(FusionConfigError, match=words):
        parse_params(_params(**extra))


def test_the_gyro_rate_is_turned_through_its_mount() -> None:
    """An IMU mounted upside down (roll π) reads −ω about its z: the filter must see +ω."""
    params = _params(**{
        "static_transforms": {"imu_link": [0.0, 0.0, 0.0, math.pi, 0.0, 0.0]},
        "heading_bias": {"heading_source": "imu0", "rate_sources": ["imu0"],
                         "rate_noise": [0.004], "rate_bias_walk": [2.7e-8],
                         "rate_bias_sigma": [0.002]},
    })
    params.pop("odom0")
    params.pop("odom0_differential")
    params.pop("odom0_config")
    core = FusionCore(parse_params(params))
    for k in range(100):
        psi = 0.2 * k / RATE_HZ   # the base turns at +0.2 rad/s
        # world_R_imu = yaw(ψ) · roll(π) as x y z w; the upside-down gyro reads −0.2 about z.
        q = np.array([math.cos(psi / 2), math.sin(psi / 2), 0.0, 0.0])
        core.add(ImuMeasurement("imu0", k / RATE_HZ, frame_id="imu_link", orientation_xyzw=q,
                                angular_velocity_radps=np.array([0.0, 0.0, -0.2])))
        core.update(k / RATE_HZ)
    assert core.heading is not None
    assert core.heading.heading_rad == pytest.approx(0.2 * 99 / RATE_HZ, abs=0.01)
    # Read with the wrong sign, the gyro would disagree with the AHRS by 0.4 rad/s and the
    # filter would call it a bias.
    assert abs(core.heading.rate_bias("imu0")) < 0.01


def test_a_rocking_base_does_not_turn_the_heading() -> None:
    """Roll and pitch rocking a quarter period apart (rough ground) at a constant heading:
    the gyro reads a steady z rate (−sin φ·θ̇, mean a²w/2 = 16 mrad/s here), yet the heading
    does not move. The filter takes the yaw rate at the IMU's own tilt, not the body z."""
    params = _params(**{
        "two_d_mode": False,
        "heading_bias": {"heading_source": "imu0", "rate_sources": ["imu0"],
                         "rate_noise": [0.004], "rate_bias_walk": [1e-12],
                         "rate_bias_sigma": [1e-6], "noise": 1.0, "bias_sigma": 1.0},
    })
    for key in ("odom0", "odom0_differential", "odom0_config"):
        params.pop(key)
    core = FusionCore(parse_params(params))
    a, w = 0.1, math.pi  # 5.7° of roll and pitch at 0.5 Hz
    body_z = 0.0
    for k in range(1000):    # 20 s
        t = k / RATE_HZ
        roll, pitch = a * math.sin(w * t), a * math.cos(w * t)
        droll, dpitch = a * w * math.cos(w * t), -a * w * math.sin(w * t)
        gyro = np.array([droll, math.cos(roll) * dpitch, -math.sin(roll) * dpitch])
        body_z += gyro[2] / RATE_HZ
        core.add(ImuMeasurement("imu0", t, frame_id="base_link",
                                orientation_xyzw=quaternion_from_rpy(roll, pitch, 0.0),
                                orientation_covariance=np.eye(3) * 1e-4,
                                angular_velocity_radps=gyro))
        core.update(t)
    assert body_z > 0.25  # what integrating the body z rate would have made of it
    assert core.heading is not None
    assert abs(core.heading.heading_rad) < 0.01


# ---- two hypotheses about the wheels (HeadingModelBank) ---------------------------------

def _bank_config() -> HeadingBiasConfig:
    config = parse_heading_bias({
        "heading_bias.heading_source": "imu0", "heading_bias.rate_sources": ["odom0"],
        "heading_bias.rate_noise": [0.001], "heading_bias.rate_bias_walk": [1e-7],
        "heading_bias.rate_bias_sigma": [0.003], "heading_bias.exact_rate_source": "odom0",
        "heading_bias.exact_rate_noise": 0.001}, ["odom0", "imu0"])
    assert config is not None and config.exact_rate_source == "odom0"
    return config


def _run_bank(t: np.ndarray, wheels: np.ndarray, ahrs: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, HeadingModelBank]:
    """(heading, P(no wheel bias) per sample, the bank)."""
    bank = heading_filter(_bank_config())
    assert isinstance(bank, HeadingModelBank)
    out = np.empty_like(t)
    p_exact = np.empty_like(t)
    for k in range(t.size):
        bank.add_rate("odom0", t[k], wheels[k])
        out[k] = bank.add_heading(t[k], ahrs[k])[0]
        p_exact[k] = bank.probabilities[1]
    return out, p_exact, bank


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_bank_keeps_unbiased_wheels_where_one_filter_follows_the_ahrs(seed: int) -> None:
    """Ideal wheels (1 mrad/s white: 2.4 mrad of heading after 300 s): the general filter
    lets a wheel bias absorb the AHRS's 15 mrad wander; the bank learns there is none."""
    t, psi, wheels, ahrs = _drive(300.0, 0.0, seed)
    out, p_exact, _ = _run_bank(t, wheels, ahrs)
    general, _ = _run(t, wheels, ahrs)
    wheel_heading = _integrated(wheels)
    assert p_exact[-1] > 0.9
    err_bank = _rms(out - psi)
    assert err_bank < 0.3 * AHRS.yaw_error_rad
    assert err_bank < 2.0 * _rms(wheel_heading - psi) + 1e-3
    assert err_bank <= _rms(general - psi)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_bank_drops_the_no_bias_hypothesis_when_the_wheels_drift(seed: int) -> None:
    """3 mrad/s of wheel bias: 0.18 rad against the AHRS in a minute, twelve times its
    wander; the no-bias hypothesis is then at its floor and the bank is the general filter."""
    t, psi, wheels, ahrs = _drive(300.0, 0.003, seed)
    out, p_exact, bank = _run_bank(t, wheels, ahrs)
    general, _ = _run(t, wheels, ahrs)
    assert p_exact[t > 60.0].max() < 0.01
    late = t > 100.0
    assert _rms((out - psi)[late]) < 1.1 * _rms((general - psi)[late]) + 1e-3
    assert bank.rate_bias("odom0") == pytest.approx(0.003, abs=1.5e-3)


def test_the_bank_has_the_one_filter_interface_and_a_floor() -> None:
    bank = heading_filter(_bank_config())
    assert isinstance(bank, HeadingModelBank)
    psi, var = bank.add_heading(0.0, 0.3)
    assert psi == 0.0 and var < 1e-6            # the relative zero, as for one filter
    for k in range(1, 200):                      # wheels say 0.5 rad/s, the AHRS nothing
        bank.add_rate("odom0", k / RATE_HZ, 0.5)
        bank.add_heading(k / RATE_HZ, 0.0)
    assert bank.probabilities.min() >= 1e-30 * 0.99
    assert bank.probabilities.sum() == pytest.approx(1.0)
    bank.reset()
    assert bank.probabilities.tolist() == [0.5, 0.5] and not bank.started


@pytest.mark.parametrize(("extra", "words"), [
    ({"exact_rate_source": "imu0"}, "must be one of rate_sources"),
    ({"exact_rate_source": "odom0", "min_probability": 0.5}, "must be below 0.5"),
    ({"exact_rate_source": "odom0", "exact_rate_noise": 0.0}, "must be > 0"),
])
def test_bad_bank_parameters_are_refused(extra: dict[str, object], words: str) -> None:
    block = {"heading_source": "imu0", "rate_sources": ["odom0"], **extra}
    with pytest.raises(FusionConfigError, match=words):
        parse_params(_params(heading_bias=block))


def test_turn_noise_lets_the_ahrs_correct_a_turn_the_wheels_got_wrong() -> None:
    """Wheels without bias that turn 2 % short (30 mrad per 1.5 rad turn, as slipping
    wheels do in a U-turn) against an AHRS whose error is 6 mrad of white noise: with a
    heading error that grows with the turn the AHRS takes the turns' error back; without
    it the filter keeps a third or more of the wheels' 60 mrad."""
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 60.0, 1.0 / RATE_HZ)
    omega = _yaw_rate(t)
    psi = np.concatenate([[0.0], np.cumsum(omega[:-1]) / RATE_HZ])
    wheels = 0.98 * np.concatenate([[omega[0]], omega[:-1]])
    ahrs = psi + rng.normal(0.0, AHRS.yaw_noise_rad, t.size)
    ahrs -= ahrs[0]
    errors = {}
    for k in (0.0, 0.006):
        block = {"heading_bias.heading_source": "imu0", "heading_bias.rate_sources": ["odom0"],
                 "heading_bias.rate_noise": [0.002], "heading_bias.rate_bias_sigma": [0.0],
                 "heading_bias.rate_bias_walk": [0.0], "heading_bias.rate_turn_noise": [k],
                 "heading_bias.bias_sigma": 0.001}
        config = parse_heading_bias(block, ["odom0", "imu0"])
        assert config is not None
        hb = HeadingBiasFilter(config)
        out = np.empty_like(t)
        for i in range(t.size):
            hb.add_rate("odom0", t[i], wheels[i])
            out[i] = hb.add_heading(t[i], ahrs[i])[0]
        errors[k] = abs(out[-1] - psi[-1])
    wheel_error = abs(_integrated(wheels)[-1] - psi[-1])   # two turns: 60 mrad
    assert wheel_error > 0.05
    assert errors[0.0] > 0.3 * wheel_error
    assert errors[0.006] < 0.3 * errors[0.0]


# ---- the GPS track in the heading filter (track_source / fix_source) ------------------

def test_the_summary_says_which_hypothesis_won_and_what_it_learned() -> None:
    """What /diagnostics carries: after a minute of 3 mrad/s wheel bias the bank's summary
    names the general hypothesis, the learned bias, and the filter's own heading figures."""
    t, _, wheels, ahrs = _drive(300.0, 0.003, 0)
    _, _, bank = _run_bank(t, wheels, ahrs)
    summary = bank.summary()
    assert summary["started"] is True
    assert summary["probability.general"] > 0.99
    assert summary["probability.odom0_exact"] < 0.01
    assert summary["rate_bias_radps.odom0"] == pytest.approx(0.003, abs=1.5e-3)
    assert summary["heading_rad"] == bank.heading_rad
    assert summary["heading_sigma_rad"] == pytest.approx(math.sqrt(bank.heading_variance))
    assert abs(summary["ahrs_error_rad"]) < 4 * AHRS.yaw_error_rad
    assert "fixes_used" not in summary  # no track states configured


def _track_config(**extra: object) -> HeadingBiasConfig:
    config = parse_heading_bias({
        "heading_bias.heading_source": "imu0", "heading_bias.rate_sources": ["odom0"],
        "heading_bias.rate_noise": [0.004], "heading_bias.rate_bias_walk": [1e-8],
        "heading_bias.rate_bias_sigma": [0.0005],
        "heading_bias.track_source": "odom0", "heading_bias.fix_source": "odom1",
        **{f"heading_bias.{k}": v for k, v in extra.items()}}, ["odom0", "odom1", "imu0"])
    assert config is not None
    return config


def _alley(hb: HeadingBiasFilter, seed: int, fix_offset_m: float = 0.0
           ) -> tuple[list[float], list[float]]:
    """An 80 m alley due east at 0.5 m/s, RTK before it and for the 5 m after it (10 Hz VO,
    50 Hz AHRS). The AHRS error ramps to +30 mrad in the first 10 s and stays (a trellis
    post's field); VO's rate is good to its 4 mrad/s per frame. Returns the heading (rad,
    the true one is 0) in the alley and after the exit's fixes."""
    rng = np.random.default_rng(seed)
    speed, rtk = 0.5, 0.015
    before: list[float] = []
    after: list[float] = []
    for k in range(int(170 * RATE_HZ)):
        t = k / RATE_HZ
        x = speed * t
        if k % 5 == 0:  # VO at 10 Hz: straight ahead, exact but for its noise
            hb.add_rate("odom0", t, rng.normal(0.0, 0.004), velocity_mps=np.array([speed, 0.0]))
        ahrs_error = 0.03 * min(t / 10.0, 1.0)
        hb.add_heading(t, ahrs_error + rng.normal(0.0, AHRS.yaw_noise_rad))
        if (t < 2.0 or t >= 160.0) and k % 10 == 0:  # RTK in the open, 5 Hz
            hb.add_fix(t, np.array([x, fix_offset_m]) + rng.normal(0.0, rtk, 2),
                       np.eye(2) * rtk ** 2)
        (before if t < 160.0 else after).append(hb.heading_rad)
    return before, after


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_fixes_at_the_alley_end_correct_the_heading_the_ahrs_bent(seed: int) -> None:
    """Physics: a heading error ε held over an alley of length L puts the track ε·L to the
    side of the fixes at its end (here ~1.5 m), and that offset is what reveals ε. Without
    the track states the same drive keeps its error."""
    hb = HeadingBiasFilter(_track_config())
    before, after = _alley(hb, seed)
    plain = replace(_track_config(), track_source=None, fix_source=None)
    _, plain_after = _alley(HeadingBiasFilter(plain), seed)
    assert abs(before[-1]) > 0.01              # the AHRS has pulled the heading off
    assert abs(plain_after[-1]) > 0.01         # and, without the track, keeps it off
    assert abs(after[100]) < 0.3 * abs(before[-1])      # 2 s into the fixes
    # 10 s on the AHRS has pulled it back some way (its error model calls 30 mrad 2σ)
    assert abs(after[-1]) < 0.5 * abs(plain_after[-1])
    assert hb.fixes_used > 0 and hb.fixes_rejected == 0


def test_the_track_heads_west_where_the_heading_crosses_pi() -> None:
    """A U-turn, then 20 m due west: ψ sits on ±π and its wrapped samples fall either side.
    The track must move west on every step (the mean of ψ and its clone taken across ±π)."""
    hb = HeadingBiasFilter(_track_config())
    for k in range(int(30 * RATE_HZ)):
        t = k / RATE_HZ
        turning = t < 10.0
        if k % 5 == 0:
            hb.add_rate("odom0", t, math.pi / 10.0 if turning else 0.0,
                        velocity_mps=np.array([0.0 if turning else 1.0, 0.0]))
        yaw = math.pi * min(t / 10.0, 1.0) + (1e-3 if k % 2 else -1e-3)
        hb.add_heading(t, (yaw + math.pi) % (2 * math.pi) - math.pi)
    track = hb.track_m
    assert track is not None
    assert track[0] == pytest.approx(-20.0, abs=0.1)
    assert abs(track[1]) < 0.5  # the heading within 25 mrad after the turn's sampled rates


def test_a_fix_far_off_the_track_is_refused_and_changes_nothing() -> None:
    """A multipath fix 5 m to the side of a track known to a few cm: refused by the gate."""
    hb = HeadingBiasFilter(_track_config())
    for k in range(100):  # 2 s at rest with RTK: the track is pinned
        t = k / RATE_HZ
        hb.add_rate("odom0", t, 0.0, velocity_mps=np.zeros(2))
        hb.add_heading(t, 0.0)
        hb.add_fix(t, np.zeros(2), np.eye(2) * 0.015 ** 2)
    psi, P = hb.heading_rad, hb.covariance.copy()
    assert not hb.add_fix(99 / RATE_HZ, np.array([0.0, 5.0]), np.eye(2) * 0.015 ** 2)
    assert hb.fixes_rejected == 1
    assert (hb.summary()["fixes_used"], hb.summary()["fixes_rejected"]) == (100, 1)
    assert hb.heading_rad == psi
    np.testing.assert_array_equal(hb.covariance, P)


def test_without_track_states_a_fix_is_ignored() -> None:
    hb = HeadingBiasFilter(_config())
    hb.add_rate("odom0", 0.0, 0.0)
    hb.add_heading(0.0, 0.0)
    state = hb.state.copy()
    assert not hb.add_fix(0.1, np.array([1.0, 1.0]), np.eye(2))
    np.testing.assert_array_equal(hb.state, state)


@pytest.mark.parametrize(("extra", "words"), [
    ({"track_source": "odom0"}, "go together"),
    ({"track_source": "imu0", "fix_source": "odom1"}, "odometry or twist rate source"),
    ({"track_source": "odom0", "fix_source": "odom0"}, "absolute position source"),
    ({"track_source": "odom0", "fix_source": "odom9"}, "absolute position source"),
])
def test_bad_track_parameters_are_refused(extra: dict[str, object], words: str) -> None:
    given = {"heading_bias.heading_source": "imu0",
             "heading_bias.rate_sources": ["odom0", "imu0"],
             **{f"heading_bias.{k}": v for k, v in extra.items()}}
    with pytest.raises(FusionConfigError, match=words):
        parse_heading_bias(given, ["odom0", "odom1", "imu0"])


def _alley_records(seed: int, fix_offset_m: float = 0.0) -> list[object]:
    """:func:`_alley`'s drive as records: VO odometry, the AHRS, and /odometry/gps (its
    fixes ``fix_offset_m`` to the north of the track after the alley)."""
    rng = np.random.default_rng(seed)
    records: list[object] = []
    for k in range(int(170 * RATE_HZ)):
        t = k / RATE_HZ
        x = 0.5 * t
        if k % 5 == 0:
            records.append(OdometryMeasurement(
                "odom0", t, position_m=np.array([x, 0.0, 0.0]),
                linear_velocity_mps=np.array([0.5, 0.0, 0.0]),
                angular_velocity_radps=np.array([0.0, 0.0, rng.normal(0.0, 0.004)]),
                pose_covariance=np.eye(6) * 1e-4, twist_covariance=np.eye(6) * 1.6e-5))
        yaw = 0.03 * min(t / 10.0, 1.0) + rng.normal(0.0, AHRS.yaw_noise_rad)
        records.append(ImuMeasurement(
            "imu0", t + 1e-4, frame_id="base_link",
            orientation_xyzw=np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]),
            orientation_covariance=np.eye(3) * 3.6e-5))
        if (t < 2.0 or t >= 160.0) and k % 10 == 0:
            records.append(OdometryMeasurement(
                "odom1", t + 2e-4, position_m=np.array([
                    x, fix_offset_m if t >= 160.0 else 0.0, 0.0]) + np.r_[
                    rng.normal(0.0, 0.015, 2), 0.0],
                pose_covariance=np.diag([2.25e-4, 2.25e-4, 1e6, 1e6, 1e6, 1e6])))
    return records


def _alley_params(**heading_extra: object) -> dict[str, object]:
    return _params(**{
        "odom0": "/vo/odom", "odom0_differential": True,
        "odom0_config": [True, True] + [False] * 13,
        "odom1": "/odometry/gps", "odom1_config": [True, True] + [False] * 13,
        "heading_bias": {"heading_source": "imu0", "rate_sources": ["odom0"],
                         "rate_noise": [0.004], "rate_bias_walk": [1e-8],
                         "rate_bias_sigma": [0.0005], **heading_extra}})


def test_the_fix_source_is_still_the_ekfs_absolute_position() -> None:
    """The heading filter's fix source stays an absolute x, y source of the EKF: the
    alley's heading error leaves the fused track over a metre north of the line, and fixes
    0.3 m north of it after the alley pull the fused position there, as they do without
    track states (the heading filter gets a copy of each fix, it does not take them)."""
    for extra in ({"track_source": "odom0", "fix_source": "odom1"}, {}):
        config = parse_params(_alley_params(**extra))
        times, states, _ = run_filter(config, _alley_records(0, fix_offset_m=0.3))
        y_before, y_after = np.interp([159.0, 169.0], times, states[:, 1])
        assert y_before > 1.0, extra  # dead reckoned with the AHRS 30 mrad off
        assert y_after == pytest.approx(0.3, abs=0.05), extra


def test_the_fusion_core_gives_the_fixes_to_the_heading_filter() -> None:
    """Through FusionCore: VO's twist moves the track, /odometry/gps corrects it, and the
    EKF's yaw after the alley's exit fixes is the corrected heading."""
    track = {"track_source": "odom0", "fix_source": "odom1"}
    yaws = []
    for extra in (track, {}):
        config = parse_params(_alley_params(**extra))
        assert config.heading_bias is not None and not config.unknown_parameters
        times, states, _ = run_filter(config, _alley_records(0))
        yaws.append(np.interp([150.0, 162.0], times, states[:, 5]))
    (in_alley, out), (plain_in_alley, plain_out) = yaws
    assert in_alley == pytest.approx(plain_in_alley, abs=1e-3)  # no fix in the alley
    assert abs(in_alley) > 0.01
    assert abs(out) < 0.3 * abs(plain_out)


def test_a_late_rate_sample_spans_the_filters_time_since_the_previous_one() -> None:
    """VO in a steady 0.5 rad/s turn, every other frame handed over one AHRS tick late
    (after the heading sample of the tick it arrives in), the gyro on time. A late frame
    is VO's mean rate up to now: taken over its own stamps it was compared with the
    heading's change over a span 20 ms longer or shorter, 10 mrad off at this rate, ten
    times VO's stated noise per frame, and the filter put the difference into the rate
    biases (docs/fusion.md, *A late VO sample in a turn*)."""
    config = parse_heading_bias({
        "heading_bias.heading_source": "imu0", "heading_bias.rate_sources": ["odom0", "imu0"],
        "heading_bias.rate_noise": [0.001, 0.004], "heading_bias.rate_bias_walk": [1e-8, 2.7e-8],
        "heading_bias.rate_bias_sigma": [0.0005, 0.002]}, ["odom0", "imu0"])
    assert config is not None
    hb = HeadingBiasFilter(config)
    rng = np.random.default_rng(0)
    w, errors = 0.5, []
    for k in range(int(20 * RATE_HZ)):
        t = k / RATE_HZ
        if k % 10 == 0 and k:
            hb.add_rate("odom0", t, w)                      # on time: before the heading
        hb.add_rate("imu0", t, w + rng.normal(0.0, 0.004))
        hb.add_heading(t, w * t + rng.normal(0.0, AHRS.yaw_noise_rad))
        if k % 10 == 6:
            hb.add_rate("odom0", t - 1.0 / RATE_HZ, w)      # stamped a tick ago: late
        errors.append(hb.heading_rad - ((w * t + math.pi) % (2 * math.pi) - math.pi))
    assert _rms(np.array(errors)) < 0.002
    assert abs(hb.rate_bias("odom0")) < 3e-4


def test_a_late_track_sample_is_refiltered_before_the_fix_of_its_stamp() -> None:
    """The alley with each fix stamped with a VO frame's stamp, VO 30 ms late: the core
    re-filters each frame where an on-time one goes, before the fix of its stamp (the
    track moves to the stamp, then the fix is compared with it), so the heading filter ends
    where it ends with VO on time. Re-filtered after the fix instead, each fix met the
    track 0.1 s short of it."""
    config = parse_params(_alley_params(track_source="odom0", fix_source="odom1"))
    on_time = [replace(r, stamp_s=r.stamp_s - 2e-4, received_s=r.stamp_s - 2e-4)
               if r.sensor == "odom1" else replace(r, received_s=r.stamp_s)
               for r in _alley_records(0)]
    late = sorted((replace(r, received_s=r.stamp_s + 0.03) if r.sensor == "odom0" else r
                   for r in on_time), key=lambda r: r.received_s)
    finals = []
    for records in (sorted(on_time, key=lambda r: r.received_s), late):
        core = FusionCore(config)
        run_filter(config, records, core=core)
        hb = core.heading
        assert isinstance(hb, HeadingBiasFilter) and hb.track_m is not None
        finals.append([hb.heading_rad, *hb.track_m, hb.fixes_used])
    assert core.stats.heading_refiltered > 0
    np.testing.assert_allclose(finals[1], finals[0], rtol=0.0, atol=1e-9)


@pytest.mark.parametrize("name", ["svo_wo_imu", "svo_wo_imu_gps", "svo_wo_imu_heading_bias"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_camera_files_keep_vos_heading_down_an_alley_the_ahrs_bends(name: str,
                                                                         seed: int) -> None:
    """A 150 s straight at 0.5 m/s with no fix: the AHRS's error ramps to +20 mrad in the
    first 30 s and stays (1.3 σ of its own 15 mrad wander model, as the trellis posts and
    its wander bent it in the field loop: docs/fusion.md, *VO's yaw rate has no bias*).
    VO's rate is unbiased and as noisy as it states, 1.5 mrad/s per 10 Hz frame: a heading
    random walk of 5.8 mrad σ over the alley. The shipped camera files keep the heading's
    RMS within 1.5 σ of that walk. With the rate-bias state VO had until 25 Dec (0.5 mrad/s
    prior, walk 1e-8) the filter put the disagreement on VO's bias and followed the AHRS:
    an RMS of 15 mrad on these seeds."""
    from mario_fusion.config import load_params_file
    from mario_tools.drive import fusion_config_path

    config = parse_params(load_params_file(fusion_config_path(name))).heading_bias
    assert config is not None and config.heading_source == "imu0"
    hb = heading_filter(config)
    rng = np.random.default_rng(seed)
    vo_noise_radps, duration_s = 0.0015, 150.0
    headings = []
    for k in range(int(duration_s * RATE_HZ)):
        t = k / RATE_HZ
        if k % 5 == 0:
            hb.add_rate("odom0", t, rng.normal(0.0, vo_noise_radps),
                        stated_variance=vo_noise_radps ** 2,
                        velocity_mps=np.array([0.5, 0.0]))
        hb.add_heading(t, 0.02 * min(t / 30.0, 1.0) + rng.normal(0.0, AHRS.yaw_noise_rad))
        headings.append(hb.heading_rad)
    vo_walk_rad = vo_noise_radps * 0.1 * math.sqrt(duration_s * 10.0)
    assert _rms(np.array(headings)) < 1.5 * vo_walk_rad
