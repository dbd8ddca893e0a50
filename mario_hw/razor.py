"""Razor 9-DOF IMU, AHRS firmware text output (``#YPRAG=`` / ``#YPR=`` lines): a pure parser.

The firmware (Razor AHRS, in the text output mode the razor_imu_9dof ROS driver selects with
``#ox``) prints ``#YPRAG=yaw,pitch,roll,ax,ay,az,gx,gy,gz`` per update: Euler angles in
degrees, accelerometer in raw units (256 per g, ADXL345 full resolution), gyro in rad/s, all
in the board's x-forward, y-right, z-down frame. This module turns a line into REP-103
numbers (x forward, y left, z up, SI) and applies the mounting rotation of the board on
the robot: roll stays, pitch and yaw change sign, y and z axes of the vectors flip.
Malformed lines raise :class:`LineError`; :class:`RazorStream` counts and skips them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

from mario_hw.errors import HwConfigError, LineError

G_M_S2 = 9.80665
ACCEL_LSB_PER_G = 256.0
MAX_LINE = 160
#: razor_imu_9dof's covariances (diagonal): orientation rad², gyro (rad/s)², accel (m/s²)²
DEFAULT_ORIENTATION_VAR = 0.0025
DEFAULT_GYRO_VAR = 0.02
DEFAULT_ACCEL_VAR = 0.04


_TAGS = {"#YPRAG=": 9, "#YPR=": 3}


class RazorSample(NamedTuple):
    """One firmware line, in the firmware's own units and frame (x fwd, y right, z down)."""

    yaw_deg: float
    pitch_deg: float
    roll_deg: float
    accel_raw: tuple[float, float, float] | None    # None for #YPR= lines
    gyro_rad_s: tuple[float, float, float] | None


def parse_line(line: str) -> RazorSample:
    """A ``#YPRAG=`` or ``#YPR=`` line; LineError says why another line is refused."""
    text = line.strip()
    tag = next((t for t in _TAGS if text.startswith(t)), None)
    if tag is None:
        msg = f"not a Razor output line: {text[:40]!r}"
        raise LineError(msg)
    count = _TAGS[tag]
    parts = text[len(tag):].split(",")
    if len(parts) != count:
        msg = f"{tag} line has {len(parts)} values, expected {count}: {text[:80]!r}"
        raise LineError(msg)
    try:
        values = [float(p) for p in parts]
    except ValueError:
        msg = f"{tag} line has a value that is not a number: {text[:80]!r}"
        raise LineError(msg) from None
    if not all(math.isfinite(v) for v in values):
        msg = f"{tag} line has a non-finite value: {text[:80]!r}"
        raise LineError(msg)
    yaw, pitch, roll = values[:3]
    if abs(yaw) > 360 or abs(pitch) > 180 or abs(roll) > 360:
        msg = f"{tag} angles out of range (yaw {yaw}, pitch {pitch}, roll {roll})"
        raise LineError(msg)
    if count == 3:
        return RazorSample(yaw, pitch, roll, None, None)
    return RazorSample(yaw, pitch, roll, (values[3], values[4], values[5]),
                       (values[6], values[7], values[8]))


def format_line(sample: RazorSample) -> str:
    """The firmware's line for ``sample`` (the emulator's side; two decimals, CR LF)."""
    if sample.accel_raw is None or sample.gyro_rad_s is None:
        return f"#YPR={sample.yaw_deg:.2f},{sample.pitch_deg:.2f},{sample.roll_deg:.2f}\r\n"
    values = (sample.yaw_deg, sample.pitch_deg, sample.roll_deg, *sample.accel_raw,
              *sample.gyro_rad_s)
    return "#YPRAG=" + ",".join(f"{v:.2f}" for v in values) + "\r\n"


# --------------------------------------------------------------------------- rotations

Quat = tuple[float, float, float, float]  # w, x, y, z
Mat3 = tuple[tuple[float, float, float], ...]


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> Quat:
    """Quaternion (w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def quat_mul(a: Quat, b: Quat) -> Quat:
    """Hamilton product a ⊗ b."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def quat_conj(q: Quat) -> Quat:
    """Inverse of a unit quaternion."""
    return (q[0], -q[1], -q[2], -q[3])


