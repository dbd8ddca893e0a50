"""The wheel odometry's slip-aware covariance: the Kabsch misfit, its window, the bound it sets.

Golden facts from geometry, not from the code: wheels that obey one rigid motion leave no
misfit; a wheel that travels further than the others is the one the misfit points at; an
encoder's counts cancel over a window while a wrong wheel radius adds up; and an unknown
bias of slip fraction ρ bounds the position error by ρ·s, so the standard deviation grows
linearly with the distance driven, not as its square root.
"""

from __future__ import annotations

import math
from itertools import pairwise

import numpy as np
import pytest

from mario_base.errors import ParamsError
from mario_base.kinematics import inverse_kinematics
from mario_base.odometry import OdomState, SlipWindow, WheelOdometry, integrate, wheel_fit
from mario_base.params import BaseParams

P = BaseParams()
DT = 0.02
TICK_RAD = 2 * math.pi / (7 * 51 * 4)  # the motors' quadrature encoder (mario_sim/sensor_models)


def _drive(twist, seconds, radius_scale=(1.0, 1.0, 1.0, 1.0), quantise=False):
    """Joint readings (stamp, steer, wheel angle) of wheels following ``twist`` at 50 Hz.

    ``radius_scale`` makes a wheel roll further than its nominal radius says (a build
    error: the odometry divides its travel by the nominal radius); ``quantise`` rounds the
    wheel angles to encoder counts.
    """
    ik = inverse_kinematics(twist, P, np.zeros(4))
    steer, rate = ik.steer_rad[0], ik.wheel_rate_rad_s[0]
    angle = np.array([0.1, 0.35, 0.6, 0.85]) * TICK_RAD  # each encoder at its own phase
    for k in range(round(seconds / DT) + 1):
        reading = np.round(angle / TICK_RAD) * TICK_RAD if quantise else angle.copy()
        yield k * DT, steer, reading
        angle = angle + rate * DT * np.asarray(radius_scale)


def test_rigid_wheels_leave_no_misfit():
    """Turning wheels too: eq 4.13's straight-line points would misfit by θ̇·dt/2 of the step
    (0.8 % at 0.8 rad/s); the chord correction leaves only the arc's third order."""
    for twist in [(0.4, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, 0.0, 0.8), (0.3, 0.1, 0.4)]:
        readings = list(_drive(twist, DT))
        (_, s0, a0), (_, s1, a1) = readings
        fit = wheel_fit(P, s0, s1, a0, a1)
        assert fit.residual_m < 1e-5 * np.hypot(0.4, 0.8 * 0.266) * DT, twist


def test_the_misfit_points_at_the_wheel_that_slipped():
    """Straight ahead, wheel 3 spins 5 mm further than the others over the step."""
    travel = np.full(4, 0.01 / P.wheel_radius_m)
    travel[2] += 0.005 / P.wheel_radius_m
    fit = wheel_fit(P, np.zeros(4), np.zeros(4), np.zeros(4), travel)
    norms = np.linalg.norm(fit.misfit_m, axis=1)
    assert int(np.argmax(norms)) == 2
    # The rigid fit takes a share of the slip (the mean moves by δ/4), so the misfit is
    # between a quarter of it and all of it.
    assert 0.005 / 4 < fit.residual_m < 0.005
    np.testing.assert_allclose(fit.misfit_m.sum(axis=0), 0.0, atol=1e-12)


def test_encoder_counts_cancel_over_the_window_and_a_wrong_radius_does_not():
    """Per step, counts alone misfit by percent; over 1 s they cancel to below 0.1 %."""
    window = SlipWindow(1.0)
    per_step, rho = [], 0.0
    readings = list(_drive((0.4, 0.0, 0.0), 5.0, quantise=True))
    for (_, s0, a0), (t, s1, a1) in pairwise(readings):
        fit = wheel_fit(P, s0, s1, a0, a1)
        per_step.append(fit.residual_m / np.hypot(*fit.motion[:2]))
        rho = window.add(t, fit)
    assert max(per_step) > 0.005  # one count (0.36 mm) in an 8 mm step
    assert rho < 1e-3

    # One wheel 2 % larger than the others (the field preset draws up to 1 %)
    window = SlipWindow(1.0)
    readings = list(_drive((0.4, 0.0, 0.0), 5.0, radius_scale=(1.02, 1, 1, 1),
                           quantise=True))
    for (_, s0, a0), (t, s1, a1) in pairwise(readings):
        rho = window.add(t, wheel_fit(P, s0, s1, a0, a1))
    assert rho > 10e-3 / 4  # a quarter or more of the 2 % travel error of one wheel in four


def test_standing_still_is_no_evidence_of_slip():
    window = SlipWindow(1.0)
    readings = list(_drive((0.0, 0.0, 0.0), 1.0))
    for (_, s0, a0), (t, s1, a1) in pairwise(readings):
        assert window.add(t, wheel_fit(P, s0, s1, a0, a1)) == 0.0


def _run(params, **drive):
    odom = WheelOdometry(params)
    covs, twists = [], []
    for t, steer, angle in _drive((0.4, 0.0, 0.0), 25.0, **drive):
        twist = odom.update(t, steer, angle)
        covs.append(odom.state.covariance.copy())
        twists.append(odom.twist_covariance(twist))
    return odom, covs, twists


