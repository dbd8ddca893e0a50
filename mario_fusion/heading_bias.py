"""A heading filter with bias states: the AHRS's wandering yaw error and each yaw rate's bias.

robot_localization's 15-member state has no place for a sensor's correlated error, and
docs/fusion.md (*Never worse than the best source*) measured what that costs: a white-noise
filter can only choose between the AHRS heading (absolute, but wandering by ~1° over
minutes) and the integrated wheel heading (exact at the start, but drifting with the
imperfect robot's yaw-rate bias). Neither choice is right in both the ideal and the field
twin. This module is the missing piece, a small linear Kalman filter over

    x = [ψ, ω, b_a, c, b_1 … b_n]

ψ the heading in the odom frame (rad), ω the yaw rate (rad/s, a random walk driven by the
robot's yaw acceleration), b_a the AHRS's yaw error (first-order Gauss-Markov: the error
model of thesis eqs 4.1–4.2 applied to the heading, stationary σ and time constant τ from
the sensor's specification), c the AHRS's error at its relative zero (a constant: the
filter's odom frame starts at the first AHRS reading, so the relative yaw is ψ + b_a − c),
and b_i the bias of the i-th yaw-rate source (wheel odometry, gyro), each a random walk.

Measurements: the AHRS yaw relative to its first sample, z = ψ + b_a − c + n; each rate
source, z_i = ω + b_i + n_i, with the configured noise or the message's stated variance,
whichever is larger. The filter runs in arrival order beside the EKF
(:class:`mario_fusion.fusion.FusionCore` calls it) and the EKF fuses its heading in place of
the raw AHRS yaw, with its variance. Pure numpy; no ROS import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mario_fusion.geometry import wrap_angles

_PSI, _OMEGA, _BIAS_A, _ZERO = 0, 1, 2, 3
_FIRST_RATE = 4
#: The heading's variance floor when handed to the EKF (rad²).
_MIN_HEADING_VARIANCE = 1e-8


@dataclass(frozen=True)
class RateSource:
    """One yaw-rate input: ``sensor`` (``"odom0"``: its twist's z rate; ``"imu0"``: the gyro's z).

    ``noise_radps``: white noise per sample (rad/s); ``bias_walk``: the bias's random-walk
    intensity ((rad/s)²/s); ``bias_sigma_radps``: the bias's initial standard deviation.
    """

    sensor: str
    noise_radps: float
    bias_walk: float
    bias_sigma_radps: float


@dataclass(frozen=True)
class HeadingBiasConfig:
    """The heading filter's parameters (``heading_bias.*`` in a fusion file; docs/fusion.md).

    ``heading_source`` names the IMU whose yaw (fused relative) gets the bias state;
    ``bias_sigma_rad`` / ``bias_tau_s``: the AHRS yaw error's stationary σ and time
    constant; ``noise_rad``: its white noise per sample; ``yaw_acceleration_noise``: the
    intensity of the yaw rate's random walk ((rad/s²)²·s).
    """

    heading_source: str
    rate_sources: tuple[RateSource, ...]
    bias_sigma_rad: float = 0.015
    bias_tau_s: float = 120.0
    noise_rad: float = 0.006
    yaw_acceleration_noise: float = 1.0

    @property
    def sensors(self) -> tuple[str, ...]:
        """Every source the filter listens to."""
        return (self.heading_source, *(r.sensor for r in self.rate_sources))


class HeadingBiasFilter:
    """The linear Kalman filter of the module docstring, fed in arrival order."""

    def __init__(self, config: HeadingBiasConfig) -> None:
        self.config = config
        self._rate_index = {r.sensor: _FIRST_RATE + i for i, r in enumerate(config.rate_sources)}
        self._rate_source = {r.sensor: r for r in config.rate_sources}
        self.size = _FIRST_RATE + len(config.rate_sources)
        self.reset()

    def reset(self) -> None:
        """Forget everything; the next heading sample is the relative zero again."""
        cfg = self.config
        self.state = np.zeros(self.size)
        P = np.zeros((self.size, self.size))
        # P[ψ, ψ] = 0: the odom frame's heading is 0 at the start, by definition.
        P[_OMEGA, _OMEGA] = 1.0
        s2 = cfg.bias_sigma_rad ** 2
        P[_BIAS_A, _BIAS_A] = s2
        P[_BIAS_A, _ZERO] = P[_ZERO, _BIAS_A] = s2
        P[_ZERO, _ZERO] = s2 + cfg.noise_rad ** 2
        for r in cfg.rate_sources:
            i = self._rate_index[r.sensor]
            P[i, i] = r.bias_sigma_radps ** 2
        self.covariance = P
        self.time_s = math.nan
        self.started = False

    @property
    def heading_rad(self) -> float:
        """ψ, the heading in the odom frame (rad)."""
        return float(self.state[_PSI])

    @property
    def heading_variance(self) -> float:
        """Var(ψ) (rad²), floored for the EKF."""
        return max(float(self.covariance[_PSI, _PSI]), _MIN_HEADING_VARIANCE)

    def rate_bias(self, sensor: str) -> float:
        """The estimated bias of a rate source (rad/s)."""
        return float(self.state[self._rate_index[sensor]])

    def _predict(self, time_s: float) -> None:
        dt = time_s - self.time_s
        if dt <= 0.0:
            return  # out of arrival order by a sample: fused at the filter's time
        cfg = self.config
        F = np.eye(self.size)
        F[_PSI, _OMEGA] = dt
        phi = math.exp(-dt / cfg.bias_tau_s)
        F[_BIAS_A, _BIAS_A] = phi
        Q = np.zeros((self.size, self.size))
        q = cfg.yaw_acceleration_noise
        Q[_PSI, _PSI] = q * dt ** 3 / 3.0
        Q[_PSI, _OMEGA] = Q[_OMEGA, _PSI] = q * dt ** 2 / 2.0
        Q[_OMEGA, _OMEGA] = q * dt
        Q[_BIAS_A, _BIAS_A] = cfg.bias_sigma_rad ** 2 * (1.0 - phi * phi)
        for r in cfg.rate_sources:
            i = self._rate_index[r.sensor]
            Q[i, i] = r.bias_walk * dt
        self.state = F @ self.state
        self.covariance = F @ self.covariance @ F.T + Q
        self.time_s = time_s

    def _correct(self, H: NDArray[np.float64], z: float, r: float, angle: bool) -> None:
        P = self.covariance
        innovation = z - float(H @ self.state)
        if angle:
            innovation = float(wrap_angles(np.array([innovation]))[0])
        PHt = P @ H
        s = float(H @ PHt) + r
        K = PHt / s
        self.state = self.state + K * innovation
        IKH = np.eye(self.size) - np.outer(K, H)
        self.covariance = IKH @ P @ IKH.T + r * np.outer(K, K)

    def add_rate(self, sensor: str, stamp_s: float, rate_radps: float,
                 stated_variance: float = 0.0) -> None:
        """A yaw-rate sample of a configured rate source (ignored before the heading zero).

        Its variance is the source's ``rate_noise``², or ``stated_variance`` (the message's
        own, (rad/s)²) where that is larger: a VO frame that failed says so in its twist
        covariance, and is then barely used.
        """
        if not (self.started and math.isfinite(rate_radps) and math.isfinite(stated_variance)):
            return
        self._predict(stamp_s)
        H = np.zeros(self.size)
        H[_OMEGA] = 1.0
        H[self._rate_index[sensor]] = 1.0
        noise = self._rate_source[sensor].noise_radps
        self._correct(H, rate_radps, max(noise * noise, stated_variance), angle=False)

    def add_heading(self, stamp_s: float, relative_yaw_rad: float) -> tuple[float, float]:
        """An AHRS yaw relative to its first sample; the filtered (ψ, Var ψ) after it.

        The first sample starts the filter: it is the relative zero and carries no
        information about ψ.
        """
        if not self.started:
            self.started = True
            self.time_s = stamp_s
            return self.heading_rad, self.heading_variance
        self._predict(stamp_s)
        if math.isfinite(relative_yaw_rad):
            H = np.zeros(self.size)
            H[_PSI] = H[_BIAS_A] = 1.0
            H[_ZERO] = -1.0
            self._correct(H, relative_yaw_rad, self.config.noise_rad ** 2, angle=True)
        self.state[_PSI] = float(wrap_angles(np.array([self.state[_PSI]]))[0])
        return self.heading_rad, self.heading_variance


__all__ = ["HeadingBiasConfig", "HeadingBiasFilter", "RateSource"]
