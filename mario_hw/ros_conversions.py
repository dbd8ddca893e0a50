"""Driver samples ↔ ROS messages: the only mario_hw module besides the node that imports ROS.

The layouts are the twin's (docs/interfaces.md): /joint_states names servo1..4, motor1..4,
positions rad, velocities rad/s; /imu/data in imu_link with diagonal covariances.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sensor_msgs.msg import Imu, JointState

from mario_hw.driver import DeviceStatus, JointSample
from mario_hw.errors import HwError
from mario_hw.razor import ImuReading

STEER_JOINTS = ("servo1", "servo2", "servo3", "servo4")
WHEEL_JOINTS = ("motor1", "motor2", "motor3", "motor4")
JOINT_NAMES = (*STEER_JOINTS, *WHEEL_JOINTS)


class CommandError(HwError, ValueError):
    """A /joint_commands message the driver will not apply (the message says why)."""


def ns_to_stamp(ns: int) -> Time:
    """Nanoseconds → builtin_interfaces/Time."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def joint_commands_from_msg(msg: JointState) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(steer (4,) rad, wheel (4,) rad/s) from /joint_commands; refuses malformed input."""
    index = {name: k for k, name in enumerate(msg.name)}
    missing = [n for n in JOINT_NAMES if n not in index]
    if missing:
        text = f"joint command lacks joints {missing} (got {list(msg.name)})"
        raise CommandError(text)
    if len(msg.position) < len(msg.name) or len(msg.velocity) < len(msg.name):
        text = (f"joint command has {len(msg.name)} names but {len(msg.position)} positions "
                f"and {len(msg.velocity)} velocities")
        raise CommandError(text)
    steer = tuple(float(msg.position[index[n]]) for n in STEER_JOINTS)
    wheel = tuple(float(msg.velocity[index[n]]) for n in WHEEL_JOINTS)
    return steer, wheel


def joint_sample_to_msg(sample: JointSample, stamp: Time) -> JointState:
    """/joint_states: steering angles and encoder wheel angles, with their rates."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(JOINT_NAMES)
    msg.position = [float(v) for v in (*sample.steer_rad, *sample.wheel_rad)]
    msg.velocity = [float(v) for v in (*sample.steer_rate_rad_s, *sample.wheel_rate_rad_s)]
    return msg


def _diag(var: float) -> list[float]:
    return [var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, var]


def imu_reading_to_msg(reading: ImuReading, stamp: Time, frame_id: str) -> Imu:
    """/imu/data; a field the line did not carry gets covariance[0] = −1 (REP-145)."""
    msg = Imu()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    w, x, y, z = reading.quat_wxyz
    msg.orientation.w, msg.orientation.x, msg.orientation.y, msg.orientation.z = w, x, y, z
    msg.orientation_covariance = _diag(reading.orientation_var)
    if reading.gyro_rad_s is None:
        msg.angular_velocity_covariance = [-1.0] + [0.0] * 8
    else:
        v = msg.angular_velocity
        v.x, v.y, v.z = reading.gyro_rad_s
        msg.angular_velocity_covariance = _diag(reading.gyro_var)
    if reading.accel_m_s2 is None:
        msg.linear_acceleration_covariance = [-1.0] + [0.0] * 8
    else:
        a = msg.linear_acceleration
        a.x, a.y, a.z = reading.accel_m_s2
        msg.linear_acceleration_covariance = _diag(reading.accel_var)
    return msg


def diagnostics_to_msg(statuses: list[DeviceStatus], stamp: Time) -> DiagnosticArray:
    """/diagnostics: one DiagnosticStatus per device (hardware_id = its port)."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    for s in statuses:
        status = DiagnosticStatus()
        status.level = bytes([s.level])
        status.name = s.name
        status.message = s.message
        status.hardware_id = s.values.get("port", "")
        status.values = [KeyValue(key=k, value=v) for k, v in s.values.items()]
        msg.status.append(status)
    return msg
