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
b_i the bias of the i-th yaw-rate source (wheel odometry, gyro), each a random walk,
and ψ_i', the heading at that source's previous sample.

Measurements: the AHRS yaw relative to its first sample, z = ψ + b_a − c + n; each rate
source's sample (the rate of ψ, which the caller works out from the source's body angular
velocity at the base's tilt: :func:`mario_fusion.geometry.yaw_rate_row`), taken as the mean
rate since that source's previous sample, so that
z_i·Δt_i = ψ − ψ_i' + b_i·Δt_i + e_i, where ψ_i' is the heading at the previous sample (a
clone of ψ kept in the state: stochastic cloning, Roumeliotis & Burdick 2002) and
Var e_i = (n_i·Δt_i)² + k_i²·|z_i·Δt_i|: white rate noise n_i (the configured one or the
message's stated variance, whichever is larger) and, where ``rate_turn_noise`` k_i is
given, a heading error that grows with how far the source says the robot turned (wheels
slip in turns, not on straights). A rate fused as a sample of ω instead lets ψ wander
between samples by the yaw acceleration's process noise (q·Δt³/3 per step, 1.3e-4 rad²/s
at q = 1 and 50 Hz), far more than good wheels' heading drifts, and the AHRS then steers ψ
whatever the wheels say. The filter runs beside the EKF
(:class:`mario_fusion.fusion.FusionCore` feeds it in stamp order, re-filtering a late
sample from its snapshots: :meth:`HeadingBiasFilter.snapshot`), and the EKF fuses its
heading in place of the raw AHRS yaw, with its variance. Pure numpy; no ROS import.

Two hypotheses about one rate source (``exact_rate_source``, a MARIO extension): a bias
prior that suits the field robot's wheels (2–4 mrad/s) lets the filter follow the AHRS's
wander on the ideal robot, whose wheels have none, and a prior that suits the ideal wheels
cannot learn the field robot's bias. :class:`HeadingModelBank` runs both filters on the
same data, the general one and one in which that source has no bias, and weights them by
how well each predicted the AHRS yaw (a multiple-model adaptive estimator: Magill 1965;
Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to Tracking and Navigation*,
§11.6.4). Only the AHRS innovations count towards the weights: the wheels' rate noise is
not white (their heading does not random-walk as the per-sample rate scatter would say),
so a rate sample's likelihood would judge the noise model, not the bias.

Track states (``track_source`` / ``fix_source``, a MARIO extension): p = (x, y), moved by the
track source's body velocity turned by ψ, and corrected by absolute x, y fixes (GPS). The
fixes at the end of a run then correct ψ and b_a through the track's correlation with them:
a heading error ε held over a length L puts the track ε·L to the side of the fixes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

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
    #: Whether a message's stated variance may raise ``noise_radps`` (False in the no-bias
    #: hypothesis of :class:`HeadingModelBank`).
    trust_stated: bool = True
    #: k: a heading error of variance k²·|turn| per sample (rad^½; 0: none).
    turn_noise: float = 0.0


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
    #: The rate source of the second hypothesis (no bias), or None: one filter only.
    exact_rate_source: str | None = None
    #: That source's white noise per sample in the no-bias hypothesis (rad/s); its
    #: messages' stated variance is not used there (the hypothesis is that it is exact).
    exact_rate_noise_radps: float = 0.002
    #: The floor of each hypothesis's probability, so that the bank can change its mind.
    min_probability: float = 1e-30
    #: A rate source whose twist also carries a planar track (its body velocity, turned by
    #: ψ), and the absolute x, y source (GPS) that corrects it; None: no track states.
    #: Both or neither (docs/fusion.md, *The GPS track in the heading filter*).
    track_source: str | None = None
    fix_source: str | None = None
    #: The track's random walk per metre travelled (m²/m): its drift other than the heading's.
    track_noise_m2_per_m: float = 0.002
    #: A fix whose innovation is more standard deviations away than this is not used.
    fix_rejection_threshold: float = 4.0

    def without_bias(self) -> HeadingBiasConfig:
        """This config under the hypothesis that ``exact_rate_source`` has no bias."""
        rates = tuple(
            replace(r, noise_radps=self.exact_rate_noise_radps, bias_walk=0.0,
                    bias_sigma_radps=0.0, trust_stated=False)
            if r.sensor == self.exact_rate_source else r for r in self.rate_sources)
        return replace(self, rate_sources=rates, exact_rate_source=None)

    @property
    def sensors(self) -> tuple[str, ...]:
        """Every source the filter listens to."""
        fix = () if self.fix_source is None else (self.fix_source,)
        return (self.heading_source, *(r.sensor for r in self.rate_sources), *fix)


