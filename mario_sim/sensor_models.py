"""Sensor models of the twin (thesis 4.2.3), pure numpy; randomness is passed in.

IMU: Y = Ŷ + B + N_Y with bias dynamics Ḃ = −B/τ + N_B (eqs 4.1–4.2), discretised
exactly as a first-order Gauss-Markov process with stationary standard deviation
σ_B. Orientation comes from an AHRS (magnetometer + gravity), modelled as the true
attitude perturbed by a slowly wandering error and white noise. GPS: RTK-like
noise about a geodetic datum. Encoders: quantised positions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mario_sim.errors import SimConfigError

EARTH_RADIUS_M = 6_378_137.0


@dataclass(frozen=True)
class GaussMarkov:
    """One axis set of Ḃ = −B/τ + N_B with stationary std ``sigma`` and time constant ``tau_s``."""

    sigma: float
    tau_s: float

    def __post_init__(self) -> None:
        if self.sigma < 0 or self.tau_s <= 0:
            msg = f"bias needs sigma >= 0 and tau_s > 0, got sigma={self.sigma}, tau_s={self.tau_s}"
            raise SimConfigError(msg)

    def step(self, bias: NDArray[np.float64], dt_s: float,
             rng: np.random.Generator) -> NDArray[np.float64]:
        """Advance the bias by ``dt_s`` (exact discretisation of eq 4.2)."""
        phi = math.exp(-dt_s / self.tau_s)
        return phi * bias + rng.normal(0.0, self.sigma * math.sqrt(1 - phi * phi), bias.shape)

    def initial(self, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """A bias drawn from the stationary distribution."""
        return rng.normal(0.0, self.sigma, n)


@dataclass(frozen=True)
class ImuNoise:
    """Noise figures of the 9-DOF Razor IMU (ITG-3200 gyro, ADXL345 accelerometer, AHRS).

    White-noise standard deviations are per sample at the output rate.
    """

    gyro_noise_rad_s: float = 0.004
    gyro_bias_rad_s: float = 0.002
    gyro_bias_tau_s: float = 300.0
    accel_noise_m_s2: float = 0.04
    accel_bias_m_s2: float = 0.02
    accel_bias_tau_s: float = 300.0
    attitude_noise_rad: float = 0.004     # roll / pitch white noise
    yaw_noise_rad: float = 0.006
    yaw_error_rad: float = 0.015          # slowly wandering heading error (magnetic disturbance)
    yaw_error_tau_s: float = 120.0

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value >= 0):
                msg = f"IMU noise {name} must be finite and >= 0, got {value}"
                raise SimConfigError(msg)


def quat_multiply(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Hamilton product of quaternions (w, x, y, z)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def quat_from_rotvec(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Quaternion (w, x, y, z) of the rotation vector ``v`` (rad)."""
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.array([1.0, *(0.5 * v)]) / np.sqrt(1 + 0.25 * angle * angle)
    axis = v / angle
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) * axis)])


