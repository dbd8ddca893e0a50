"""Route specifications for the route follower, parsed from strings (pure).

Path routes (tracked against the pose, see :mod:`mario_teleop.follower`) are made
of *legs*: a :class:`DriveLeg` is a chain of lines and arcs with a heading policy
(heading along the path tangent, or held fixed for crab driving) and a stop at its
end; a :class:`SpotTurnLeg` turns on the spot to a heading. Time-scripted routes
(``mixed``, ``icr-sweep``) give the body twist as a function of time.

Specs: ``rectangle:WxH[:R]`` (R: corner arc radius, default 0 = spot turns),
``orchard-loop[:LxS]`` (row length × row spacing, default 78x3), ``crab-square[:S]``
(default 4), ``mixed``, ``icr-sweep[:I]`` (every wheel in turn, or only wheel I = 1..4,
W1..W4 as DESIGN.md §1). Positions are in the odom frame with the
robot starting at the origin facing +x; angles CCW.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from mario_teleop.errors import RouteSpecError
from mario_teleop.twist import BodyTwist

_DEFAULT_SPEED_M_S = 0.5
_MAX_SPEED_M_S = 1.263
_DEFAULT_ROW_LENGTH_M = 78.0
_DEFAULT_ROW_SPACING_M = 3.0
_DEFAULT_CRAB_SIDE_M = 4.0
#: W1..W4 in base_link (front-right, front-left, rear-left, rear-right), m (DESIGN.md §1).
_DEFAULT_WHEEL_AXES_M: tuple[tuple[float, float], ...] = (
    (0.188, -0.188), (0.188, 0.188), (-0.188, 0.188), (-0.188, -0.188))
_SCRIPT_MAX_ACCEL_M_S2 = 0.45
_SCRIPT_MAX_YAW_ACCEL_RAD_S2 = 0.9

Point = tuple[float, float]


# --- geometry -------------------------------------------------------------------------

@dataclass(frozen=True)
class Line:
    """A straight segment from ``start`` to ``end`` (m)."""

    start: Point
    end: Point

    @property
    def length_m(self) -> float:
        """Length, m."""
        return math.dist(self.start, self.end)


@dataclass(frozen=True)
class Arc:
    """A circular arc about ``center`` (m): radius, start angle, signed sweep (+ = CCW), rad."""

    center: Point
    radius_m: float
    start_angle_rad: float
    sweep_rad: float

    @property
    def length_m(self) -> float:
        """Length, m."""
        return self.radius_m * abs(self.sweep_rad)

    def point_at(self, angle_rad: float) -> Point:
        """The point at polar angle ``angle_rad`` about the centre."""
        return (self.center[0] + self.radius_m * math.cos(angle_rad),
                self.center[1] + self.radius_m * math.sin(angle_rad))


Segment = Line | Arc


@dataclass(frozen=True)
class DriveLeg:
    """Drive along ``segments`` and stop at the end.

    ``fixed_heading_rad`` None: the heading follows the path tangent (forward
    driving); a number: the heading is held there (crab driving).
    """

    segments: tuple[Segment, ...]
    fixed_heading_rad: float | None = None

    @property
    def length_m(self) -> float:
        """Path length, m."""
        return sum(s.length_m for s in self.segments)


@dataclass(frozen=True)
class SpotTurnLeg:
    """Turn on the spot at ``position`` (m) to ``heading_rad``, by the signed ``turn_rad``."""

    position: Point
    heading_rad: float
    turn_rad: float


Leg = DriveLeg | SpotTurnLeg


def _check_speed(speed_m_s: float) -> None:
    if not (math.isfinite(speed_m_s) and 0.0 < speed_m_s <= _MAX_SPEED_M_S):
        msg = f"route speed must be in (0, {_MAX_SPEED_M_S}] m/s, got {speed_m_s}"
        raise RouteSpecError(msg)


def _check_positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        msg = f"{name} must be a positive length, got {value}"
        raise RouteSpecError(msg)


# --- path routes ----------------------------------------------------------------------

@dataclass(frozen=True)
class RectangleRoute:
    """``rectangle:WxH[:R]``: the perimeter counter-clockwise from the origin facing +x.

    Corners are spot turns (R = 0) or coordinated arcs of radius R; the corner at
    the start is not rounded, so the route ends where it began.
    """

    width_m: float
    height_m: float
    speed_m_s: float = _DEFAULT_SPEED_M_S
    corner_radius_m: float = 0.0

    def __post_init__(self) -> None:
        _check_positive("rectangle width", self.width_m)
        _check_positive("rectangle height", self.height_m)
        _check_speed(self.speed_m_s)
        r = self.corner_radius_m
        if not (math.isfinite(r) and 0.0 <= r <= min(self.width_m, self.height_m) / 2.0):
            msg = (f"rectangle corner radius must be in [0, {min(self.width_m, self.height_m) / 2}]"
                   f" m for {self.width_m}x{self.height_m}, got {r}")
            raise RouteSpecError(msg)

    @property
    def distance_m(self) -> float:
        """Path length: 2(W + H), less (2 − π/2)·R at each of the three rounded corners."""
        cut_m = 3.0 * (2.0 - math.pi / 2.0) * self.corner_radius_m
        return 2.0 * (self.width_m + self.height_m) - cut_m

    @property
    def legs(self) -> tuple[Leg, ...]:
        """Drive and spot-turn legs."""
        w, h, r = self.width_m, self.height_m, self.corner_radius_m
        if r == 0.0:
            corners = ((0.0, 0.0), (w, 0.0), (w, h), (0.0, h), (0.0, 0.0))
            legs: list[Leg] = []
            for k in range(4):
                legs.append(DriveLeg((Line(corners[k], corners[k + 1]),)))
                if k < 3:
                    legs.append(SpotTurnLeg(corners[k + 1], (k + 1) * math.pi / 2.0, math.pi / 2.0))
            return tuple(legs)
        half = math.pi / 2.0
        segments: tuple[Segment, ...] = (
            Line((0.0, 0.0), (w - r, 0.0)),
            Arc((w - r, r), r, -half, half),
            Line((w, r), (w, h - r)),
            Arc((w - r, h - r), r, 0.0, half),
            Line((w - r, h), (r, h)),
            Arc((r, h - r), r, half, half),
            Line((0.0, h - r), (0.0, 0.0)),
        )
        return (DriveLeg(segments),)


@dataclass(frozen=True)
class OrchardLoopRoute:
    """``orchard-loop[:LxS]``: up one alley, headland turn left, back down the next one.

    Tree rows run along +x at y = ±S/2; the robot drives +x along y = 0 to x = L,
    turns left on a semicircle of radius S/2 into the next alley (y = S), drives −x
    back to x = 0 and turns left (radius S/2) back to the start: 2L + πS.
    """

    row_length_m: float = _DEFAULT_ROW_LENGTH_M
    row_spacing_m: float = _DEFAULT_ROW_SPACING_M
    speed_m_s: float = _DEFAULT_SPEED_M_S

    def __post_init__(self) -> None:
        _check_positive("orchard row length", self.row_length_m)
        _check_positive("orchard row spacing", self.row_spacing_m)
        _check_speed(self.speed_m_s)

    @property
    def distance_m(self) -> float:
        """Path length: 2L + πS."""
        return 2.0 * self.row_length_m + math.pi * self.row_spacing_m

    @property
    def legs(self) -> tuple[Leg, ...]:
        """One drive leg with the heading along the path."""
        length, spacing = self.row_length_m, self.row_spacing_m
        r = spacing / 2.0
        segments: tuple[Segment, ...] = (
            Line((0.0, 0.0), (length, 0.0)),
            Arc((length, r), r, -math.pi / 2.0, math.pi),
            Line((length, spacing), (0.0, spacing)),
            Arc((0.0, r), r, math.pi / 2.0, math.pi),
        )
        return (DriveLeg(segments),)


@dataclass(frozen=True)
class CrabSquareRoute:
    """``crab-square[:S]``: legs +x, +y, −x, −y of side S at constant heading (θ̇ = 0)."""

    side_m: float = _DEFAULT_CRAB_SIDE_M
    speed_m_s: float = _DEFAULT_SPEED_M_S

    def __post_init__(self) -> None:
        _check_positive("crab-square side", self.side_m)
        _check_speed(self.speed_m_s)

    @property
    def distance_m(self) -> float:
        """Path length: 4S."""
        return 4.0 * self.side_m

    @property
    def legs(self) -> tuple[Leg, ...]:
        """Four straight legs, heading held at 0, a stop at each corner."""
        s = self.side_m
        corners = ((0.0, 0.0), (s, 0.0), (s, s), (0.0, s), (0.0, 0.0))
        return tuple(DriveLeg((Line(corners[k], corners[k + 1]),), fixed_heading_rad=0.0)
                     for k in range(4))


# --- time-scripted routes -------------------------------------------------------------

def raised_cosine(fraction: float) -> float:
    """0 → 1 smoothly over fraction ∈ [0, 1] (zero slope at both ends); clamped outside."""
    f = min(1.0, max(0.0, fraction))
    return 0.5 * (1.0 - math.cos(math.pi * f))


@dataclass(frozen=True)
class ScriptSegment:
    """Ramp a twist up (raised cosine, ``ramp_s``), hold it ``hold_s``, ramp it down."""

    label: str
    twist: BodyTwist
    hold_s: float
    ramp_s: float

    @property
    def duration_s(self) -> float:
        """Ramp up + hold + ramp down, s."""
        return 2.0 * self.ramp_s + self.hold_s

    def scale_at(self, t_s: float) -> float:
        """The envelope 0..1 at ``t_s`` from the segment's start."""
        if t_s < self.ramp_s:
            return raised_cosine(t_s / self.ramp_s)
        if t_s < self.ramp_s + self.hold_s:
            return 1.0
        return raised_cosine((self.duration_s - t_s) / self.ramp_s)


