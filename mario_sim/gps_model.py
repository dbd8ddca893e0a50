"""GPS by sky view: the canopy decides the fix (thesis 8.4: RTK at headlands, none in rows). Pure.

For each fix, rays from the antenna towards the sky (a fixed Fibonacci set of directions
above the elevation mask, uniform in solid angle) are tested against every nearby tree's
canopy ellipsoid (the same ellipsoid the MuJoCo model draws: centre at trunk height + 0.7 r,
semi-axes r, r, 1.1 r, inflated by ``foliage_margin_m`` because leaves scatter the signal
beyond the drawn envelope). The open fraction of the sky picks the solution:

============  ==================  ===================================================
open sky      solution            noise (per axis, horizontal)
============  ==================  ===================================================
≥ rtk_min     RTK fixed (GBAS)    ``rtk_std_m`` white (cm); after ``rtk_acquire_s`` of
                                  open sky (ambiguity resolution), float until then
≥ float_min   RTK float (GBAS)    ``float_std_m`` white + a Gauss-Markov multipath bias
                                  (``float_bias_std_m``, ``bias_tau_s``)
≥ single_min  single point (FIX)  ``single_std_m`` white + bias ``single_bias_std_m``
below         no fix (NO_FIX)     NaN position, covariance type UNKNOWN
============  ==================  ===================================================

The reported covariance says what the fix is: white² + bias² per axis (diagonal known),
vertical twice the horizontal. Seeded: the generator is the caller's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pyproj
from numpy.typing import NDArray

from mario_sim.errors import SimConfigError

#: sensor_msgs/NavSatStatus and NavSatFix constants (the model imports no messages).
STATUS_NO_FIX, STATUS_FIX, STATUS_SBAS_FIX, STATUS_GBAS_FIX = -1, 0, 1, 2
SERVICE_GPS = 1
COVARIANCE_TYPE_UNKNOWN, COVARIANCE_TYPE_DIAGONAL_KNOWN = 0, 2

QUALITIES = ("rtk", "float", "single", "none")


class TreeLike(Protocol):
    """What the model reads of a tree (mario_description.worlds.Tree)."""

    x_m: float
    y_m: float
    trunk_height_m: float
    canopy_radius_m: float


@dataclass(frozen=True)
class SkyViewParams:
    """The sky-view GPS figures (m, s, deg); defaults are a Piksi-class RTK receiver."""

    antenna_height_m: float = 0.6
    elevation_mask_deg: float = 15.0
    rays: int = 256
    foliage_margin_m: float = 0.2
    rtk_min_open: float = 0.66
    float_min_open: float = 0.55
    single_min_open: float = 0.47
    rtk_std_m: float = 0.015
    rtk_acquire_s: float = 2.0
    float_std_m: float = 0.25
    float_bias_std_m: float = 0.5
    single_std_m: float = 1.2
    single_bias_std_m: float = 2.0
    bias_tau_s: float = 30.0
    max_range_m: float = 15.0

    def __post_init__(self) -> None:
        if not (0.0 <= self.single_min_open <= self.float_min_open <= self.rtk_min_open <= 1.0):
            msg = ("sky-view thresholds must satisfy 0 <= single_min_open <= float_min_open <= "
                   f"rtk_min_open <= 1, got {self.single_min_open}, {self.float_min_open}, "
                   f"{self.rtk_min_open}")
            raise SimConfigError(msg)
        if self.rays < 16 or not 0 <= self.elevation_mask_deg < 90:
            msg = f"need >= 16 rays and an elevation mask in [0, 90), got {self.rays}, " \
                  f"{self.elevation_mask_deg}"
            raise SimConfigError(msg)


@dataclass(frozen=True)
class GpsReading:
    """One fix: ``quality`` in QUALITIES, ENU position (m, NaN without a fix), NavSatFix
    status/service, per-axis reported standard deviations (m), and the open sky fraction."""

    time_s: float
    quality: str
    enu_m: NDArray[np.float64]
    status: int
    service: int
    horizontal_std_m: float
    vertical_std_m: float
    covariance_type: int
    open_fraction: float


def sky_directions(params: SkyViewParams) -> NDArray[np.float64]:
    """(rays, 3) unit vectors above the elevation mask, uniform in solid angle (Fibonacci)."""
    n = params.rays
    z0 = math.sin(math.radians(params.elevation_mask_deg))
    k = np.arange(n) + 0.5
    z = z0 + (1.0 - z0) * k / n           # uniform in z = uniform in solid angle
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


class SkyView:
    """Ray casts from the antenna against the canopies of ``trees``."""

    def __init__(self, trees: tuple[TreeLike, ...], params: SkyViewParams | None = None) -> None:
        self.params = p = params or SkyViewParams()
        self.directions = sky_directions(p)
        if trees:
            r = np.array([t.canopy_radius_m for t in trees], dtype=np.float64)
            self._centres = np.array([[t.x_m, t.y_m, t.trunk_height_m + 0.7 * t.canopy_radius_m]
                                      for t in trees], dtype=np.float64)
            m = p.foliage_margin_m
            self._axes = np.stack([r + m, r + m, 1.1 * r + m], axis=1)
        else:
            self._centres = np.zeros((0, 3))
            self._axes = np.ones((0, 3))

    def blocked(self, antenna_m: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(rays,) True where the ray from ``antenna_m`` (world x, y, z) meets a canopy."""
        d2 = np.sum((self._centres[:, :2] - antenna_m[:2]) ** 2, axis=1)
        near = d2 < self.params.max_range_m ** 2
        if not near.any():
            return np.zeros(len(self.directions), dtype=bool)
        c, a = self._centres[near], self._axes[near]
        o = (antenna_m[None, :] - c) / a                      # (T, 3) in unit-sphere space
        dirs = self.directions[None, :, :] / a[:, None, :]    # (T, R, 3)
        dd = np.sum(dirs * dirs, axis=2)
        od = np.einsum("tj,trj->tr", o, dirs)
        oo = np.sum(o * o, axis=1)[:, None] - 1.0
        disc = od * od - dd * oo
        t_far = (-od + np.sqrt(np.maximum(disc, 0.0))) / dd
        hit = (disc >= 0.0) & (t_far > 0.0)
        return hit.any(axis=0)

    def open_fraction(self, antenna_m: NDArray[np.float64]) -> float:
        """Fraction of the sky above the mask that the antenna sees, in [0, 1]."""
        return float(1.0 - self.blocked(antenna_m).mean())


