"""Route specifications: parsing, distances by hand, and the scripted routes' content."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mario_teleop.errors import RouteSpecError
from mario_teleop.routes import (
    CrabSquareRoute,
    DriveLeg,
    IcrSweepRoute,
    Line,
    MixedRoute,
    OrchardLoopRoute,
    RectangleRoute,
    SpotTurnLeg,
    parse_route,
    raised_cosine,
)
from mario_teleop.twist import steering_mode_of


def test_rectangle_6x4_is_20_m_with_spot_turns_left() -> None:
    route = parse_route("rectangle:6x4", 0.5)
    assert isinstance(route, RectangleRoute)
    assert route.distance_m == pytest.approx(20.0)
    drives = [leg for leg in route.legs if isinstance(leg, DriveLeg)]
    turns = [leg for leg in route.legs if isinstance(leg, SpotTurnLeg)]
    assert sum(d.length_m for d in drives) == pytest.approx(20.0)
    assert [t.turn_rad for t in turns] == pytest.approx([math.pi / 2] * 3)  # all left
    first, last = drives[0].segments[0], drives[-1].segments[-1]
    assert isinstance(first, Line) and first.start == (0.0, 0.0) and first.end == (6.0, 0.0)
    assert isinstance(last, Line) and last.end == (0.0, 0.0)


def test_rectangle_with_arcs_is_shorter_by_the_cut_corners() -> None:
    route = parse_route("rectangle:6x4:1", 0.5)
    # three corners each replace 2 m of straight with a quarter circle of π/2 m
    assert route.distance_m == pytest.approx(20.0 - 3 * (2.0 - math.pi / 2))
    (leg,) = route.legs
    assert leg.length_m == pytest.approx(route.distance_m)


def test_orchard_loop_is_about_165_m() -> None:
    route = parse_route("orchard-loop")
    assert isinstance(route, OrchardLoopRoute)
    assert (route.row_length_m, route.row_spacing_m) == (78.0, 3.0)
    # 2 × 78 m of alley plus two semicircles of radius 1.5 m: 156 + 3π
    assert route.distance_m == pytest.approx(156.0 + 3.0 * math.pi)
    assert route.distance_m == pytest.approx(165.0, abs=0.5)
    (leg,) = route.legs
    assert leg.length_m == pytest.approx(route.distance_m)
    assert leg.fixed_heading_rad is None


def test_orchard_loop_parameters_parse() -> None:
    route = parse_route("orchard-loop:50x4", 1.0)
    assert route.distance_m == pytest.approx(100.0 + 4.0 * math.pi)


def test_crab_square_holds_heading_on_four_legs() -> None:
    route = parse_route("crab-square")
    assert isinstance(route, CrabSquareRoute) and route.side_m == 4.0
    assert route.distance_m == pytest.approx(16.0)
    directions = []
    for leg in route.legs:
        assert isinstance(leg, DriveLeg) and leg.fixed_heading_rad == 0.0
        (seg,) = leg.segments
        directions.append(tuple(np.sign(np.subtract(seg.end, seg.start))))
    assert directions == [(1, 0), (0, 1), (-1, 0), (0, -1)]
    assert parse_route("crab-square:2.5").distance_m == pytest.approx(10.0)


@pytest.mark.parametrize("spec", ["rectangle", "rectangle:6", "rectangle:0x4", "square:4",
                                  "crab-square:-1", "rectangle:6x4:3", "orchard-loop:78"])
def test_bad_specs_are_refused_quoting_the_spec(spec: str) -> None:
    with pytest.raises(RouteSpecError, match=spec.split(":")[0]):
        parse_route(spec)


def test_speed_is_checked() -> None:
    with pytest.raises(RouteSpecError, match=re.escape("2.0")):
        parse_route("rectangle:6x4", 2.0)


def _sample(route: MixedRoute | IcrSweepRoute, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, route.duration_s + 1.0, dt)
    cmd = np.array([[c.vx_m_s, c.vy_m_s, c.wz_rad_s] for c in map(route.command_at, t)])
    return t, cmd


def _modes(route: MixedRoute | IcrSweepRoute) -> dict[str, float]:
    """Seconds spent in each steering mode."""
    _, cmd = _sample(route)
    seconds: dict[str, float] = {}
    from mario_teleop.twist import BodyTwist
    for row in cmd:
        mode = steering_mode_of(BodyTwist(*row), eps=1e-3)
        seconds[mode] = seconds.get(mode, 0.0) + 0.01
    return seconds


def test_mixed_covers_every_steering_mode_in_about_a_minute() -> None:
    route = parse_route("mixed", 0.5)
    assert isinstance(route, MixedRoute)
    assert 50.0 <= route.duration_s <= 70.0
    seconds = _modes(route)
    for mode in ("crab", "spot_turn", "coordinated"):
        assert seconds.get(mode, 0.0) > 5.0, seconds
    assert seconds.get("stop", 0.0) > 0.0  # it comes to rest between segments
    labels = {s.label.split()[0] for s in route.segments}
    assert {"forward", "crab", "spot", "coordinated", "reverse"} <= labels


@pytest.mark.parametrize("spec", ["mixed", "icr-sweep"])
def test_scripts_start_and_end_at_rest_with_trackable_accelerations(spec: str) -> None:
    route = parse_route(spec, 0.5)
    _, cmd = _sample(route)
    assert np.all(cmd[0] == 0.0) and np.all(cmd[-1] == 0.0)
    acc = np.abs(np.diff(cmd, axis=0)) / 0.01
    assert np.hypot(acc[:, 0], acc[:, 1]).max() <= 0.5
    assert acc[:, 2].max() <= 1.0
    assert np.abs(cmd[:, 2]).max() <= 1.0
    assert np.hypot(cmd[:, 0], cmd[:, 1]).max() <= 0.5 + 1e-9


def test_icr_sweep_passes_through_every_wheel_axis() -> None:
    route = parse_route("icr-sweep")
    assert isinstance(route, IcrSweepRoute)
    _, cmd = _sample(route, dt=0.005)
    turning = np.abs(cmd[:, 2]) > 1e-6
    # ICR = (−v_y, v_x) / θ̇ (eq 4.7), from the commands themselves
    icr = np.column_stack((-cmd[turning, 1], cmd[turning, 0])) / cmd[turning, 2:3]
    for wheel in [(0.188, -0.188), (0.188, 0.188), (-0.188, 0.188), (-0.188, -0.188)]:
        assert np.min(np.linalg.norm(icr - wheel, axis=1)) < 1e-3
    # the ICR stays within 0.15 m of a wheel axis whenever the robot moves
    axes = np.array(route.wheel_axes_m)
    nearest = np.min(np.linalg.norm(icr[:, None, :] - axes[None], axis=2), axis=1)
    assert nearest.max() <= 0.15 + 1e-9
    seconds = _modes(route)
    assert seconds.get("coordinated", 0.0) > 30.0
    assert seconds.get("stop", 0.0) >= 4 * 1.0  # the rests between wheels


@given(st.floats(0.0, 44.0, allow_nan=False))
def test_icr_sweep_command_inverts_eq_4_7(t_s: float) -> None:
    route = IcrSweepRoute()
    state = route.icr_at(t_s)
    cmd = route.command_at(t_s)
    if state is None or state[2] == 0.0:
        assert cmd.speed_m_s() == 0.0 and cmd.wz_rad_s == 0.0
        return
    _, (icr_x, icr_y), _ = state
    assert -cmd.vy_m_s / cmd.wz_rad_s == pytest.approx(icr_x)
    assert cmd.vx_m_s / cmd.wz_rad_s == pytest.approx(icr_y)


@given(st.floats(-1.0, 2.0, allow_nan=False), st.floats(-1.0, 2.0, allow_nan=False))
def test_raised_cosine_is_monotone_and_bounded(a: float, b: float) -> None:
    ra, rb = raised_cosine(a), raised_cosine(b)
    assert 0.0 <= ra <= 1.0
    if a <= b:
        assert ra <= rb + 1e-15


def test_icr_sweep_of_one_wheel_crosses_only_that_axis() -> None:
    """``icr-sweep:2``: the thesis Fig 5.7 case, wheel W2 (front-left) alone, in 11 s."""
    route = parse_route("icr-sweep:2")
    assert isinstance(route, IcrSweepRoute)
    assert route.wheel_axes_m == ((0.188, 0.188),)  # W2 of DESIGN.md §1
    assert route.duration_s == pytest.approx(2 * 2.0 + 6.0 + 1.0)
    _, cmd = _sample(route, dt=0.005)
    turning = np.abs(cmd[:, 2]) > 1e-6
    icr = np.column_stack((-cmd[turning, 1], cmd[turning, 0])) / cmd[turning, 2:3]
    assert np.min(np.linalg.norm(icr - (0.188, 0.188), axis=1)) < 1e-3
    for other in [(0.188, -0.188), (-0.188, 0.188), (-0.188, -0.188)]:
        assert np.min(np.linalg.norm(icr - other, axis=1)) > 0.2
    for bad in ("icr-sweep:0", "icr-sweep:5"):
        with pytest.raises(RouteSpecError, match=re.escape("1..4")):
            parse_route(bad)