@dataclass(frozen=True)
class _Snapshot:
    """A :class:`HeadingBiasFilter`'s state, covariance and bookkeeping at one moment."""

    state: NDArray[np.float64]
    covariance: NDArray[np.float64]
    time_s: float
    started: bool
    fixes_used: int
    fixes_rejected: int
    clone_time_s: dict[str, float]


class HeadingBiasFilter:
    """The linear Kalman filter of the module docstring, fed one input at a time."""

    def __init__(self, config: HeadingBiasConfig) -> None:
        self.config = config
        self._rate_index = {r.sensor: _FIRST_RATE + i for i, r in enumerate(config.rate_sources)}
        n = len(config.rate_sources)
        self._clone_index = {r.sensor: _FIRST_RATE + n + i
                             for i, r in enumerate(config.rate_sources)}
        self._rate_source = {r.sensor: r for r in config.rate_sources}
        self.size = _FIRST_RATE + 2 * n
        #: The track's x, y (m, odom frame) after the clones; None without track states.
        self._track: int | None = None
        if config.track_source is not None:
            self._track = self.size
            self.size += 2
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
        #: Fixes used and refused by the gate (track states only).
        self.fixes_used = 0
        self.fixes_rejected = 0
        #: Each rate source's previous sample time (s); NaN: no clone yet.
        self._clone_time = {r.sensor: math.nan for r in cfg.rate_sources}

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

    @property
    def track_m(self) -> NDArray[np.float64] | None:
        """The track's (x, y) in the odom frame (m); None without track states."""
        return None if self._track is None else self.state[self._track:self._track + 2].copy()

    def summary(self) -> dict[str, float | int | bool]:
        """What an operator reads in /diagnostics: the heading and its σ, the AHRS's
        current yaw error b_a, each rate source's bias, and the fixes used and refused."""
        out = _summary_head(self, float(self.state[_BIAS_A]))
        for sensor in self._rate_index:
            out[f"rate_bias_radps.{sensor}"] = self.rate_bias(sensor)
        if self._track is not None:
            out["fixes_used"] = self.fixes_used
            out["fixes_rejected"] = self.fixes_rejected
        return out

    def snapshot(self) -> _Snapshot:
        """Everything :meth:`restore` needs to put the filter back as it is now."""
        return _Snapshot(self.state.copy(), self.covariance.copy(), self.time_s, self.started,
                         self.fixes_used, self.fixes_rejected, dict(self._clone_time))

    def restore(self, snap: _Snapshot) -> None:
        """Back to a :meth:`snapshot` (to re-filter a late sample in stamp order)."""
        self.state, self.covariance = snap.state.copy(), snap.covariance.copy()
        self.time_s, self.started = snap.time_s, snap.started
        self.fixes_used, self.fixes_rejected = snap.fixes_used, snap.fixes_rejected
        self._clone_time = dict(snap.clone_time_s)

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

    def _correct(self, H: NDArray[np.float64], z: float, r: float,
                 angle: bool) -> tuple[float, float]:
        """The Kalman update; returns the innovation and its variance."""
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
        return innovation, s

    def _correct_xy(self, H: NDArray[np.float64], z: NDArray[np.float64],
                    R: NDArray[np.float64]) -> bool:
        """The Kalman update of a 2-D measurement unless its Mahalanobis distance is over
        the gate; returns whether it was applied."""
        P = self.covariance
        innovation = z - H @ self.state
        PHt = P @ H.T
        S = H @ PHt + R
        distance = math.sqrt(max(float(innovation @ np.linalg.solve(S, innovation)), 0.0))
        if distance > self.config.fix_rejection_threshold:
            return False
        K = np.linalg.solve(S, PHt.T).T
        self.state = self.state + K @ innovation
        IKH = np.eye(self.size) - K @ H
        self.covariance = IKH @ P @ IKH.T + K @ R @ K.T
        return True

    def add_fix(self, stamp_s: float, xy_m: NDArray[np.float64],
                covariance_m2: NDArray[np.float64]) -> bool:
        """An absolute x, y (m, odom frame) with its (2, 2) covariance: it corrects the
        track, and through the track's correlation with ψ, the heading and the AHRS error.
        Returns whether the gate let it in (False too without track states or before the
        heading zero)."""
        xy = np.asarray(xy_m, dtype=np.float64)
        R = np.asarray(covariance_m2, dtype=np.float64)
        if (self._track is None or not self.started or xy.shape != (2,) or R.shape != (2, 2)
                or not (np.isfinite(xy).all() and np.isfinite(R).all())):
            return False
        self._predict(stamp_s)
        H = np.zeros((2, self.size))
        H[0, self._track] = H[1, self._track + 1] = 1.0
        if not self._correct_xy(H, xy, R):
            self.fixes_rejected += 1
            return False
        self.fixes_used += 1
        return True

    def _move(self, clone: int, displacement_m: NDArray[np.float64]) -> None:
        """The track moves by a body-frame displacement, turned by the mean of ψ and the
        heading at the source's previous sample (the clone): x += R(ψ̄) d."""
        assert self._track is not None
        i = self._track
        d = np.asarray(displacement_m, dtype=np.float64)
        # the mean heading, across ±π too (ψ is wrapped at each AHRS sample, its clone not)
        psi = self.state[clone] + 0.5 * float(wrap_angles(
            np.array([self.state[_PSI] - self.state[clone]]))[0])
        c, s = math.cos(psi), math.sin(psi)
        self.state[i:i + 2] += (c * d[0] - s * d[1], s * d[0] + c * d[1])
        dR = 0.5 * np.array([-s * d[0] - c * d[1], c * d[0] - s * d[1]])  # ∂/∂ψ and ∂/∂ψ'
        F = np.eye(self.size)
        F[i:i + 2, _PSI] = dR
        F[i:i + 2, clone] = dR
        Q = np.zeros((self.size, self.size))
        Q[i, i] = Q[i + 1, i + 1] = self.config.track_noise_m2_per_m * float(np.hypot(*d))
        self.covariance = F @ self.covariance @ F.T + Q

    def add_rate(self, sensor: str, stamp_s: float, rate_radps: float,
                 stated_variance: float = 0.0,
                 velocity_mps: NDArray[np.float64] | None = None) -> None:
        """A yaw-rate sample of a configured rate source (ignored before the heading zero),
        fused as the heading increment since the source's previous sample.

        Its variance is the source's ``rate_noise``², or ``stated_variance`` (the message's
        own, (rad/s)²) where that is larger: a VO frame that failed says so in its twist
        covariance, and is then barely used. ``turn_noise`` adds k²·|turn|.
        ``velocity_mps``: the track source's body-frame x, y velocity (the mean since its
        previous sample), which moves the track.
        """
        if not (self.started and math.isfinite(rate_radps) and math.isfinite(stated_variance)):
            return
        self._predict(stamp_s)
        # A sample stamped before the filter's time (late) is the source's mean rate up to
        # now: its increment spans the filter's time since the source's previous sample, the
        # span its clone covers. Taken over its own stamps it was compared with the
        # heading's change over another span, and in a turn the biases took the difference
        # (docs/fusion.md, *A late VO sample in a turn*). FusionCore never hands over a late
        # sample (it re-filters in stamp order, *Late samples in stamp order*); this is
        # for callers that feed the filter directly, and right only for a tick of lag.
        stamp_s = max(stamp_s, self.time_s)
        clone = self._clone_index[sensor]
        dt = stamp_s - self._clone_time[sensor]
        if dt > 0.0:  # the first sample (NaN) and a repeated stamp only start the clone
            H = np.zeros(self.size)
            H[_PSI] = 1.0
            H[clone] = -1.0
            H[self._rate_index[sensor]] = dt
            source = self._rate_source[sensor]
            variance = source.noise_radps ** 2
            if source.trust_stated:
                variance = max(variance, stated_variance)
            turn = abs(rate_radps * dt)
            self._correct(H, rate_radps * dt,
                          variance * dt * dt + source.turn_noise ** 2 * turn, angle=True)
            if (velocity_mps is not None and self._track is not None
                    and sensor == self.config.track_source
                    and np.isfinite(velocity_mps).all()):
                self._move(clone, np.asarray(velocity_mps, dtype=np.float64)[:2] * dt)
        self._clone(clone)
        self._clone_time[sensor] = stamp_s

    def _clone(self, index: int) -> None:
        """ψ' := ψ, with ψ's covariance row and column."""
        self.state[index] = self.state[_PSI]
        P = self.covariance
        P[index, :] = P[_PSI, :]
        P[:, index] = P[:, _PSI]
        P[index, index] = P[_PSI, _PSI]

    def add_heading(self, stamp_s: float, relative_yaw_rad: float) -> tuple[float, float]:
        """An AHRS yaw relative to its first sample; the filtered (ψ, Var ψ) after it.

        The first sample starts the filter: it is the relative zero and carries no
        information about ψ.
        """
        self.update_heading(stamp_s, relative_yaw_rad)
        return self.heading_rad, self.heading_variance

    def update_heading(self, stamp_s: float, relative_yaw_rad: float) -> float:
        """:meth:`add_heading`'s update; returns the log-likelihood of the sample given
        everything before it (0 for the relative zero and for a non-finite sample)."""
        if not self.started:
            self.started = True
            self.time_s = stamp_s
            # Every rate source's increments count from here: ψ is exactly 0 now, and the
            # yaw rate's wide prior must not reach ψ before a rate sample has bounded it.
            for sensor, index in self._clone_index.items():
                self._clone(index)
                self._clone_time[sensor] = stamp_s
            return 0.0
        self._predict(stamp_s)
        log_likelihood = 0.0
        if math.isfinite(relative_yaw_rad):
            H = np.zeros(self.size)
            H[_PSI] = H[_BIAS_A] = 1.0
            H[_ZERO] = -1.0
            nu, s = self._correct(H, relative_yaw_rad, self.config.noise_rad ** 2, angle=True)
            log_likelihood = -0.5 * (nu * nu / s + math.log(2.0 * math.pi * s))
        self.state[_PSI] = float(wrap_angles(np.array([self.state[_PSI]]))[0])
        return log_likelihood


