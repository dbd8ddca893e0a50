"""Base controller parameters: one frozen dataclass, validated once (thesis ch. 4-5, DESIGN §1, §3).

Every field is also a ROS parameter of the ``base_controller`` node with the same name, so
the fields are flat (floats, bools, strings, 4-tuples of floats) rather than nested.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mario_base.errors import ParamsError

#: Wheel steering-axis positions in base_link (DESIGN §1, docs/interfaces.md), m.
_DEFAULT_WHEEL_X_M = (0.188, 0.188, -0.188, -0.188)
_DEFAULT_WHEEL_Y_M = (-0.188, 0.188, 0.188, -0.188)
#: Wheel radius (thesis Table 3.x "Driving wheel radius 0.0825 m").
_DEFAULT_WHEEL_RADIUS_M = 0.0825
#: 146 RPM DC motor (28PA51G) -> 146 * 2π / 60 rad/s = 1.263 m/s at r = 0.0825 m.
_DEFAULT_MAX_WHEEL_RATE_RAD_S = 146.0 * 2.0 * math.pi / 60.0
#: HerkuleX DRS-0101: ~320° range, kept at ±160° about the straight-ahead position.
_DEFAULT_STEER_LIMIT_RAD = math.radians(160.0)
#: DRS-0101 no-load speed 0.166 s / 60° = 6.31 rad/s.
_DEFAULT_MAX_STEER_RATE_RAD_S = math.radians(60.0) / 0.166
#: Singular disc radius q: about the wheel radius, i.e. an ICR closer than the wheel's own
#: footprint to its steering axis makes the wheel scrub in place (thesis ch. 5 leaves q free).
_DEFAULT_SINGULAR_RADIUS_M = 0.08


@dataclass(frozen=True)
class BaseParams:
    """Geometry, limits and timing of the 4WD4S base controller.

    Attributes are SI (m, s, rad); the wheel order is W1 front-right, W2 front-left,
    W3 rear-left, W4 rear-right.
    """

    wheel_x_m: tuple[float, float, float, float] = _DEFAULT_WHEEL_X_M
    wheel_y_m: tuple[float, float, float, float] = _DEFAULT_WHEEL_Y_M
    wheel_radius_m: float = _DEFAULT_WHEEL_RADIUS_M
    max_wheel_rate_rad_s: float = _DEFAULT_MAX_WHEEL_RATE_RAD_S
    steer_limit_rad: float = _DEFAULT_STEER_LIMIT_RAD
    max_steer_rate_rad_s: float = _DEFAULT_MAX_STEER_RATE_RAD_S
    cmd_vel_timeout_s: float = 0.5
    control_rate_hz: float = 50.0
    singularity_avoidance: bool = True
    singular_radius_m: float = _DEFAULT_SINGULAR_RADIUS_M
    #: Fade the correction in over this outer fraction of the disc (0 = the thesis's fuzzy
    #: correction as is). Table 5.2 moves an ICR at the very edge by up to 0.75 q where the
    #: geometry asks for none, so the corrected ICR jumped on entry and exit and the
    #: steering rate it demanded spiked; fading makes the corrected path continuous.
    singular_blend_fraction: float = 0.6
    #: Beyond these a /cmd_vel is refused (treated as stop) instead of desaturated.
    max_abs_linear_m_s: float = 5.0
    max_abs_angular_rad_s: float = 20.0
    #: Below these a twist component counts as zero when choosing the steering mode.
    min_linear_m_s: float = 1e-4
    min_angular_rad_s: float = 1e-4
    #: Scale wheel speeds by cos(worst steering error) while the wheels turn into place.
    alignment_scaling: bool = True
    #: Also run a control step the moment a new /cmd_vel arrives (not only on the timer):
    #: up to one control period less latency (`mario bench latency`: 12–13 → 1 ms median
    #: over 40 steps at 50 Hz, docs/base.md); more /joint_commands, which the hardware
    #: driver takes as the newest command for its own fixed-rate loop.
    command_on_cmd_vel: bool = True
    #: Lockstep simulation: step once per /cmd_vel, the timer only while /cmd_vel is late
    #: (older than 1.5 control periods), so each command comes from its own tick's twist
    #: and two same-seed drives agree (docs/sim.md).
    lockstep: bool = False
    #: Odometry covariance growth: position variance per metre driven (m²/m), heading
    #: variance per radian turned and per metre driven (rad²/rad, rad²/m).
    odom_var_xy_per_m: float = 4e-4
    odom_var_yaw_per_rad: float = 1e-3
    odom_var_yaw_per_m: float = 1e-3
    #: Slip-aware covariance (mario_base.odometry.WheelOdometry): the trailing window over
    #: which the wheels' Kabsch misfit is summed (s), and the gain g on the slip bound it
    #: implies (0: the constant model above; 1: the disagreement taken as a bias of its size;
    #: 30, the default since 25 Dec: the median ratio of the wheels' error to that bound over
    #: ten drives, docs/base.md and docs/fusion.md, *The slip covariance by default*).
    odom_slip_window_s: float = 1.0
    odom_var_slip_gain: float = 30.0
    #: Twist covariance of /wheel/odom: (m/s)² and (rad/s)².
    odom_twist_var_linear: float = 4e-4
    odom_twist_var_angular: float = 2.5e-3
    odom_frame_id: str = "odom"
    base_frame_id: str = "base_link"
    wheel_xy_m: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("wheel_x_m", "wheel_y_m"):
            value = getattr(self, name)
            try:
                as_tuple = tuple(float(v) for v in value)
            except (TypeError, ValueError):
                msg = f"{name} must be 4 numbers, got {value!r}"
                raise ParamsError(msg) from None
            if len(as_tuple) != 4 or not all(math.isfinite(v) for v in as_tuple):
                msg = f"{name} must be 4 finite numbers, got {value!r}"
                raise ParamsError(msg)
            object.__setattr__(self, name, as_tuple)
        positive = ("wheel_radius_m", "max_wheel_rate_rad_s", "steer_limit_rad",
                    "max_steer_rate_rad_s", "odom_slip_window_s", "cmd_vel_timeout_s",
                    "control_rate_hz", "singular_radius_m", "max_abs_linear_m_s",
                    "max_abs_angular_rad_s", "min_linear_m_s", "min_angular_rad_s")
        non_negative = ("odom_var_xy_per_m", "odom_var_yaw_per_rad", "odom_var_yaw_per_m",
                        "odom_var_slip_gain", "odom_twist_var_linear", "odom_twist_var_angular",
                        "singular_blend_fraction")
        for name in positive + non_negative:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                msg = f"{name} must be a number, got {value!r}"
                raise ParamsError(msg)
            if not math.isfinite(value) or value < 0 or (name in positive and value == 0):
                kind = "positive" if name in positive else "non-negative"
                msg = f"{name} must be finite and {kind}, got {value!r}"
                raise ParamsError(msg)
            object.__setattr__(self, name, float(value))
        for name in ("singularity_avoidance", "alignment_scaling", "command_on_cmd_vel",
                     "lockstep"):
            if not isinstance(getattr(self, name), bool):
                msg = f"{name} must be true or false, got {getattr(self, name)!r}"
                raise ParamsError(msg)
        for name in ("odom_frame_id", "base_frame_id"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                msg = f"{name} must be a non-empty string, got {getattr(self, name)!r}"
                raise ParamsError(msg)
        if not math.pi / 2 <= self.steer_limit_rad <= math.pi:
            msg = (f"steer_limit_rad must be in [π/2, π] so that ψ or ψ±π always fits, "
                   f"got {self.steer_limit_rad!r}")
            raise ParamsError(msg)
        if self.singular_blend_fraction > 1.0:
            msg = f"singular_blend_fraction must be in [0, 1], got {self.singular_blend_fraction!r}"
            raise ParamsError(msg)
        wheel_xy = np.column_stack([self.wheel_x_m, self.wheel_y_m]).astype(np.float64)
        spacing = np.linalg.norm(wheel_xy[:, None, :] - wheel_xy[None, :, :], axis=-1)
        np.fill_diagonal(spacing, np.inf)
        if np.min(spacing) <= 2.0 * self.singular_radius_m:
            msg = (f"singular_radius_m {self.singular_radius_m!r} makes the singular discs of "
                   f"two wheels overlap (closest wheels {np.min(spacing):.3f} m apart)")
            raise ParamsError(msg)
        if np.min(np.linalg.norm(wheel_xy, axis=1)) <= self.singular_radius_m:
            msg = (f"singular_radius_m {self.singular_radius_m!r} puts the base centre inside "
                   f"a singular disc")
            raise ParamsError(msg)
        wheel_xy.setflags(write=False)
        object.__setattr__(self, "wheel_xy_m", wheel_xy)

    @property
    def max_wheel_speed_m_s(self) -> float:
        """Ground speed of a wheel at its rate limit, m/s."""
        return self.max_wheel_rate_rad_s * self.wheel_radius_m

    @property
    def control_period_s(self) -> float:
        """Period of the control timer, s."""
        return 1.0 / self.control_rate_hz

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of the settable fields (the node's ROS parameters)."""
        return tuple(f.name for f in dataclasses.fields(cls) if f.init)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> BaseParams:
        """Build from a mapping of field names (a YAML's ros__parameters); unknown keys refused."""
        known = set(cls.field_names())
        unknown = sorted(set(values) - known)
        if unknown:
            msg = f"unknown base parameter(s) {unknown}; known: {sorted(known)}"
            raise ParamsError(msg)
        kwargs = dict(values)
        for name in ("wheel_x_m", "wheel_y_m"):
            if name in kwargs and not isinstance(kwargs[name], (list, tuple, np.ndarray)):
                msg = f"{name} must be a list of 4 numbers, got {kwargs[name]!r}"
                raise ParamsError(msg)
        return cls(**kwargs)

    def as_mapping(self) -> dict[str, Any]:
        """The settable fields as plain Python values (lists for the wheel positions)."""
        out: dict[str, Any] = {}
        for name in self.field_names():
            value = getattr(self, name)
            out[name] = list(value) if isinstance(value, tuple) else value
        return out