class ImuModel:
    """Stateful IMU measurement model: call :meth:`measure` once per output sample."""

    def __init__(self, noise: ImuNoise, rng: np.random.Generator) -> None:
        self.noise = noise
        self._rng = rng
        self._gyro_bias = GaussMarkov(noise.gyro_bias_rad_s, noise.gyro_bias_tau_s)
        self._accel_bias = GaussMarkov(noise.accel_bias_m_s2, noise.accel_bias_tau_s)
        self._yaw_error = GaussMarkov(noise.yaw_error_rad, noise.yaw_error_tau_s)
        self.gyro_bias = self._gyro_bias.initial(3, rng)
        self.accel_bias = self._accel_bias.initial(3, rng)
        self.yaw_error = self._yaw_error.initial(1, rng)

    def measure(self, gyro_true: NDArray[np.float64], accel_true: NDArray[np.float64],
                quat_true_wxyz: NDArray[np.float64], dt_s: float,
                yaw_disturbance_rad: float = 0.0,
                ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """One sample: (gyro rad/s, accel m/s², orientation quaternion w,x,y,z).

        ``yaw_disturbance_rad`` adds a heading error from the surroundings (steel posts,
        :class:`MagneticDisturbance`) to the AHRS orientation."""
        rng, n = self._rng, self.noise
        self.gyro_bias = self._gyro_bias.step(self.gyro_bias, dt_s, rng)
        self.accel_bias = self._accel_bias.step(self.accel_bias, dt_s, rng)
        self.yaw_error = self._yaw_error.step(self.yaw_error, dt_s, rng)
        gyro = gyro_true + self.gyro_bias + rng.normal(0, n.gyro_noise_rad_s, 3)
        accel = accel_true + self.accel_bias + rng.normal(0, n.accel_noise_m_s2, 3)
        err = np.array([rng.normal(0, n.attitude_noise_rad), rng.normal(0, n.attitude_noise_rad),
                        float(self.yaw_error[0]) + rng.normal(0, n.yaw_noise_rad)
                        + yaw_disturbance_rad])
        # heading error is about the world z axis: pre-multiply
        quat = quat_multiply(quat_from_rotvec(np.array([0.0, 0.0, err[2]])),
                             quat_multiply(quat_true_wxyz, quat_from_rotvec(
                                 np.array([err[0], err[1], 0.0]))))
        return gyro, accel, quat / np.linalg.norm(quat)


@dataclass(frozen=True)
class MagneticDisturbance:
    """AHRS heading error near steel posts: each post bends the local field, so the
    magnetometer heading is off by Σ_k a_k·(r0 / max(d_k, r0))³ (a dipole's 1/d³ fall-off,
    capped inside r0). a_k = ±U(0.5, 1)·a at a post's distance r0; the robot driving past
    a row of posts sees a slowly wandering error."""

    posts_xy_m: NDArray[np.float64]
    amplitude_rad: NDArray[np.float64]
    radius_m: float

    @classmethod
    def from_posts(cls, posts_xy_m: tuple[tuple[float, float], ...] | NDArray[np.float64],
                   amplitude_rad: float, radius_m: float,
                   rng: np.random.Generator) -> MagneticDisturbance | None:
        """The disturbance of ``posts_xy_m`` (None when there are no posts or no error)."""
        xy = np.asarray(posts_xy_m, dtype=np.float64).reshape(-1, 2)
        if len(xy) == 0 or amplitude_rad <= 0:
            return None
        if radius_m <= 0:
            msg = f"magnetic radius must be positive, got {radius_m}"
            raise SimConfigError(msg)
        amp = amplitude_rad * rng.uniform(0.5, 1.0, len(xy)) * rng.choice([-1.0, 1.0], len(xy))
        return cls(xy, amp, radius_m)

    def heading_error_rad(self, xy_m: NDArray[np.float64]) -> float:
        """Heading error (rad) at the world position ``xy_m``."""
        d = np.hypot(*(self.posts_xy_m - np.asarray(xy_m)[:2]).T)
        return float(np.sum(self.amplitude_rad * (self.radius_m / np.maximum(d, self.radius_m))
                            ** 3))


@dataclass(frozen=True)
class GeodeticDatum:
    """Latitude/longitude (deg) and altitude (m) of the world origin."""

    latitude_deg: float = 53.3811
    longitude_deg: float = -6.5990
    altitude_m: float = 60.0

    def __post_init__(self) -> None:
        if not (-90 < self.latitude_deg < 90 and -180 <= self.longitude_deg <= 180):
            msg = f"datum out of range: lat {self.latitude_deg}, lon {self.longitude_deg}"
            raise SimConfigError(msg)


def enu_to_geodetic(east_m: float, north_m: float, up_m: float,
                    datum: GeodeticDatum) -> tuple[float, float, float]:
    """Local ENU offset → (lat deg, lon deg, alt m), tangent-plane approximation (fine over km)."""
    lat0 = math.radians(datum.latitude_deg)
    lat = datum.latitude_deg + math.degrees(north_m / EARTH_RADIUS_M)
    lon = datum.longitude_deg + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(lat0)))
    return lat, lon, datum.altitude_m + up_m


def geodetic_to_enu(lat_deg: float, lon_deg: float, alt_m: float,
                    datum: GeodeticDatum) -> tuple[float, float, float]:
    """Inverse of :func:`enu_to_geodetic`."""
    lat0 = math.radians(datum.latitude_deg)
    north = math.radians(lat_deg - datum.latitude_deg) * EARTH_RADIUS_M
    east = math.radians(lon_deg - datum.longitude_deg) * EARTH_RADIUS_M * math.cos(lat0)
    return east, north, alt_m - datum.altitude_m


@dataclass(frozen=True)
class GpsNoise:
    """RTK-fixed Piksi: cm-level horizontal, a little worse vertically (std, m)."""

    horizontal_m: float = 0.015
    vertical_m: float = 0.03


def gps_measure(position_enu_m: NDArray[np.float64], noise: GpsNoise, datum: GeodeticDatum,
                rng: np.random.Generator) -> tuple[float, float, float]:
    """A fix (lat deg, lon deg, alt m) of the true world position (x east, y north, z up)."""
    e, n = position_enu_m[:2] + rng.normal(0, noise.horizontal_m, 2)
    u = position_enu_m[2] + rng.normal(0, noise.vertical_m)
    return enu_to_geodetic(float(e), float(n), float(u), datum)


def quantise(values: NDArray[np.float64], resolution: float) -> NDArray[np.float64]:
    """Round to the sensor's resolution (encoder counts, servo ticks); 0 disables."""
    if resolution <= 0:
        return values.copy()
    return np.round(values / resolution) * resolution


#: HerkuleX DRS-0101 position resolution: 0.325° per tick.
SERVO_TICK_RAD = math.radians(0.325)
#: 28PA51G motor: 7 pulses/rev encoder × 51:1 gearbox × 4 edges (quadrature).
ENCODER_TICK_RAD = 2 * math.pi / (7 * 51 * 4)
