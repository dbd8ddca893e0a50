"""navsat_transform's core: GPS fixes → positions in the filter's world frame. Pure (no rclpy).

robot_localization's navsat_transform_node, with its parameter names (docs/fusion.md, *GPS*).
The geodesy is PROJ's (pyproj), not a hand-written series: UTM (``+proj=utm``, WGS84) or,
with ``use_local_cartesian``, the local tangent plane (ENU) at the datum (geocentric →
``+proj=topocentric``). The UTM zone is fixed by the datum, so a route that crosses a zone
boundary stays in one projection and its position never jumps (robot_localization does the
same since 2021).

The transform world ← cartesian is fixed once, from the datum: the antenna's fix, the robot's
heading in ENU (the IMU's yaw + ``magnetic_declination_radians`` + ``yaw_offset``, plus the
UTM grid convergence; or the odometry's yaw with ``use_odometry_yaw``), and the robot's pose
in the world frame at that moment (the filter's output). Afterwards each good fix becomes the
robot origin's world position: antenna position − R(robot yaw) · antenna offset.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyproj
from numpy.typing import NDArray

from mario_fusion.errors import FusionConfigError, MeasurementError

#: sensor_msgs/NavSatStatus and NavSatFix constants (kept here so the core imports no messages).
STATUS_NO_FIX = -1
STATUS_FIX = 0
STATUS_SBAS_FIX = 1
STATUS_GBAS_FIX = 2
COVARIANCE_TYPE_UNKNOWN = 0
COVARIANCE_TYPE_APPROXIMATED = 1
COVARIANCE_TYPE_DIAGONAL_KNOWN = 2
COVARIANCE_TYPE_KNOWN = 3

_WGS84 = "+proj=longlat +datum=WGS84 +no_defs"
_BANDS = "CDEFGHJKLMNPQRSTUVWX"


@dataclass(frozen=True)
class NavsatConfig:
    """navsat_transform_node's parameters (robot_localization names and defaults)."""

    frequency_hz: float = 30.0
    delay_s: float = 0.0
    magnetic_declination_rad: float = 0.0
    yaw_offset_rad: float = 0.0
    zero_altitude: bool = False
    publish_filtered_gps: bool = False
    use_odometry_yaw: bool = False
    wait_for_datum: bool = False
    datum: tuple[float, float, float] | None = None   # lat deg, lon deg, heading rad (ENU)
    use_local_cartesian: bool = False
    broadcast_cartesian_transform: bool = False
    broadcast_cartesian_transform_as_parent_frame: bool = False
    transform_timeout_s: float = 0.0
    #: *here*: the GPS antenna's position in base_link (m); tf2 is not available.
    antenna_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: *here*: the frame the fixes are stamped in (the antenna frame) and base_link's name.
    gps_frame: str = "gps"
    base_link_frame: str = "base_link"
    world_frame: str = "odom"
    #: *here*: fixes whose horizontal standard deviation exceeds this (m) are not used.
    max_horizontal_std_m: float = math.inf
    #: *here*: convert and publish each fix as it arrives (not on the timer) and answer every
    #: fix on ``navsat/status``, so a lockstep twin can wait for the answer (drives).
    lockstep: bool = False


_FLOATS = {"frequency": "frequency_hz", "delay": "delay_s",
           "magnetic_declination_radians": "magnetic_declination_rad",
           "yaw_offset": "yaw_offset_rad", "transform_timeout": "transform_timeout_s",
           "max_horizontal_std": "max_horizontal_std_m"}
_BOOLS = {"zero_altitude", "publish_filtered_gps", "use_odometry_yaw", "wait_for_datum",
          "use_local_cartesian", "broadcast_cartesian_transform",
          "broadcast_cartesian_transform_as_parent_frame", "lockstep"}
_ALIASES = {"broadcast_utm_transform": "broadcast_cartesian_transform",
            "broadcast_utm_transform_as_parent_frame":
                "broadcast_cartesian_transform_as_parent_frame"}
_STRINGS = {"base_link_frame", "world_frame", "gps_frame"}
_PASSIVE = {"use_sim_time", "start_type_description_service"}