class SkyViewGps:
    """The receiver: sky view → solution, noise and a slowly wandering multipath bias."""

    def __init__(self, trees: tuple[TreeLike, ...], rng: np.random.Generator,
                 params: SkyViewParams | None = None) -> None:
        self.sky = SkyView(trees, params)
        self.params = self.sky.params
        self.rng = rng
        self._bias = np.zeros(3)          # unit Gauss-Markov process, scaled per solution
        self._last_s: float | None = None
        self._open_since_s: float | None = None

    def _quality(self, open_fraction: float, t_s: float) -> str:
        p = self.params
        if open_fraction >= p.rtk_min_open:
            if self._open_since_s is None:
                self._open_since_s = t_s
            if t_s - self._open_since_s >= p.rtk_acquire_s:
                return "rtk"
            return "float"
        self._open_since_s = None
        if open_fraction >= p.float_min_open:
            return "float"
        if open_fraction >= p.single_min_open:
            return "single"
        return "none"

    def measure(self, t_s: float, base_position_m: NDArray[np.float64]) -> GpsReading:
        """A fix of the antenna above ``base_position_m`` (world ENU, m) at ``t_s``."""
        p = self.params
        dt = 0.0 if self._last_s is None else max(t_s - self._last_s, 0.0)
        self._last_s = t_s
        phi = math.exp(-dt / p.bias_tau_s)
        self._bias = phi * self._bias + math.sqrt(1.0 - phi * phi) * self.rng.normal(size=3)
        antenna = np.asarray(base_position_m, dtype=np.float64) + np.array(
            [0.0, 0.0, p.antenna_height_m])
        open_fraction = self.sky.open_fraction(antenna)
        quality = self._quality(open_fraction, t_s)
        if quality == "none":
            return GpsReading(t_s, quality, np.full(3, np.nan), STATUS_NO_FIX, SERVICE_GPS,
                              math.nan, math.nan, COVARIANCE_TYPE_UNKNOWN, open_fraction)
        white, bias, status = {
            "rtk": (p.rtk_std_m, 0.0, STATUS_GBAS_FIX),
            "float": (p.float_std_m, p.float_bias_std_m, STATUS_GBAS_FIX),
            "single": (p.single_std_m, p.single_bias_std_m, STATUS_FIX),
        }[quality]
        scale = np.array([1.0, 1.0, 2.0])
        enu = np.asarray(base_position_m, dtype=np.float64) + scale * (
            self.rng.normal(size=3) * white + self._bias * bias)
        std = math.hypot(white, bias)
        return GpsReading(t_s, quality, enu, status, SERVICE_GPS, std, 2.0 * std,
                          COVARIANCE_TYPE_DIAGONAL_KNOWN, open_fraction)


