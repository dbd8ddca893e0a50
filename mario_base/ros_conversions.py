"""Controller values ↔ ROS messages (paired to/from functions, each round-trip tested).

With base_node.py the only mario_base module that imports ROS. Layouts follow
docs/interfaces.md: JointState names servo1..4, motor1..4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped, Twist
from nav_msgs.msg import Odometry
from numpy.typing import ArrayLike, NDArray
from sensor_msgs.msg import JointState

from mario_base.errors import ConversionError

STEER_JOINTS = ("servo1", "servo2", "servo3", "servo4")
WHEEL_JOINTS = ("motor1", "motor2", "motor3", "motor4")
JOINT_NAMES = (*STEER_JOINTS, *WHEEL_JOINTS)
#: Variance given to the pose/twist components a planar wheel odometry does not observe.
UNOBSERVED_VARIANCE = 1e6
#: (x, y, yaw) → their indices in a 6 × 6 ROS covariance over (x y z roll pitch yaw).
_PLANAR = (0, 1, 5)


def time_to_stamp(t_s: float) -> Time:
    """Seconds → builtin_interfaces/Time."""
    ns = round(t_s * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_to_time(stamp: Time) -> float:
    """builtin_interfaces/Time → seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def twist_from_ros(msg: Twist) -> NDArray[np.float64]:
    """/cmd_vel → (v_x m/s, v_y m/s, θ̇ rad/s), body frame; NaN/Inf pass through (refused later)."""
    return np.array([msg.linear.x, msg.linear.y, msg.angular.z], dtype=np.float64)


def twist_to_ros(twist: ArrayLike) -> Twist:
    """(v_x, v_y, θ̇) → Twist."""
    vx, vy, w = (float(v) for v in np.asarray(twist, dtype=np.float64))
    msg = Twist()
    msg.linear.x, msg.linear.y, msg.angular.z = vx, vy, w
    return msg


def joint_command_to_ros(steer_rad: ArrayLike, wheel_rate_rad_s: ArrayLike,
                         stamp: Time) -> JointState:
    """/joint_commands: position[0:4] = ψ_i rad, velocity[4:8] = φ̇_i rad/s, the rest 0."""
    steer = np.asarray(steer_rad, dtype=np.float64)
    rate = np.asarray(wheel_rate_rad_s, dtype=np.float64)
    if not (np.all(np.isfinite(steer)) and np.all(np.isfinite(rate))):
        msg = f"refusing a non-finite joint command: steer {steer.tolist()}, rate {rate.tolist()}"
        raise ConversionError(msg)
    out = JointState()
    out.header.stamp = stamp
    out.name = list(JOINT_NAMES)
    out.position = [*(float(v) for v in steer), 0.0, 0.0, 0.0, 0.0]
    out.velocity = [0.0, 0.0, 0.0, 0.0, *(float(v) for v in rate)]
    return out