def parse_navsat_params(params: Mapping[str, Any]) -> NavsatConfig:
    """A :class:`NavsatConfig` from navsat_transform_node parameters; unknown names are refused.

    Raises :class:`FusionConfigError` naming every unknown parameter (a misspelt
    ``magnetic_declination_radian`` must not silently leave the heading uncorrected).
    """
    values: dict[str, Any] = {}
    unknown: list[str] = []
    for raw_key, value in params.items():
        key = _ALIASES.get(raw_key, raw_key)
        if key in _FLOATS:
            try:
                v = float(value)
            except (TypeError, ValueError):
                msg = f"{raw_key} must be a number, got {value!r}"
                raise FusionConfigError(msg) from None
            if not math.isfinite(v):
                msg = f"{raw_key} must be finite, got {value!r}"
                raise FusionConfigError(msg)
            values[_FLOATS[key]] = v
        elif key in _BOOLS:
            if not isinstance(value, bool):
                msg = f"{raw_key} must be a boolean, got {value!r}"
                raise FusionConfigError(msg)
            values[key] = value
        elif key == "datum":
            try:
                d = tuple(float(v) for v in value)
            except (TypeError, ValueError):
                msg = f"datum must be [latitude deg, longitude deg, heading rad], got {value!r}"
                raise FusionConfigError(msg) from None
            if len(d) != 3 or not all(math.isfinite(v) for v in d) \
                    or not (-90 < d[0] < 90 and -180 <= d[1] <= 180):
                msg = f"datum must be [latitude deg, longitude deg, heading rad], got {value!r}"
                raise FusionConfigError(msg)
            values["datum"] = d
        elif key in ("antenna_offset", "static_transforms.gps"):
            try:
                off = tuple(float(v) for v in value)[:3]
            except (TypeError, ValueError):
                off = ()
            if len(off) != 3 or not all(math.isfinite(v) for v in off):
                msg = f"{raw_key} must be [x, y, z] in base_link (m), got {value!r}"
                raise FusionConfigError(msg)
            values["antenna_offset_m"] = off
        elif key in _STRINGS:
            values[key] = str(value)
        elif key in _PASSIVE or key.startswith("qos_overrides."):
            continue
        else:
            unknown.append(raw_key)
    if unknown:
        known = sorted({*_FLOATS, *_BOOLS, *_ALIASES, *_STRINGS, "datum", "antenna_offset"})
        msg = f"unknown navsat_transform parameters {sorted(unknown)}; known: {known}"
        raise FusionConfigError(msg)
    cfg = NavsatConfig(**values)
    if cfg.frequency_hz <= 0:
        msg = f"frequency must be > 0, got {cfg.frequency_hz}"
        raise FusionConfigError(msg)
    if cfg.wait_for_datum and cfg.datum is None:
        msg = ("wait_for_datum is true but no datum is given (the SetDatum service is "
               "robot_localization's own type and not available here): set datum")
        raise FusionConfigError(msg)
    return cfg