def _ramp_for(twist: BodyTwist, min_ramp_s: float) -> float:
    """A ramp long enough that the raised cosine's peak slope A·π/(2T) stays in the limits."""
    return max(min_ramp_s,
               math.pi * twist.speed_m_s() / (2.0 * _SCRIPT_MAX_ACCEL_M_S2),
               math.pi * abs(twist.wz_rad_s) / (2.0 * _SCRIPT_MAX_YAW_ACCEL_RAD_S2))


#: (label, v_x / speed, v_y / speed, θ̇ rad/s, hold s): every steering mode of §4.3.1.
_MIXED_SCRIPT: tuple[tuple[str, float, float, float, float], ...] = (
    ("forward", 1.0, 0.0, 0.0, 5.0),
    ("crab left", 0.0, 0.6, 0.0, 4.0),
    ("crab diagonal", 0.6, -0.6, 0.0, 3.0),
    ("spot turn left", 0.0, 0.0, 0.5, 3.0),
    ("coordinated arc left", 1.0, 0.0, 0.3, 6.0),
    ("reverse", -0.6, 0.0, 0.0, 2.0),
    ("coordinated with side slip", 0.6, 0.4, -0.3, 5.0),
    ("spot turn right", 0.0, 0.0, -0.5, 3.0),
    ("coordinated arc right", 0.8, 0.0, -0.4, 4.0),
)