class HeadingModelBank:
    """Two :class:`HeadingBiasFilter` s, the general one and the one in which
    ``exact_rate_source`` has no bias, weighted by their AHRS innovations (module docstring).

    The same interface as one filter: the heading handed to the EKF is the probability-
    weighted mean, its variance the weighted variances plus the spread between the two.
    """

    def __init__(self, config: HeadingBiasConfig) -> None:
        if config.exact_rate_source is None:
            msg = "HeadingModelBank needs heading_bias.exact_rate_source"
            raise ValueError(msg)
        self.config = config
        self.filters = (HeadingBiasFilter(replace(config, exact_rate_source=None)),
                        HeadingBiasFilter(config.without_bias()))
        self.reset()

    def reset(self) -> None:
        """Forget everything; both hypotheses equally likely again."""
        for f in self.filters:
            f.reset()
        self.probabilities = np.full(len(self.filters), 1.0 / len(self.filters))

    @property
    def started(self) -> bool:
        return self.filters[0].started

    def snapshot(self) -> tuple[tuple[_Snapshot, ...], NDArray[np.float64]]:
        """Both filters' snapshots and the probabilities."""
        return tuple(f.snapshot() for f in self.filters), self.probabilities.copy()

    def restore(self, snap: tuple[tuple[_Snapshot, ...], NDArray[np.float64]]) -> None:
        """Back to a :meth:`snapshot`."""
        for f, s in zip(self.filters, snap[0], strict=True):
            f.restore(s)
        self.probabilities = snap[1].copy()

    @property
    def heading_rad(self) -> float:
        """The weighted heading (rad), wrapped."""
        psi0 = self.filters[0].heading_rad
        offsets = wrap_angles(np.array([f.heading_rad - psi0 for f in self.filters]))
        return float(wrap_angles(np.array([psi0 + self.probabilities @ offsets]))[0])

    @property
    def heading_variance(self) -> float:
        """Σ wᵢ (Pᵢ + (ψᵢ − ψ̄)²) (rad²), floored for the EKF."""
        mean = self.heading_rad
        spread = wrap_angles(np.array([f.heading_rad - mean for f in self.filters]))
        var = np.array([f.heading_variance for f in self.filters]) + spread ** 2
        return max(float(self.probabilities @ var), _MIN_HEADING_VARIANCE)

    def rate_bias(self, sensor: str) -> float:
        """The weighted estimate of a rate source's bias (rad/s)."""
        return float(self.probabilities @ [f.rate_bias(sensor) for f in self.filters])

    def summary(self) -> dict[str, float | int | bool]:
        """The weighted figures of :meth:`HeadingBiasFilter.summary`, the general filter's
        fix counts, and each hypothesis's probability."""
        general = self.filters[0].summary()
        out = _summary_head(self, float(self.probabilities
                                        @ [f.state[_BIAS_A] for f in self.filters]))
        for key in general:
            if key.startswith("rate_bias_radps."):
                out[key] = self.rate_bias(key.removeprefix("rate_bias_radps."))
            elif key.startswith("fixes_"):
                out[key] = general[key]
        out["probability.general"] = float(self.probabilities[0])
        out[f"probability.{self.config.exact_rate_source}_exact"] = float(self.probabilities[1])
        return out

    def add_rate(self, sensor: str, stamp_s: float, rate_radps: float,
                 stated_variance: float = 0.0,
                 velocity_mps: NDArray[np.float64] | None = None) -> None:
        """A yaw-rate sample, to both hypotheses."""
        for f in self.filters:
            f.add_rate(sensor, stamp_s, rate_radps, stated_variance, velocity_mps)

    def add_fix(self, stamp_s: float, xy_m: NDArray[np.float64],
                covariance_m2: NDArray[np.float64]) -> bool:
        """An absolute x, y, to both hypotheses; whether the general one used it."""
        used = [f.add_fix(stamp_s, xy_m, covariance_m2) for f in self.filters]  # both
        return used[0]

    def add_heading(self, stamp_s: float, relative_yaw_rad: float) -> tuple[float, float]:
        """An AHRS sample to both; the weights follow its likelihood under each."""
        logs = np.array([f.update_heading(stamp_s, relative_yaw_rad) for f in self.filters])
        w = self.probabilities * np.exp(logs - logs.max())
        w /= w.sum()
        w = np.maximum(w, self.config.min_probability)
        self.probabilities = w / w.sum()
        return self.heading_rad, self.heading_variance


def _summary_head(h: HeadingBiasFilter | HeadingModelBank,
                  ahrs_error_rad: float) -> dict[str, float | int | bool]:
    """The figures every summary starts with."""
    return {"started": h.started, "heading_rad": h.heading_rad,
            "heading_sigma_rad": math.sqrt(h.heading_variance), "ahrs_error_rad": ahrs_error_rad}


def heading_filter(config: HeadingBiasConfig) -> HeadingBiasFilter | HeadingModelBank:
    """The heading filter ``config`` asks for: a bank when it names an exact rate source."""
    if config.exact_rate_source is None:
        return HeadingBiasFilter(config)
    return HeadingModelBank(config)


__all__ = ["HeadingBiasConfig", "HeadingBiasFilter", "HeadingModelBank", "RateSource",
           "heading_filter"]