# ---- geodesy -------------------------------------------------------------------------
def utm_zone(lat_deg: float, lon_deg: float) -> tuple[int, str]:
    """UTM zone number and latitude band letter (with the Norway/Svalbard exceptions)."""
    zone = int((lon_deg + 180.0) // 6.0) % 60 + 1
    if 56.0 <= lat_deg < 64.0 and 3.0 <= lon_deg < 12.0:
        zone = 32
    if 72.0 <= lat_deg < 84.0:
        for lo, hi, z in ((0, 9, 31), (9, 21, 33), (21, 33, 35), (33, 42, 37)):
            if lo <= lon_deg < hi:
                zone = z
    band = _BANDS[min(max(int((lat_deg + 80.0) // 8.0), 0), len(_BANDS) - 1)]
    return zone, band


@dataclass(frozen=True)
class UtmPoint:
    """A UTM coordinate: easting, northing (m), zone string (``31U``) and grid convergence (deg)."""

    easting_m: float
    northing_m: float
    zone: str
    gamma_deg: float


def _utm_proj(zone: int, south: bool) -> pyproj.Proj:
    return pyproj.Proj(proj="utm", zone=zone, south=south, ellps="WGS84")


def ll_to_utm(lat_deg: float, lon_deg: float, zone: int | None = None) -> UtmPoint:
    """Latitude/longitude → UTM (robot_localization's LLtoUTM), in ``zone`` if given."""
    z, band = utm_zone(lat_deg, lon_deg)
    zone = z if zone is None else zone
    proj = _utm_proj(zone, lat_deg < 0)
    e, n = proj(lon_deg, lat_deg)
    gamma = proj.get_factors(lon_deg, lat_deg).meridian_convergence
    return UtmPoint(float(e), float(n), f"{zone}{band}", float(gamma))


def utm_to_ll(northing_m: float, easting_m: float, zone: str) -> tuple[float, float]:
    """UTM (zone string such as ``59G``) → latitude, longitude in degrees (UTMtoLL)."""
    number, band = int(zone[:-1]), zone[-1].upper()
    proj = _utm_proj(number, band < "N")
    lon, lat = proj(easting_m, northing_m, inverse=True)
    return float(lat), float(lon)


class Cartesian:
    """The datum's cartesian frame: UTM in the datum's zone, or the ENU tangent plane there."""

    def __init__(self, lat_deg: float, lon_deg: float, alt_m: float, local: bool) -> None:
        self.local = local
        if local:
            self._forward = pyproj.Transformer.from_pipeline(
                "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad "
                "+step +proj=cart +ellps=WGS84 "
                f"+step +proj=topocentric +ellps=WGS84 +lat_0={lat_deg!r} "
                f"+lon_0={lon_deg!r} +h_0={alt_m!r}")
            self.zone_number = 0
            self.south = False
        else:
            self.zone_number, _ = utm_zone(lat_deg, lon_deg)
            self.south = lat_deg < 0
            self._proj = _utm_proj(self.zone_number, self.south)

    def forward(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        """Geodetic → (x east, y north, z up) in this frame (m)."""
        if self.local:
            x, y, z = self._forward.transform(lon_deg, lat_deg, alt_m)
            return float(x), float(y), float(z)
        e, n = self._proj(lon_deg, lat_deg)
        return float(e), float(n), float(alt_m)

    def inverse(self, x_m: float, y_m: float, z_m: float) -> tuple[float, float, float]:
        """(x, y, z) in this frame → latitude deg, longitude deg, altitude m."""
        if self.local:
            lon, lat, alt = self._forward.transform(x_m, y_m, z_m,
                                                    direction=pyproj.enums.TransformDirection.INVERSE)
            return float(lat), float(lon), float(alt)
        lon, lat = self._proj(x_m, y_m, inverse=True)
        return float(lat), float(lon), float(z_m)

    def grid_convergence_rad(self, lat_deg: float, lon_deg: float) -> float:
        """Angle to add to an ENU (true) heading to get the heading in this frame's grid."""
        if self.local:
            return 0.0
        return math.radians(self._proj.get_factors(lon_deg, lat_deg).meridian_convergence)


# ---- fixes ---------------------------------------------------------------------------
@dataclass(frozen=True)
class GpsFix:
    """What a sensor_msgs/NavSatFix says: stamp (s), status, lat/lon (deg), alt (m),
    position_covariance (3, 3) m² in ENU, its type."""

    stamp_s: float
    status: int
    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    covariance_enu: NDArray[np.float64]
    covariance_type: int
    frame_id: str = "gps"


def check_fix(fix: GpsFix) -> None:
    """Refuse a fix the filter must not see, with the reason.

    Raises :class:`MeasurementError` (reason ``no_fix``, ``nan`` or ``no_covariance``) for
    status NO_FIX, non-finite position or covariance, or a covariance that is unknown, zero
    or not positive definite (a zero covariance would claim a perfect fix).
    """
    if fix.status < STATUS_FIX:
        msg = f"NavSatFix at {fix.stamp_s:.3f} s has status {fix.status} (NO_FIX): not used"
        raise MeasurementError("no_fix", msg)
    vals = (fix.latitude_deg, fix.longitude_deg, fix.altitude_m, fix.stamp_s)
    if not all(math.isfinite(v) for v in vals):
        msg = (f"NavSatFix at {fix.stamp_s} s has non-finite values lat {fix.latitude_deg}, "
               f"lon {fix.longitude_deg}, alt {fix.altitude_m}: not used")
        raise MeasurementError("nan", msg)
    cov = np.asarray(fix.covariance_enu, dtype=np.float64).reshape(3, 3)
    if not np.isfinite(cov).all():
        msg = f"NavSatFix at {fix.stamp_s:.3f} s has a non-finite covariance: not used"
        raise MeasurementError("nan", msg)
    if fix.covariance_type == COVARIANCE_TYPE_UNKNOWN:
        msg = (f"NavSatFix at {fix.stamp_s:.3f} s has covariance type UNKNOWN: the filter "
               "cannot weigh it, not used")
        raise MeasurementError("no_covariance", msg)
    try:
        np.linalg.cholesky(0.5 * (cov[:2, :2] + cov[:2, :2].T))
    except np.linalg.LinAlgError:
        msg = (f"NavSatFix at {fix.stamp_s:.3f} s has a zero or non-positive-definite "
               f"horizontal covariance {cov[:2, :2].ravel().tolist()}: not used")
        raise MeasurementError("no_covariance", msg) from None


def _rot_z(yaw: float) -> NDArray[np.float64]:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class GpsOdometry:
    """The robot origin's position in the world frame from one fix (for /odometry/gps).

    position_m (3,), covariance (3, 3) m² in the world frame."""

    stamp_s: float
    position_m: NDArray[np.float64]
    covariance: NDArray[np.float64]


class NavsatTransform:
    """The datum and the world ← cartesian transform; converts fixes both ways."""

    def __init__(self, config: NavsatConfig) -> None:
        self.config = config
        self.cartesian: Cartesian | None = None
        self._world_from_cart_rot: NDArray[np.float64] | None = None
        self._world_from_cart_t: NDArray[np.float64] | None = None
        self.datum_time_s: float | None = None
        self._offset = np.array(config.antenna_offset_m, dtype=np.float64)

    def check(self, fix: GpsFix) -> None:
        """:func:`check_fix`, then ``max_horizontal_std`` (reason ``too_uncertain``)."""
        check_fix(fix)
        cov = np.asarray(fix.covariance_enu, dtype=np.float64).reshape(3, 3)
        std = math.sqrt(max(cov[0, 0], cov[1, 1]))
        if std > self.config.max_horizontal_std_m:
            msg = (f"NavSatFix at {fix.stamp_s:.3f} s: horizontal std {std:.3f} m beyond "
                   f"max_horizontal_std {self.config.max_horizontal_std_m} m: not used")
            raise MeasurementError("too_uncertain", msg)

    @property
    def ready(self) -> bool:
        """True once the datum and the transform are set."""
        return self._world_from_cart_rot is not None

    def set_datum(self, fix: GpsFix, heading_enu_rad: float,
                  robot_world_xyz: NDArray[np.float64], robot_world_yaw_rad: float) -> None:
        """Fix the transform from one fix, the robot's ENU heading and its world pose then.

        ``heading_enu_rad`` is the robot's true heading (0 = east), declination and offset
        already added; the antenna offset is removed with that heading.
        """
        self.check(fix)
        cfg = self.config
        self.cartesian = Cartesian(fix.latitude_deg, fix.longitude_deg, fix.altitude_m,
                                   cfg.use_local_cartesian)
        yaw_cart = heading_enu_rad + self.cartesian.grid_convergence_rad(
            fix.latitude_deg, fix.longitude_deg)
        antenna = np.array(self.cartesian.forward(fix.latitude_deg, fix.longitude_deg,
                                                  fix.altitude_m))
        robot_cart = antenna - _rot_z(yaw_cart) @ self._offset
        rot = _rot_z(robot_world_yaw_rad - yaw_cart)
        self._world_from_cart_rot = rot
        self._world_from_cart_t = np.asarray(robot_world_xyz, dtype=np.float64) - rot @ robot_cart
        self.datum_time_s = fix.stamp_s

    def set_datum_from_parameter(self, stamp_s: float, altitude_m: float = 0.0) -> None:
        """``datum`` [lat, lon, heading]: the world frame's origin is there, its x at heading."""
        lat, lon, heading = self.config.datum  # type: ignore[misc]
        fix = GpsFix(stamp_s, STATUS_FIX, lat, lon, altitude_m, np.eye(3) * 1e-6,
                     COVARIANCE_TYPE_KNOWN)  # exact by definition
        saved = self._offset
        self._offset = np.zeros(3)  # the datum is the world origin itself, not an antenna
        try:
            self.set_datum(fix, heading, np.zeros(3), 0.0)
        finally:
            self._offset = saved

    def to_world(self, fix: GpsFix, robot_world_yaw_rad: float) -> GpsOdometry:
        """The robot origin's world position for a good fix (raises for a bad one)."""
        if not self.ready:
            msg = "navsat transform has no datum yet"
            raise MeasurementError("no_datum", msg)
        self.check(fix)
        assert self.cartesian is not None and self._world_from_cart_t is not None
        rot = self._world_from_cart_rot
        antenna_world = rot @ np.array(self.cartesian.forward(
            fix.latitude_deg, fix.longitude_deg, fix.altitude_m)) + self._world_from_cart_t
        pos = antenna_world - _rot_z(robot_world_yaw_rad) @ self._offset
        if self.config.zero_altitude:
            pos[2] = 0.0
        cov = np.asarray(fix.covariance_enu, dtype=np.float64).reshape(3, 3)
        cov = rot @ (0.5 * (cov + cov.T)) @ rot.T
        return GpsOdometry(fix.stamp_s, pos, cov)

    def to_geodetic(self, world_xyz: NDArray[np.float64]) -> tuple[float, float, float]:
        """A world position → latitude deg, longitude deg, altitude m (/gps/filtered)."""
        if not self.ready:
            msg = "navsat transform has no datum yet"
            raise MeasurementError("no_datum", msg)
        assert self.cartesian is not None and self._world_from_cart_t is not None
        rot = self._world_from_cart_rot
        cart = rot.T @ (np.asarray(world_xyz, dtype=np.float64) - self._world_from_cart_t)
        return self.cartesian.inverse(float(cart[0]), float(cart[1]), float(cart[2]))


def heading_from_imu_yaw(imu_yaw_rad: float, config: NavsatConfig) -> float:
    """The robot's ENU heading from the IMU's yaw (robot_localization: + declination + offset)."""
    return imu_yaw_rad + config.magnetic_declination_rad + config.yaw_offset_rad