def joint_command_from_ros(msg: JointState) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(ψ (4,) rad, φ̇ (4,) rad/s) from a /joint_commands message, by joint name."""
    reading = joint_state_from_ros(msg)
    return reading.steer_rad, reading.wheel_rate_rad_s


@dataclass(frozen=True)
class JointReading:
    """One /joint_states sample: (4,) arrays in W1..W4 order, and the stamp in s.

    steer_rad and wheel_angle_rad (unwrapped) are positions; the rates are 0 where the
    message carries no velocity.
    """

    stamp_s: float
    steer_rad: NDArray[np.float64]
    wheel_angle_rad: NDArray[np.float64]
    steer_rate_rad_s: NDArray[np.float64]
    wheel_rate_rad_s: NDArray[np.float64]


def joint_state_from_ros(msg: JointState) -> JointReading:
    """/joint_states → :class:`JointReading`; refuses missing joints and NaN/Inf, naming them."""
    index = {name: k for k, name in enumerate(msg.name)}
    missing = [n for n in JOINT_NAMES if n not in index]
    if missing:
        text = f"joint state lacks joints {missing} (got {list(msg.name)})"
        raise ConversionError(text)
    if len(msg.position) != len(msg.name):
        text = f"joint state has {len(msg.name)} names but {len(msg.position)} positions"
        raise ConversionError(text)
    if len(msg.velocity) not in (0, len(msg.name)):
        text = f"joint state has {len(msg.name)} names but {len(msg.velocity)} velocities"
        raise ConversionError(text)
    pos = np.asarray(msg.position, dtype=np.float64)
    vel = np.asarray(msg.velocity, dtype=np.float64) if len(msg.velocity) else np.zeros(len(pos))
    steer_idx = [index[n] for n in STEER_JOINTS]
    wheel_idx = [index[n] for n in WHEEL_JOINTS]
    used = np.concatenate([pos[steer_idx + wheel_idx], vel[steer_idx + wheel_idx]])
    if not np.all(np.isfinite(used)):
        text = (f"joint state has non-finite values: position {pos.tolist()}, "
                f"velocity {vel.tolist()}")
        raise ConversionError(text)
    return JointReading(stamp_to_time(msg.header.stamp), pos[steer_idx], pos[wheel_idx],
                        vel[steer_idx], vel[wheel_idx])


def joint_state_to_ros(reading: JointReading) -> JointState:
    """:class:`JointReading` → /joint_states (what a driver publishes; used by tests and tools)."""
    msg = JointState()
    msg.header.stamp = time_to_stamp(reading.stamp_s)
    msg.name = list(JOINT_NAMES)
    msg.position = [float(v) for v in (*reading.steer_rad, *reading.wheel_angle_rad)]
    msg.velocity = [float(v) for v in (*reading.steer_rate_rad_s, *reading.wheel_rate_rad_s)]
    return msg


def planar_cov_to_ros(cov3: NDArray[np.float64]) -> list[float]:
    """A (3, 3) covariance over (x, y, yaw) as /wheel/odom's row-major 6 × 6 (36 floats)."""
    cov = np.zeros((6, 6))
    for k in (2, 3, 4):
        cov[k, k] = UNOBSERVED_VARIANCE
    for a, i in enumerate(_PLANAR):
        for b, j in enumerate(_PLANAR):
            cov[i, j] = cov3[a, b]
    return [float(v) for v in cov.ravel()]


def _planar_cov_from_ros(values: ArrayLike) -> NDArray[np.float64]:
    cov = np.asarray(values, dtype=np.float64).reshape(6, 6)
    return cov[np.ix_(_PLANAR, _PLANAR)].copy()


def odometry_to_ros(pose: ArrayLike, pose_cov: ArrayLike, twist: ArrayLike,
                    twist_cov: ArrayLike, stamp: Time, frame_id: str,
                    child_frame_id: str) -> Odometry:
    """/wheel/odom: pose (x, y, θ) in ``frame_id``, body twist (v_x, v_y, θ̇), (3, 3) covariances."""
    x, y, th = (float(v) for v in np.asarray(pose, dtype=np.float64))
    vx, vy, w = (float(v) for v in np.asarray(twist, dtype=np.float64))
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.z = float(np.sin(th / 2))
    msg.pose.pose.orientation.w = float(np.cos(th / 2))
    msg.pose.covariance = planar_cov_to_ros(np.asarray(pose_cov, dtype=np.float64))
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.angular.z = vx, vy, w
    msg.twist.covariance = planar_cov_to_ros(np.asarray(twist_cov, dtype=np.float64))
    return msg


def odometry_from_ros(msg: Odometry) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                              NDArray[np.float64], NDArray[np.float64]]:
    """(pose (3,), pose cov (3, 3), twist (3,), twist cov (3, 3)) from a planar Odometry."""
    q = msg.pose.pose.orientation
    th = float(np.arctan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z)))
    pose = np.array([msg.pose.pose.position.x, msg.pose.pose.position.y, th])
    t = msg.twist.twist
    twist = np.array([t.linear.x, t.linear.y, t.angular.z])
    return (pose, _planar_cov_from_ros(msg.pose.covariance), twist,
            _planar_cov_from_ros(msg.twist.covariance))


def point_to_ros(xy_m: ArrayLike, stamp: Time, frame_id: str) -> PointStamped:
    """ICR (x, y) in ``frame_id`` → PointStamped (z = 0)."""
    x, y = (float(v) for v in np.asarray(xy_m, dtype=np.float64))
    msg = PointStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.point.x, msg.point.y = x, y
    return msg


def point_from_ros(msg: PointStamped) -> NDArray[np.float64]:
    """PointStamped → (x, y)."""
    return np.array([msg.point.x, msg.point.y])
