"""The filter loop: late and out-of-order data, time jumps, timeouts, gates, bad data, set_pose."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mario_fusion
from mario_fusion.config import load_params_file, parse_params
from mario_fusion.fusion import FusionCore
from mario_fusion.measurements import ImuMeasurement, OdometryMeasurement, PoseMeasurement

_TWIST = [False] * 6 + [True, True, False, False, False, True] + [False] * 3
_POSE_XY = [True, True] + [False] * 13


def _config(**extra):
    params = {"frequency": 20.0, "sensor_timeout": 0.5, "odom0": "/wheel/odom",
              "odom0_config": _TWIST, "pose0": "/vo/pose", "pose0_config": _POSE_XY}
    params.update(extra)
    return parse_params(params)


def _odom(t: float, vx: float = 1.0, wz: float = 0.0) -> OdometryMeasurement:
    return OdometryMeasurement("odom0", t, linear_velocity_mps=np.array([vx, 0.0, 0.0]),
                               angular_velocity_radps=np.array([0.0, 0.0, wz]),
                               twist_covariance=np.eye(6) * 1e-3)


def _pose(t: float, x: float, y: float = 0.0, var: float = 0.01) -> PoseMeasurement:
    return PoseMeasurement("pose0", t, "odom", np.array([x, y, 0.0]), covariance=np.eye(6) * var)


def _stream() -> list:
    out = []
    for k in range(40):
        t = 0.05 * k
        out.append(_odom(t, wz=0.2))
        if k % 4 == 2:
            out.append(_pose(t + 0.01, t, 0.01 * k))
    return out


def _delay(records: list, by: int) -> list[int]:
    """Arrival order with the first pose after index 8 arriving ``by`` records late."""
    order = list(range(len(records)))
    i = next(k for k, r in enumerate(records) if r.sensor == "pose0" and k > 8)
    order.remove(i)
    order.insert(i + by, i)
    return order


def _run(core: FusionCore, records: list, arrival_order: list[int]) -> None:
    """Add records in ``arrival_order``, updating the filter to each arrival's stamp."""
    clock = -math.inf
    for i in arrival_order:
        clock = max(clock, records[i].stamp_s)
        core.add(records[i])
        core.update(clock)
    core.update(clock)


def test_late_measurement_is_refiltered_from_history_to_the_in_order_result() -> None:
    records = _stream()
    in_order = FusionCore(_config(smooth_lagged_data=True, history_length=1.0))
    _run(in_order, records, list(range(len(records))))
    late = FusionCore(_config(smooth_lagged_data=True, history_length=1.0))
    _run(late, records, _delay(records, 3))  # arrives 3 odometry messages (0.15 s) late
    assert late.stats.refiltered >= 1 and late.stats.too_old == 0
    np.testing.assert_allclose(late.output().state, in_order.output().state, atol=1e-9)
    np.testing.assert_allclose(late.output().covariance, in_order.output().covariance, atol=1e-12)


def test_late_measurement_older_than_history_is_dropped_and_counted() -> None:
    records = [_odom(0.05 * k) for k in range(40)] + [_pose(0.3, 0.3)]  # ≈ 1.7 s late
    core = FusionCore(_config(smooth_lagged_data=True, history_length=0.1))
    _run(core, records, list(range(len(records))))
    assert core.stats.too_old == 1 and core.stats.processed == 40


def test_without_smoothing_a_late_measurement_is_fused_without_prediction_and_counted() -> None:
    records = _stream()
    core = FusionCore(_config())
    _run(core, records, _delay(records, 3))
    assert core.stats.late == 1 and core.stats.refiltered == 0


def test_source_stamp_going_backwards_resets_or_is_dropped() -> None:
    core = FusionCore(_config(reset_on_time_jump=False))
    for t in (1.0, 1.1, 1.2):
        core.add(_odom(t))
        core.update(t)
    assert not core.add(_odom(1.05))
    assert core.stats.out_of_order == 1 and core.stats.resets == 0
    resetting = FusionCore(_config())  # reset_on_time_jump defaults to true here
    for t in (10.0, 10.1, 10.2):
        resetting.add(_odom(t))
        resetting.update(t)
    assert resetting.output().state[0] > 0.15
    assert resetting.add(_odom(0.5, vx=0.3))  # bag replay looped: time jumped back
    assert resetting.stats.resets == 1
    out = resetting.update(0.5)
    assert out.stamp_s == 0.5 and out.state[0] == 0.0 and out.state[6] == pytest.approx(0.3)


def test_clock_going_backwards_resets_the_filter() -> None:
    core = FusionCore(_config())
    core.add(_odom(5.0))
    core.update(5.0)
    assert core.initialized
    assert core.update(1.0) is None  # reset: nothing until a new measurement
    assert core.stats.resets == 1


def test_sensor_timeout_predicts_to_now() -> None:
    core = FusionCore(_config())
    core.add(_odom(0.0, vx=1.0))
    core.update(0.0)
    core.update(0.2)  # under the 0.5 s timeout: state stays at the measurement time
    assert core.output().stamp_s == 0.0
    out = core.update(1.0)
    assert out.stamp_s == 1.0 and out.state[0] == pytest.approx(1.0, abs=1e-9)
    assert core.stats.timeouts == 1


