"""The hardware driver's parameters (ROS 2 parameter names = field names), validated once."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from mario_hw import dynamixel2 as dxl
from mario_hw import herkulex as hx
from mario_hw import razor
from mario_hw import roboclaw as rc
from mario_hw.errors import HwConfigError

_BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600, 1000000,
          2000000, 3000000, 4000000)


@dataclass(frozen=True)
class HwParams:
    """Ports, ids, calibration and the safety rules of the hardware driver (SI units)."""

    servo_backend: str = "herkulex"            # herkulex | dynamixel
    servo_port: str = "/dev/mario/servos"
    servo_baud: int = 115200
    servo_ids: tuple[int, ...] = (1, 2, 3, 4)  # servo1..servo4 (FR, FL, RL, RR)
    servo_offsets_rad: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    servo_directions: tuple[int, ...] = (1, 1, 1, 1)
    steer_limit_rad: float = math.radians(159.0)
    max_steer_rate_rad_s: float = hx.MAX_RATE_RAD_S
    motor_port: str = "/dev/mario/motors"
    motor_baud: int = 115200
    motor_addresses: tuple[int, ...] = (0x80, 0x81)  # 0x80: motor1, motor2; 0x81: motor3, 4
    wheel_counts_per_rev: float = 3264.0      # 16 CPR × 51:1 gearbox × 4 (quadrature)
    wheel_directions: tuple[int, ...] = (1, 1, 1, 1)
    max_wheel_rate_rad_s: float = 15.289084247470326  # 146 RPM (28PA51G)
    controller_timeout_s: float = 0.3          # RoboClaw serial timeout (0: off)
    imu_enabled: bool = True
    imu_port: str = "/dev/mario/imu"
    imu_baud: int = 57600
    imu_frame_id: str = "imu_link"
    imu_mounting_rpy_rad: tuple[float, ...] = (0.0, 0.0, 0.0)
    imu_yaw_offset_rad: float = 0.0
    imu_orientation_var: float = razor.DEFAULT_ORIENTATION_VAR
    imu_gyro_var: float = razor.DEFAULT_GYRO_VAR
    imu_accel_var: float = razor.DEFAULT_ACCEL_VAR
    loop_rate_hz: float = 50.0
    command_timeout_s: float = 0.5             # no /joint_commands this long: wheels stop
    reply_timeout_s: float = 0.015
    retries: int = 2                           # extra attempts per transaction
    stop_after_failures: int = 3               # consecutive failed cycles of one device
    diagnostics_rate_hz: float = 1.0

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> HwParams:
        """Build from ROS parameter values (lists become tuples); unknown names refused."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            msg = f"unknown hw parameters {unknown}; known: {sorted(known)}"
            raise HwConfigError(msg)
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})

    def __post_init__(self) -> None:
        if self.servo_backend not in ("herkulex", "dynamixel"):
            msg = f"servo_backend must be herkulex or dynamixel, got {self.servo_backend!r}"
            raise HwConfigError(msg)
        for name in ("servo_ids", "servo_offsets_rad", "servo_directions", "wheel_directions"):
            if len(getattr(self, name)) != 4:
                msg = f"{name} needs 4 entries (servo1..4 / motor1..4), got {getattr(self, name)}"
                raise HwConfigError(msg)
        if len(self.motor_addresses) != 2 or len(set(self.motor_addresses)) != 2:
            msg = f"motor_addresses needs 2 distinct controller addresses, got " \
                  f"{self.motor_addresses}"
            raise HwConfigError(msg)
        for name in ("servo_baud", "motor_baud", "imu_baud"):
            if getattr(self, name) not in _BAUDS:
                msg = f"{name} {getattr(self, name)} is not a standard rate {_BAUDS}"
                raise HwConfigError(msg)
        positive = ("steer_limit_rad", "max_steer_rate_rad_s", "wheel_counts_per_rev",
                    "max_wheel_rate_rad_s", "loop_rate_hz", "command_timeout_s",
                    "reply_timeout_s", "diagnostics_rate_hz")
        for name in positive:
            value = getattr(self, name)
            if isinstance(value, bool) or not (math.isfinite(value) and value > 0):
                msg = f"{name} must be a finite number > 0, got {value!r}"
                raise HwConfigError(msg)
        if not 1.0 <= self.loop_rate_hz <= 500.0:
            msg = f"loop_rate_hz must be in [1, 500], got {self.loop_rate_hz}"
            raise HwConfigError(msg)
        if not 0 <= self.retries <= 5 or not 1 <= self.stop_after_failures <= 100:
            msg = (f"retries must be 0..5 and stop_after_failures 1..100, got {self.retries}, "
                   f"{self.stop_after_failures}")
            raise HwConfigError(msg)
        if not 0 <= self.controller_timeout_s <= 25.5:
            msg = f"controller_timeout_s must be 0..25.5 s, got {self.controller_timeout_s}"
            raise HwConfigError(msg)
        self.servo_calibrations()  # validates ids, offsets, directions
        self.wheel_encoders()
        self.razor_params()

    def servo_calibrations(self) -> tuple[hx.ServoCalibration, ...]:
        """HerkuleX calibration of servo1..servo4."""
        return tuple(hx.ServoCalibration(int(i), float(o), int(d)) for i, o, d in zip(
            self.servo_ids, self.servo_offsets_rad, self.servo_directions, strict=True))

    def dynamixel_calibrations(self) -> tuple[dxl.XCalibration, ...]:
        """Dynamixel calibration of servo1..servo4."""
        return tuple(dxl.XCalibration(int(i), float(o), int(d)) for i, o, d in zip(
            self.servo_ids, self.servo_offsets_rad, self.servo_directions, strict=True))

    def wheel_encoders(self) -> tuple[rc.WheelEncoder, ...]:
        """Encoders of motor1..motor4."""
        return tuple(rc.WheelEncoder(float(self.wheel_counts_per_rev), int(d))
                     for d in self.wheel_directions)

    def razor_params(self) -> razor.RazorParams:
        """The IMU conversion settings."""
        rpy = tuple(float(a) for a in self.imu_mounting_rpy_rad)
        return razor.RazorParams(rpy, float(self.imu_yaw_offset_rad),  # type: ignore[arg-type]
                                 float(self.imu_orientation_var), float(self.imu_gyro_var),
                                 float(self.imu_accel_var))