def rotate(q: Quat, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """``v`` rotated by unit quaternion ``q``."""
    _w, x, y, z = quat_mul(quat_mul(q, (0.0, *v)), quat_conj(q))
    return (x, y, z)


# --------------------------------------------------------------------------- to REP-103


@dataclass(frozen=True)
class RazorParams:
    """Conversion settings: the board's mounting rotation in imu_link, covariances, yaw trim.

    ``mounting_rpy_rad`` rotates board (REP-103) axes into imu_link axes (all zeros: the
    board's x forward, components up).
    """

    mounting_rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_offset_rad: float = 0.0
    orientation_var: float = DEFAULT_ORIENTATION_VAR
    gyro_var: float = DEFAULT_GYRO_VAR
    accel_var: float = DEFAULT_ACCEL_VAR
    _mount: Quat = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.mounting_rpy_rad) != 3 or not all(
                math.isfinite(a) for a in self.mounting_rpy_rad):
            msg = f"mounting_rpy_rad must be 3 finite angles, got {self.mounting_rpy_rad}"
            raise HwConfigError(msg)
        for name in ("orientation_var", "gyro_var", "accel_var"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                msg = f"{name} must be > 0, got {value}"
                raise HwConfigError(msg)
        object.__setattr__(self, "_mount", quat_from_rpy(*self.mounting_rpy_rad))


class ImuReading(NamedTuple):
    """An IMU measurement in imu_link, REP-103, SI; variances on the diagonals."""

    quat_wxyz: Quat
    gyro_rad_s: tuple[float, float, float] | None
    accel_m_s2: tuple[float, float, float] | None
    orientation_var: float
    gyro_var: float
    accel_var: float


def to_reading(sample: RazorSample, params: RazorParams) -> ImuReading:
    """Board frame (x fwd, y right, z down; degrees, raw accel) → imu_link, REP-103, SI."""
    roll = math.radians(sample.roll_deg)
    pitch = -math.radians(sample.pitch_deg)
    yaw = -math.radians(sample.yaw_deg) + params.yaw_offset_rad
    q_board = quat_from_rpy(roll, pitch, yaw)          # world ← board (FLU)
    mount = params._mount                              # imu_link ← board
    q = quat_mul(q_board, quat_conj(mount))            # world ← imu_link
    gyro = accel = None
    if sample.gyro_rad_s is not None:
        gx, gy, gz = sample.gyro_rad_s
        gyro = rotate(mount, (gx, -gy, -gz))
    if sample.accel_raw is not None:
        k = G_M_S2 / ACCEL_LSB_PER_G
        ax, ay, az = sample.accel_raw
        accel = rotate(mount, (ax * k, -ay * k, -az * k))
    return ImuReading(q, gyro, accel, params.orientation_var, params.gyro_var, params.accel_var)


@dataclass
class RazorStream:
    """Serial bytes → samples; malformed lines are counted, the last reason kept."""

    lines_ok: int = 0
    lines_bad: int = 0
    last_error: str = ""
    _buffer: bytes = b""

    def feed(self, data: bytes) -> list[RazorSample]:
        """Samples of the complete lines in ``data`` (and what was buffered before)."""
        self._buffer += data
        *lines, self._buffer = self._buffer.split(b"\n")
        if len(self._buffer) > MAX_LINE:
            self._bad(f"line longer than {MAX_LINE} bytes without a newline")
            self._buffer = b""
        out = []
        for raw in lines:
            text = raw.decode("ascii", errors="replace").strip()
            if not text:
                continue
            try:
                out.append(parse_line(text))
            except LineError as err:
                self._bad(str(err))
                continue
            self.lines_ok += 1
        return out

    def _bad(self, reason: str) -> None:
        self.lines_bad += 1
        self.last_error = reason

    def reset(self) -> None:
        """Drop a partial line (after a reconnect)."""
        self._buffer = b""