@dataclass(frozen=True)
class MixedRoute:
    """``mixed``: forward, crab, spot turns and coordinated arcs, each ramped up and down.

    Like the recorded joystick drive of thesis §4.4.1 (all combinations of v_x, v_y
    and θ̇); linear parts scale with ``speed_m_s``. About a minute at 0.5 m/s.
    """

    speed_m_s: float = _DEFAULT_SPEED_M_S
    min_ramp_s: float = 1.0
    segments: tuple[ScriptSegment, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check_speed(self.speed_m_s)
        _check_positive("mixed min_ramp_s", self.min_ramp_s)
        segments = []
        for label, fx, fy, wz, hold_s in _MIXED_SCRIPT:
            twist = BodyTwist(fx * self.speed_m_s, fy * self.speed_m_s, wz)
            segments.append(ScriptSegment(label, twist, hold_s, _ramp_for(twist, self.min_ramp_s)))
        object.__setattr__(self, "segments", tuple(segments))

    @property
    def duration_s(self) -> float:
        """Total script time, s."""
        return sum(s.duration_s for s in self.segments)

    def command_at(self, t_s: float) -> BodyTwist:
        """The scripted body twist ``t_s`` after the start (zero before and after)."""
        if t_s < 0.0:
            return BodyTwist()
        start = 0.0
        for seg in self.segments:
            if t_s < start + seg.duration_s:
                k = seg.scale_at(t_s - start)
                return BodyTwist(k * seg.twist.vx_m_s, k * seg.twist.vy_m_s, k * seg.twist.wz_rad_s)
            start += seg.duration_s
        return BodyTwist()


@dataclass(frozen=True)
class IcrSweepRoute:
    """``icr-sweep``: at constant θ̇, move the ICR through each wheel's steering axis.

    For wheel i the ICR travels along the body-x line through W_i from W_i − (h, 0)
    to W_i + (h, 0) at constant speed; the twist is v_x = θ̇·ICR_y, v_y = −θ̇·ICR_x
    (the inverse of ICR = (−v_y, v_x)/θ̇, eq 4.7). Before and after each sweep the
    whole twist is scaled smoothly from and to zero, which keeps the ICR where it
    is, then the robot rests ``pause_s``.
    """

    yaw_rate_rad_s: float = 0.4
    half_width_m: float = 0.15
    sweep_s: float = 6.0
    ramp_s: float = 2.0
    pause_s: float = 1.0
    wheel_axes_m: tuple[tuple[float, float], ...] = _DEFAULT_WHEEL_AXES_M

    def __post_init__(self) -> None:
        if not (math.isfinite(self.yaw_rate_rad_s) and 0.0 < abs(self.yaw_rate_rad_s) <= 1.0):
            msg = (f"icr-sweep yaw rate must be non-zero with |θ̇| <= 1 rad/s, "
                   f"got {self.yaw_rate_rad_s}")
            raise RouteSpecError(msg)
        for name in ("half_width_m", "sweep_s", "ramp_s"):
            _check_positive(f"icr-sweep {name}", getattr(self, name))
        if not (math.isfinite(self.pause_s) and self.pause_s >= 0.0):
            msg = f"icr-sweep pause_s must be >= 0, got {self.pause_s}"
            raise RouteSpecError(msg)
        if not self.wheel_axes_m:
            msg = f"icr-sweep needs at least one wheel axis, got {self.wheel_axes_m!r}"
            raise RouteSpecError(msg)

    @property
    def period_s(self) -> float:
        """Time per wheel: ramp up, sweep, ramp down, pause, s."""
        return 2.0 * self.ramp_s + self.sweep_s + self.pause_s

    @property
    def duration_s(self) -> float:
        """Total script time, s."""
        return self.period_s * len(self.wheel_axes_m)

    def icr_at(self, t_s: float) -> tuple[int, Point, float] | None:
        """(wheel index 0..3, commanded ICR in base_link (m), envelope 0..1), or None at rest."""
        if t_s < 0.0 or t_s >= self.duration_s:
            return None
        wheel = int(t_s // self.period_s)
        tau = t_s - wheel * self.period_s
        wx, wy = self.wheel_axes_m[wheel]
        h = self.half_width_m
        if tau < self.ramp_s:
            return wheel, (wx - h, wy), raised_cosine(tau / self.ramp_s)
        if tau < self.ramp_s + self.sweep_s:
            u = -h + 2.0 * h * (tau - self.ramp_s) / self.sweep_s
            return wheel, (wx + u, wy), 1.0
        if tau < 2.0 * self.ramp_s + self.sweep_s:
            return wheel, (wx + h, wy), raised_cosine((2.0 * self.ramp_s + self.sweep_s - tau)
                                                      / self.ramp_s)
        return None

    def command_at(self, t_s: float) -> BodyTwist:
        """The scripted body twist ``t_s`` after the start (zero at rest)."""
        state = self.icr_at(t_s)
        if state is None:
            return BodyTwist()
        _, (icr_x, icr_y), k = state
        w = k * self.yaw_rate_rad_s
        return BodyTwist(w * icr_y, -w * icr_x, w)


PathRoute = RectangleRoute | OrchardLoopRoute | CrabSquareRoute
ScriptRoute = MixedRoute | IcrSweepRoute
Route = PathRoute | ScriptRoute

_NUMBER = r"(\d+(?:\.\d*)?|\.\d+)"
_RECTANGLE = re.compile(rf"rectangle:{_NUMBER}x{_NUMBER}(?::{_NUMBER})?")
_ORCHARD = re.compile(rf"orchard-loop(?::{_NUMBER}x{_NUMBER})?")
_CRAB = re.compile(rf"crab-square(?::{_NUMBER})?")
_ICR_SWEEP = re.compile(r"icr-sweep(?::(\d+))?")


def parse_route(spec: str, speed_m_s: float = _DEFAULT_SPEED_M_S) -> Route:
    """A route from its specification string (see the module docstring)."""
    text = spec.strip().lower()
    try:
        if m := _RECTANGLE.fullmatch(text):
            radius = float(m.group(3)) if m.group(3) else 0.0
            return RectangleRoute(float(m.group(1)), float(m.group(2)), speed_m_s, radius)
        if m := _ORCHARD.fullmatch(text):
            if m.group(1):
                return OrchardLoopRoute(float(m.group(1)), float(m.group(2)), speed_m_s)
            return OrchardLoopRoute(speed_m_s=speed_m_s)
        if m := _CRAB.fullmatch(text):
            side = float(m.group(1)) if m.group(1) else _DEFAULT_CRAB_SIDE_M
            return CrabSquareRoute(side, speed_m_s)
        if text == "mixed":
            return MixedRoute(speed_m_s)
        if m := _ICR_SWEEP.fullmatch(text):
            return _icr_sweep(m.group(1))
    except RouteSpecError as err:
        msg = f"route {spec!r}: {err}"
        raise RouteSpecError(msg) from None
    msg = (f"unknown route {spec!r}; expected rectangle:WxH[:R], orchard-loop[:LxS], "
           f"crab-square[:S], mixed or icr-sweep[:I]")
    raise RouteSpecError(msg)


def _icr_sweep(wheel: str | None) -> IcrSweepRoute:
    """``icr-sweep`` sweeps every wheel axis in turn; ``icr-sweep:I`` only wheel I (1-4)."""
    if wheel is None:
        return IcrSweepRoute()
    axes = _DEFAULT_WHEEL_AXES_M
    if not 1 <= int(wheel) <= len(axes):
        msg = f"icr-sweep wheel must be 1..{len(axes)} (W1..W4), got {wheel}"
        raise RouteSpecError(msg)
    return IcrSweepRoute(wheel_axes_m=(axes[int(wheel) - 1],))


def is_scripted(route: Route) -> bool:
    """True for time-scripted routes (feedforward), False for tracked paths."""
    return isinstance(route, MixedRoute | IcrSweepRoute)