def test_gate_rejection_is_counted_per_part() -> None:
    core = FusionCore(_config(pose0_rejection_threshold=3.0))
    core.add(_pose(0.0, 0.0))
    core.add(_pose(0.1, 0.05))
    core.add(_pose(0.2, 25.0))  # 25 m jump
    core.update(0.3)
    assert core.stats.rejected == {"pose0_pose": 1}
    assert abs(core.output().state[0]) < 0.2


def test_nan_and_non_pd_records_are_counted_with_reason_never_fused() -> None:
    core = FusionCore(_config())
    core.add(_pose(0.0, 1.0))
    core.update(0.0)
    bad_cov = np.eye(6) * 0.01
    bad_cov[0, 1] = bad_cov[1, 0] = 1.0
    assert not core.add(_pose(0.1, math.nan))
    assert not core.add(PoseMeasurement("pose0", 0.2, "odom", np.array([1.0, 0, 0]),
                                        covariance=bad_cov))
    core.update(0.3)
    assert core.stats.invalid == {"nan": 1, "covariance_not_pd": 1}
    assert "pose0" in core.stats.last_invalid_reason
    out = core.output()
    assert np.all(np.isfinite(out.state)) and np.all(np.isfinite(out.covariance))
    assert out.state[0] == pytest.approx(1.0)


def test_set_pose_resets_state_and_ignores_older_data() -> None:
    core = FusionCore(_config())
    for t in (0.0, 0.1, 0.2):
        core.add(_odom(t))
    core.update(0.2)
    core.set_pose(PoseMeasurement("set_pose", 0.3, "odom", np.array([4.0, -2.0, 0.0]),
                                  covariance=np.eye(6) * 0.1))
    assert not core.add(_odom(0.25))  # before the reset
    assert core.stats.before_set_pose == 1
    out = core.update(0.3)
    assert out.state[:2].tolist() == [4.0, -2.0] and out.state[6] == 0.0
    assert out.covariance[0, 0] == pytest.approx(0.1)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(0, 3), min_size=8, max_size=8))
def test_any_lag_within_history_gives_the_in_order_estimate(lags: list[int]) -> None:
    """Property: pose messages arriving up to 3 odometry messages late change nothing.

    (Poses come every 4 odometry messages; a lag of 4 would reorder the pose source itself,
    which counts as its clock jumping back.)
    """
    records = _stream()
    reference = FusionCore(_config(smooth_lagged_data=True, history_length=2.0))
    _run(reference, records, list(range(len(records))))
    order = list(range(len(records)))
    poses = [i for i, r in enumerate(records) if r.sensor == "pose0"]
    for i, lag in zip(poses, lags, strict=False):
        order.remove(i)
        order.insert(min(len(order), order.index(i - 1) + 1 + lag) if i > 0 else 0, i)
    core = FusionCore(_config(smooth_lagged_data=True, history_length=2.0))
    _run(core, records, order)
    assert core.stats.too_old == 0 and core.stats.resets == 0
    assert (core.stats.refiltered > 0) == any(lags)
    np.testing.assert_allclose(core.output().state, reference.output().state, atol=1e-9)


def _tick_records(t: float, heading: float, rate: float) -> tuple:
    """The wheels' and the IMU's records of one lockstep tick (same stamp)."""
    q = np.array([0.0, 0.0, math.sin(heading / 2), math.cos(heading / 2)])
    wheels = OdometryMeasurement(
        "odom0", t, position_m=np.array([0.5 * t, 0.0, 0.0]), orientation_xyzw=q,
        linear_velocity_mps=np.array([0.5, 0.0, 0.0]),
        angular_velocity_radps=np.array([0.0, 0.0, rate]),
        pose_covariance=np.eye(6) * 1e-4, twist_covariance=np.eye(6) * 1e-3)
    ahrs = heading + 0.01 * math.sin(0.3 * t)
    qa = np.array([0.0, 0.0, math.sin(ahrs / 2), math.cos(ahrs / 2)])
    imu = ImuMeasurement("imu0", t, frame_id="base_link", orientation_xyzw=qa,
                         angular_velocity_radps=np.array([0.0, 0.0, rate + 0.002]),
                         orientation_covariance=np.eye(3) * 4.4e-4,
                         angular_velocity_covariance=np.eye(3) * 1.6e-5)
    return wheels, imu


def test_records_of_one_stamp_give_the_same_estimate_in_either_arrival_order() -> None:
    """Lockstep ticks: which of the wheels' and the IMU's records arrives first is the
    scheduler's choice; the shipped wo_imu.yaml (heading filter, EKF) must not see it."""
    params = load_params_file(Path(mario_fusion.__file__).parent / "config" / "wo_imu.yaml")
    params["frequency"] = 50.0
    config = parse_params(params)
    runs = []
    for flip in (lambda k: False, lambda k: True, lambda k: k % 3 == 0):
        core = FusionCore(config)
        heading, states = 0.0, []
        for k in range(1, 400):
            t = 0.02 * k
            rate = 0.3 * math.sin(0.05 * t)
            heading += rate * 0.02
            pair = _tick_records(t, heading, rate)
            for record in (pair[::-1] if flip(k) else pair):
                core.add(record)
            if k % 2 == 0:  # the filter's 50 Hz cycle on every other 100 Hz tick
                states.append(core.update(t).state)
        runs.append(np.array(states))
    assert np.array_equal(runs[0], runs[1]) and np.array_equal(runs[0], runs[2])
