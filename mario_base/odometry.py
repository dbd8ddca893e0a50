"""Wheel odometry: Kabsch forward kinematics on the wheel contact points (thesis eqs 4.12-4.13).

Each wheel's contact point moves by r·Δφ_i along its steering direction (the mean of the
angles at the two ends of the step); the best-fit rigid transform between the old and new
points is the base's motion over the step, in the old body frame. Poses are
(x m, y m, θ rad) in the odom frame; covariances are 3 × 3 over (x, y, θ).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mario_base.errors import KinematicsError
from mario_base.params import BaseParams


def kabsch_2d(P: ArrayLike, Q: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Best-fit rotation R (2, 2) and translation t (2,) with Q ≈ R P + t (eqs 4.12-4.13).

    P, Q are (M, 2) matching points, M ≥ 2. A = P̄ᵀ Q̄ (centred), A = V S Wᵀ,
    R = W diag(1, d) Vᵀ with d = sign(det(W Vᵀ)) so R is a proper rotation.
    """
    P = np.asarray(P, dtype=np.float64)
    Q = np.asarray(Q, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 2 or P.shape != Q.shape or P.shape[0] < 2:
        msg = f"P and Q must both be (M >= 2, 2), got {P.shape} and {Q.shape}"
        raise KinematicsError(msg)
    m = P.shape[0]
    p0 = np.add.reduce(P, axis=0) / m
    q0 = np.add.reduce(Q, axis=0) / m
    A = (P - p0).T @ (Q - q0)
    V, _, Wt = np.linalg.svd(A)
    W = Wt.T
    WVt = W @ V.T
    d = 1.0 if WVt[0, 0] * WVt[1, 1] - WVt[0, 1] * WVt[1, 0] >= 0 else -1.0  # sign(det(W Vᵀ))
    W[:, 1] *= d  # W diag(1, d)
    R = W @ V.T
    return R, q0 - R @ p0


@dataclass(frozen=True)
class WheelFit:
    """One joint-state step's Kabsch fit: the base's motion and how badly the wheels agree.

    ``motion`` is (dx m, dy m, dθ rad) in the old body frame. ``misfit_m`` (4, 2) is each
    contact point's Q_i − (R P_i + t): zero when the wheels' steering and travel fit one
    rigid motion (rolling without slip about one ICR), and their disagreement when a wheel
    slips, skids or reads a wrong angle (or an encoder's count falls between steps).
    """

    motion: NDArray[np.float64]
    misfit_m: NDArray[np.float64]

    @property
    def residual_m(self) -> float:
        """RMS over the four wheels of ‖misfit‖, m."""
        return _rms_norm(self.misfit_m)


def _rms_norm(misfit_m: NDArray[np.float64]) -> float:
    """RMS over the wheels of each (4, 2) row's length."""
    return float(np.sqrt(np.add.reduce(misfit_m * misfit_m, axis=None) / 4.0))


def _contact_points(params: BaseParams, psi: NDArray[np.float64],
                    distance: NDArray[np.float64]) -> NDArray[np.float64]:
    """Each wheel's contact point after travelling ``distance`` (4,) along heading ``psi``."""
    P = params.wheel_xy_m
    Q = np.empty((4, 2))
    Q[:, 0] = P[:, 0] + distance * np.cos(psi)
    Q[:, 1] = P[:, 1] + distance * np.sin(psi)
    return Q


def _step_points(params: BaseParams, arrays: list[NDArray[np.float64]]
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Each wheel's mean steering angle and travel over the step, both (4,)."""
    if any(a.shape != (4,) for a in arrays):
        msg = f"wheel_motion needs four (4,) arrays, got {[a.shape for a in arrays]}"
        raise KinematicsError(msg)
    s0, s1, a0, a1 = arrays
    return 0.5 * (s0 + s1), params.wheel_radius_m * (a1 - a0)


def wheel_motion(params: BaseParams, steer_before_rad: ArrayLike, steer_after_rad: ArrayLike,
                 wheel_angle_before_rad: ArrayLike,
                 wheel_angle_after_rad: ArrayLike) -> NDArray[np.float64]:
    """Body-frame motion (dx m, dy m, dθ rad) over one joint-state step, shape (3,).

    Inputs are the (4,) steering angles and unwrapped wheel angles at both ends of the step;
    each wheel's contact point moves along its mean steering angle (eq 4.12).
    """
    psi, distance = _step_points(params, [np.asarray(a, dtype=np.float64) for a in (
        steer_before_rad, steer_after_rad, wheel_angle_before_rad, wheel_angle_after_rad)])
    R, t = kabsch_2d(params.wheel_xy_m, _contact_points(params, psi, distance))
    return np.array([t[0], t[1], np.arctan2(R[1, 0], R[0, 0])])


def wheel_fit(params: BaseParams, steer_before_rad: ArrayLike, steer_after_rad: ArrayLike,
              wheel_angle_before_rad: ArrayLike, wheel_angle_after_rad: ArrayLike) -> WheelFit:
    """:func:`wheel_motion` and the wheels' misfit to it, for the slip-aware covariance.

    Eq 4.12 moves each wheel along its mean steering angle. That is the chord of the wheel's
    arc only when the base does not turn: over a step that turns by dθ the chord leans by
    dθ/2, and the straight-line points leave a radial misfit of θ̇·dt/2 of the step (0.8 %
    at 0.8 rad/s and 50 Hz) that is geometry, not slip. The misfit is therefore taken from a
    second fit with each wheel's travel turned by dθ/2; the motion stays eq 4.13's.
    """
    motion = wheel_motion(params, steer_before_rad, steer_after_rad, wheel_angle_before_rad,
                          wheel_angle_after_rad)
    psi, distance = _step_points(params, [np.asarray(a, dtype=np.float64) for a in (
        steer_before_rad, steer_after_rad, wheel_angle_before_rad, wheel_angle_after_rad)])
    P = params.wheel_xy_m
    Q_chord = _contact_points(params, psi + 0.5 * motion[2], distance)
    R_chord, t_chord = kabsch_2d(P, Q_chord)
    return WheelFit(motion, Q_chord - (P @ R_chord.T + t_chord))


def twist_from_wheels(params: BaseParams, steer_rad: ArrayLike,
                      wheel_rate_rad_s: ArrayLike) -> NDArray[np.float64]:
    """Least-squares body twist (v_x, v_y, θ̇) from wheel steering angles and rates (4,), (3,).

    The instantaneous counterpart of :func:`wheel_motion`: solves v_i = v_c + θ̇ k × W_i.
    """
    psi = np.asarray(steer_rad, dtype=np.float64)
    speed = params.wheel_radius_m * np.asarray(wheel_rate_rad_s, dtype=np.float64)
    W = params.wheel_xy_m
    A = np.zeros((8, 3))
    A[0::2, 0] = 1.0
    A[0::2, 2] = -W[:, 1]
    A[1::2, 1] = 1.0
    A[1::2, 2] = W[:, 0]
    b = np.empty(8)
    b[0::2] = speed * np.cos(psi)
    b[1::2] = speed * np.sin(psi)
    return np.linalg.lstsq(A, b, rcond=None)[0]


def wrap_angle(theta_rad: ArrayLike) -> NDArray[np.float64]:
    """Angle(s) wrapped to [−π, π)."""
    return (np.asarray(theta_rad, dtype=np.float64) + np.pi) % (2.0 * np.pi) - np.pi


def compose(pose: ArrayLike, motion: ArrayLike) -> NDArray[np.float64]:
    """Pose (x, y, θ) after a body-frame motion (dx, dy, dθ): SE(2) composition, (3,)."""
    x, y, th = np.asarray(pose, dtype=np.float64)
    dx, dy, dth = np.asarray(motion, dtype=np.float64)
    c, s = np.cos(th), np.sin(th)
    return np.array([x + c * dx - s * dy, y + s * dx + c * dy, float(wrap_angle(th + dth))])


@dataclass(frozen=True)
class OdomState:
    """Integrated wheel odometry: pose (3,) (x m, y m, θ rad) and its covariance (3, 3)."""

    pose: NDArray[np.float64]
    covariance: NDArray[np.float64]

    @classmethod
    def origin(cls) -> OdomState:
        """The start: at the odom origin with zero uncertainty."""
        return cls(np.zeros(3), np.zeros((3, 3)))


def motion_noise(params: BaseParams, motion: ArrayLike,
                 slip_var: tuple[float, float] = (0.0, 0.0)) -> NDArray[np.float64]:
    """(3, 3) body-frame noise of one step: variances grow with distance and turn.

    diag(k_xy·s, k_xy·s, k_θ·|dθ| + k_θs·s) with s = ‖(dx, dy)‖, like a diff-drive odometry
    whose errors accumulate as a random walk along the path, plus ``slip_var`` (m², rad²),
    the step's share of the slip bound (:class:`WheelOdometry`).
    """
    dx, dy, dth = np.asarray(motion, dtype=np.float64)
    s = float(np.hypot(dx, dy))
    var_xy = params.odom_var_xy_per_m * s + slip_var[0]
    var_th = (params.odom_var_yaw_per_rad * abs(float(dth)) + params.odom_var_yaw_per_m * s
              + slip_var[1])
    return np.diag([var_xy, var_xy, var_th])


def integrate(state: OdomState, motion: ArrayLike, params: BaseParams,
              slip_var: tuple[float, float] = (0.0, 0.0)) -> OdomState:
    """Add one body-frame motion to the pose and propagate the covariance (first order)."""
    m = np.asarray(motion, dtype=np.float64)
    th = state.pose[2]
    c, s = np.cos(th), np.sin(th)
    F = np.array([[1.0, 0.0, -s * m[0] - c * m[1]],
                  [0.0, 1.0, c * m[0] - s * m[1]],
                  [0.0, 0.0, 1.0]])
    G = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    cov = F @ state.covariance @ F.T + G @ motion_noise(params, m, slip_var) @ G.T
    return OdomState(compose(state.pose, m), 0.5 * (cov + cov.T))


class SlipWindow:
    """The wheels' disagreement over a trailing window: slip fraction ρ (dimensionless).

    ρ = RMS_i ‖Σ misfit_i‖ / Σ s over the steps of the last ``window_s`` seconds, the Kabsch
    misfit of each wheel (:class:`WheelFit`) summed in the body frame and divided by the
    distance driven. Summing before the norm lets an encoder's count that falls between
    two steps cancel (its misfit telescopes to one count), while a wheel that keeps
    slipping, skidding or reading a wrong steering angle adds up.
    """

    def __init__(self, window_s: float) -> None:
        self.window_s = window_s
        self._steps: deque[tuple[float, NDArray[np.float64], float]] = deque()
        self._misfit = np.zeros((4, 2))
        self._distance_m = 0.0

    def add(self, stamp_s: float, fit: WheelFit) -> float:
        """Add one step's fit (ending at ``stamp_s``); the window's slip fraction ρ."""
        step_m = float(np.hypot(fit.motion[0], fit.motion[1]))
        self._steps.append((stamp_s, fit.misfit_m, step_m))
        self._misfit = self._misfit + fit.misfit_m
        self._distance_m += step_m
        while self._steps and self._steps[0][0] <= stamp_s - self.window_s:
            _, old_misfit, old_m = self._steps.popleft()
            self._misfit = self._misfit - old_misfit
            self._distance_m -= old_m
        if self._distance_m <= 1e-6:  # standing still (or a spot turn's centre): no evidence
            return 0.0
        return _rms_norm(self._misfit) / self._distance_m


#: The slip bound on the heading stops here (rad): half a turn, past which a heading bound
#: says nothing more (docs/base.md, *A covariance that follows slip*).
_MAX_SLIP_BOUND_RAD = math.pi


class WheelOdometry:
    """Kabsch odometry over a stream of joint readings, with a covariance that follows slip.

    Each step's motion is eq 4.13's; its noise is :func:`motion_noise`'s random walk plus,
    with ``odom_var_slip_gain`` g > 0, a slip bound: the windowed slip fraction ρ
    (:class:`SlipWindow`) is taken as an unknown bias of the wheels' travel, so the bound on
    the position error grows by g·ρ·s per step and on the heading by g·ρ·s / r (r the
    wheels' RMS lever arm about the centre), and each step adds the variance (σ + Δσ)² − σ²
    of that growth: a bias integrates linearly, not as √s. The twist's variance gains
    (g·ρ·v)². The misfit sees only the part of the wheels' error that differs from wheel to
    wheel (speed-controlled wheels agree with each other while the tyres slide): a
    thirtieth of it on the ideal twin, a hundredth in the field (docs/base.md). g scales it.
    g = 0 is the constant model, computed without the misfit. The heading's bound stops at
    π (:data:`_MAX_SLIP_BOUND_RAD`): without a limit it reached 40 rad by the end of the
    field 165 m loop at g = 30.
    """

    def __init__(self, params: BaseParams) -> None:
        self.params = params
        self.state = OdomState.origin()
        #: The latest window's slip fraction ρ and the bounds it has built (m, rad).
        self.slip_fraction = 0.0
        self.slip_bound_m = 0.0
        self.slip_bound_rad = 0.0
        self._window = SlipWindow(params.odom_slip_window_s)
        self._last: tuple[float, NDArray[np.float64], NDArray[np.float64]] | None = None
        xy = params.wheel_xy_m
        self._lever_m = float(np.sqrt(np.mean(np.sum((xy - xy.mean(axis=0)) ** 2, axis=1))))
        self._twist_var = np.array([params.odom_twist_var_linear, params.odom_twist_var_linear,
                                    params.odom_twist_var_angular])
        self._constant_twist_cov = np.diag(self._twist_var)
        self._constant_twist_cov.setflags(write=False)

    def update(self, stamp_s: float, steer_rad: ArrayLike,
               wheel_angle_rad: ArrayLike) -> NDArray[np.float64] | None:
        """Take one joint reading; the body twist (v_x, v_y, θ̇) over the step, or None.

        The first reading gives a zero twist (the start); a repeated or older stamp (a replay
        restart) gives None: re-anchored there, no motion.
        """
        steer = np.asarray(steer_rad, dtype=np.float64)
        wheels = np.asarray(wheel_angle_rad, dtype=np.float64)
        last, self._last = self._last, (stamp_s, steer, wheels)
        if last is None:
            return np.zeros(3)
        dt = stamp_s - last[0]
        if dt <= 0.0:
            return None
        g = self.params.odom_var_slip_gain
        if g == 0.0:  # the constant model: no second fit, no window
            motion = wheel_motion(self.params, last[1], steer, last[2], wheels)
            self.state = integrate(self.state, motion, self.params)
            return motion / dt
        fit = wheel_fit(self.params, last[1], steer, last[2], wheels)
        self.slip_fraction = self._window.add(stamp_s, fit)
        step_m = float(np.hypot(fit.motion[0], fit.motion[1]))
        grow_m = g * self.slip_fraction * step_m
        # the heading's bound stops at half a turn: beyond it a heading says nothing more
        grow_rad = min(grow_m / self._lever_m, max(_MAX_SLIP_BOUND_RAD - self.slip_bound_rad, 0.0))
        slip_var = (grow_m * (2.0 * self.slip_bound_m + grow_m),
                    grow_rad * (2.0 * self.slip_bound_rad + grow_rad))
        self.slip_bound_m += grow_m
        self.slip_bound_rad += grow_rad
        self.state = integrate(self.state, fit.motion, self.params, slip_var)
        return fit.motion / dt

    def twist_covariance(self, twist: ArrayLike) -> NDArray[np.float64]:
        """(3, 3) covariance of a twist from :meth:`update`: the constant plus (g·ρ·v)²."""
        if self.slip_fraction == 0.0:  # gain 0, or no evidence yet: the constant (shared)
            return self._constant_twist_cov
        v = float(np.hypot(*np.asarray(twist, dtype=np.float64)[:2]))
        extra = (self.params.odom_var_slip_gain * self.slip_fraction * v) ** 2
        return np.diag(self._twist_var + np.array([extra, extra, extra / self._lever_m ** 2]))