def test_without_gain_it_is_the_constant_model():
    odom, covs, _ = _run(BaseParams(odom_var_slip_gain=0.0), radius_scale=(1.02, 1, 1, 1))
    state = OdomState.origin()
    readings = list(_drive((0.4, 0.0, 0.0), 25.0, radius_scale=(1.02, 1, 1, 1)))
    for (_, s0, a0), (_, s1, a1) in pairwise(readings):
        state = integrate(state, wheel_fit(P, s0, s1, a0, a1).motion, P)
    np.testing.assert_allclose(covs[-1], state.covariance, rtol=1e-12)
    np.testing.assert_allclose(odom.state.pose, state.pose, atol=1e-12)


def test_a_slipping_wheel_grows_the_covariance_as_a_bias_and_good_wheels_do_not():
    gain = BaseParams(odom_var_slip_gain=1.0)
    _, good_covs, good_twists = _run(gain, quantise=True)
    _, const_covs, _ = _run(BaseParams(odom_var_slip_gain=0.0), quantise=True)
    # Good wheels (counts only): within 10 % of the constant model after 10 m
    assert good_covs[-1][1, 1] < 1.1 * const_covs[-1][1, 1]

    bad, bad_covs, bad_twists = _run(gain, radius_scale=(1.02, 1, 1, 1), quantise=True)
    _, bad_const_covs, _ = _run(BaseParams(odom_var_slip_gain=0.0),
                                radius_scale=(1.02, 1, 1, 1), quantise=True)
    # The bound grows linearly: ρ·s over the 10 m driven (not √s, as white noise would)
    assert bad.slip_fraction > 1e-3
    assert math.isclose(bad.slip_bound_m, bad.slip_fraction * 10.0, rel_tol=0.1)
    # and the along-track variance holds at least the bound's square on top of the constant
    # model's, several times what that model states
    assert bad_covs[-1][0, 0] - bad_const_covs[-1][0, 0] >= bad.slip_bound_m ** 2
    assert bad_covs[-1][0, 0] > 3 * bad_const_covs[-1][0, 0]
    # and the twist's variance says so too: (ρ·v)² on top of the constant
    assert bad_twists[-1][0, 0] > good_twists[-1][0, 0] + (0.4 * 2.5e-3) ** 2


def test_the_heading_bound_stops_at_half_a_turn_and_the_position_bound_does_not():
    """A wheel that keeps slipping at a large gain: past π a heading bound says nothing more
    (without the limit it reached 40 rad on the field 165 m loop at the default gain)."""
    odom, covs, _ = _run(BaseParams(odom_var_slip_gain=3000.0), radius_scale=(1.02, 1, 1, 1))
    assert odom.slip_bound_rad == pytest.approx(math.pi)
    assert math.sqrt(covs[-1][2, 2]) < math.pi + 0.1
    half = len(covs) // 2
    assert covs[-1][0, 0] > 1.5 * covs[half][0, 0]  # the position's goes on growing


def test_a_replayed_stamp_reanchors_without_motion():
    odom = WheelOdometry(BaseParams(odom_var_slip_gain=1.0))
    assert np.all(odom.update(0.0, np.zeros(4), np.zeros(4)) == 0.0)
    assert odom.update(0.02, np.zeros(4), np.full(4, 0.1)) is not None
    assert odom.update(0.02, np.zeros(4), np.full(4, 0.1)) is None
    np.testing.assert_allclose(odom.state.pose, [0.1 * P.wheel_radius_m, 0.0, 0.0])


@pytest.mark.parametrize(("name", "value"), [("odom_var_slip_gain", -1.0),
                                             ("odom_slip_window_s", 0.0),
                                             ("odom_var_slip_gain", float("nan"))])
def test_bad_slip_parameters_are_refused_by_name(name, value):
    with pytest.raises(ParamsError, match=name):
        BaseParams(**{name: value})


def test_the_recorded_wheel_odometry_is_what_wheel_odometry_gives_over_its_joint_states():
    """bags/mixed, recorded by the base node on the twin: the pure core reproduces it (with
    the gain it was recorded with, 0: the slip covariance became the default later)."""
    from pathlib import Path

    from mario_tools.bag.reader import BagReader
    from mario_tools.evaluate import wheel_odometry_over_bag

    bag = Path(__file__).resolve().parents[2] / "bags" / "mixed"
    ours = {round(stamp, 6): (odom.state.pose[:2].copy(), odom.state.covariance.copy())
            for stamp, odom, _ in wheel_odometry_over_bag(bag, BaseParams(odom_var_slip_gain=0.0))}
    recorded: list[tuple[float, np.ndarray, np.ndarray]] = []
    with BagReader(bag) as reader:
        for _, msg in reader.decoded(["/wheel/odom"]):
            stamp = round(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec, 6)
            cov = np.asarray(msg.pose.covariance).reshape(6, 6)[np.ix_((0, 1, 5), (0, 1, 5))]
            p = msg.pose.pose.position
            recorded.append((stamp, np.array([p.x, p.y]), cov))
    matched = [(r, ours[r[0]]) for r in recorded if r[0] in ours]
    assert len(matched) > 0.9 * len(recorded) > 1000
    for (_, xy, cov), (our_xy, our_cov) in matched:
        np.testing.assert_allclose(our_xy, xy, atol=1e-9)
        np.testing.assert_allclose(our_cov, cov, rtol=1e-9, atol=1e-15)
