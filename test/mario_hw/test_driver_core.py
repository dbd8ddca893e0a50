"""The driver's pure rules, table-driven: watchdog, clipping, health, what each cycle sends."""

from __future__ import annotations

import math

import pytest

from mario_hw import driver_core as core
from mario_hw.errors import HwConfigError
from mario_hw.params import HwParams

STEER = (0.1, -0.2, 0.3, -0.4)
WHEEL = (1.0, 2.0, 3.0, 4.0)
ZERO = (0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize(("now", "last", "failing", "steer", "wheel", "reason"), [
    (1.0, None, [], None, ZERO, "no command"),
    (1.0, 0.9, [], STEER, WHEEL, "command"),
    (1.0, 0.5, [], STEER, WHEEL, "command"),           # exactly at the timeout: still fresh
    (1.0, 0.49, [], None, ZERO, "watchdog"),            # stale: wheels stop, steering holds
    (1.0, 0.9, ["servo2 (id 2)"], STEER, ZERO, "faults: servo2 (id 2)"),
    (1.0, 0.2, ["servo2 (id 2)"], None, ZERO, "watchdog"),  # the watchdog wins
])
def test_targets_table(now, last, failing, steer, wheel, reason):
    out = core.targets(now, STEER, WHEEL, last, 0.5, failing)
    assert out == core.Targets(steer, wheel, reason)


def test_non_finite_commands_never_reach_the_wheels():
    out = core.targets(1.0, (0.0, math.nan, 0.0, 0.0), WHEEL, 0.99, 0.5, [])
    assert out.wheel_rad_s == ZERO and out.steer_rad is None


def test_clipping_reports_which_joints():
    steer, clipped = core.clip_steering((0.0, 3.0, -3.0, 1.0), 2.5)
    assert steer == (0.0, 2.5, -2.5, 1.0) and clipped == [1, 2]


def test_health_logs_the_first_failure_the_threshold_and_the_recovery():
    h = core.DeviceHealth("motor controller 0x80")
    lines = [h.failure("timeout", 3) for _ in range(4)]
    assert lines[0] == "motor controller 0x80: timeout"
    assert lines[1] is None and lines[3] is None
    assert "3 consecutive failures" in lines[2]
    assert core.failing([h], 3) == ["motor controller 0x80"]
    assert h.success() == "motor controller 0x80: answers again after 4 failed cycle(s)"
    assert core.failing([h], 3) == [] and h.errors == 4 and h.success() is None


def test_params_refuse_what_would_reach_an_actuator_wrongly():
    assert HwParams().servo_calibrations()[0].servo_id == 1
    with pytest.raises(HwConfigError, match="servo_ids"):
        HwParams(servo_ids=(1, 2, 3))
    with pytest.raises(HwConfigError, match="direction"):
        HwParams(servo_directions=(1, 1, 0, 1))
    with pytest.raises(HwConfigError, match="servo_baud"):
        HwParams(servo_baud=115201)
    with pytest.raises(HwConfigError, match="unknown hw parameters"):
        HwParams.from_mapping({"loop_rate": 50.0})
    with pytest.raises(HwConfigError, match="command_timeout_s"):
        HwParams(command_timeout_s=math.nan)