class WgsDatum:
    """ENU offsets at a geodetic datum ↔ WGS84 latitude/longitude/altitude (PROJ)."""

    def __init__(self, latitude_deg: float, longitude_deg: float, altitude_m: float) -> None:
        self._t = pyproj.Transformer.from_pipeline(
            "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad "
            "+step +proj=cart +ellps=WGS84 "
            f"+step +proj=topocentric +ellps=WGS84 +lat_0={latitude_deg!r} "
            f"+lon_0={longitude_deg!r} +h_0={altitude_m!r}")

    def to_geodetic(self, enu_m: NDArray[np.float64]) -> tuple[float, float, float]:
        """(east, north, up) m → (lat deg, lon deg, alt m); NaN stays NaN."""
        if not np.isfinite(enu_m).all():
            return math.nan, math.nan, math.nan
        lon, lat, alt = self._t.transform(float(enu_m[0]), float(enu_m[1]), float(enu_m[2]),
                                          direction=pyproj.enums.TransformDirection.INVERSE)
        return float(lat), float(lon), float(alt)


class SkyViewReceiver:
    """:class:`SkyViewGps` with the twin's datum: fixes as (reading, (lat, lon, alt))."""

    def __init__(self, trees: tuple[TreeLike, ...], datum: DatumLike,
                 rng: np.random.Generator, params: SkyViewParams | None = None) -> None:
        self.gps = SkyViewGps(trees, rng, params)
        self.wgs = WgsDatum(datum.latitude_deg, datum.longitude_deg, datum.altitude_m)

    def measure_geodetic(self, t_s: float, base_position_m: NDArray[np.float64]
                         ) -> tuple[GpsReading, tuple[float, float, float]]:
        """The reading and its latitude, longitude (deg), altitude (m); NaN without a fix."""
        reading = self.gps.measure(t_s, base_position_m)
        return reading, self.wgs.to_geodetic(reading.enu_m)


class DatumLike(Protocol):
    """The twin's geodetic datum (mario_sim.sensor_models.GeodeticDatum)."""

    latitude_deg: float
    longitude_deg: float
    altitude_m: float


GPS_MODELS = ("perfect", "sky_view")


def sky_view_receiver(model: str, trees: tuple[TreeLike, ...], datum: DatumLike,
                      rng: np.random.Generator) -> SkyViewReceiver | None:
    """The receiver for the twin's ``gps_model``: None for ``perfect`` (the twin's RTK
    everywhere), a :class:`SkyViewReceiver` for ``sky_view``; anything else is refused."""
    if model not in GPS_MODELS:
        msg = f"gps_model must be one of {GPS_MODELS}, got {model!r}"
        raise SimConfigError(msg)
    return SkyViewReceiver(trees, datum, rng) if model == "sky_view" else None
