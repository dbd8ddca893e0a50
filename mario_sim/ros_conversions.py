"""Twin samples ↔ ROS messages. The only mario_sim module besides the node that imports ROS."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from numpy.typing import NDArray
from sensor_msgs.msg import CameraInfo, Image, Imu, JointState, NavSatFix, NavSatStatus

from mario_description.robot import STEER_JOINTS, WHEEL_JOINTS
from mario_sim.camera_model import StereoCameraModel
from mario_sim.errors import SimConfigError
from mario_sim.gps_model import GpsReading
from mario_sim.physics import BaseState
from mario_sim.twin import ImuSample, JointSample

JOINT_NAMES = (*STEER_JOINTS, *WHEEL_JOINTS)


class CommandError(ValueError):
    """A /joint_commands message the twin will not apply (the message says why)."""


def time_to_stamp(t_s: float) -> Time:
    """Seconds → builtin_interfaces/Time."""
    ns = round(t_s * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def joint_sample_to_msg(sample: JointSample, t_s: float) -> JointState:
    """/joint_states: steering angles and unwrapped wheel angles, with their rates."""
    msg = JointState()
    msg.header.stamp = time_to_stamp(t_s)
    msg.name = list(JOINT_NAMES)
    msg.position = [float(v) for v in (*sample.steer_rad, *sample.wheel_rad)]
    msg.velocity = [float(v) for v in (*sample.steer_rate_rad_s, *sample.wheel_rate_rad_s)]
    return msg


def joint_commands_from_msg(msg: JointState) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(steer (4,) rad, wheel (4,) rad/s) from /joint_commands; refuses malformed or NaN input."""
    index = {name: k for k, name in enumerate(msg.name)}
    missing = [n for n in JOINT_NAMES if n not in index]
    if missing:
        msg_text = f"joint command lacks joints {missing} (got {list(msg.name)})"
        raise CommandError(msg_text)
    if len(msg.position) < len(msg.name) or len(msg.velocity) < len(msg.name):
        msg_text = (f"joint command has {len(msg.name)} names but {len(msg.position)} positions "
                    f"and {len(msg.velocity)} velocities")
        raise CommandError(msg_text)
    steer = np.array([msg.position[index[n]] for n in STEER_JOINTS], dtype=np.float64)
    wheel = np.array([msg.velocity[index[n]] for n in WHEEL_JOINTS], dtype=np.float64)
    if not (np.all(np.isfinite(steer)) and np.all(np.isfinite(wheel))):
        msg_text = f"non-finite joint command: steer {steer.tolist()}, wheel {wheel.tolist()}"
        raise CommandError(msg_text)
    return steer, wheel


def _diag(values: tuple[float, float, float]) -> list[float]:
    cov = [0.0] * 9
    cov[0], cov[4], cov[8] = values
    return cov


def imu_sample_to_msg(sample: ImuSample, t_s: float, frame_id: str,
                      gyro_std: float, accel_std: float, attitude_std: tuple[float, float, float],
                      ) -> Imu:
    """/imu/data in ``frame_id`` with diagonal covariances from the noise model."""
    msg = Imu()
    msg.header.stamp = time_to_stamp(t_s)
    msg.header.frame_id = frame_id
    w, x, y, z = (float(v) for v in sample.quat_wxyz)
    msg.orientation.w, msg.orientation.x, msg.orientation.y, msg.orientation.z = w, x, y, z
    msg.orientation_covariance = _diag(tuple(s * s for s in attitude_std))  # type: ignore[arg-type]
    gx, gy, gz = (float(v) for v in sample.gyro_rad_s)
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = gx, gy, gz
    msg.angular_velocity_covariance = _diag((gyro_std ** 2,) * 3)  # type: ignore[arg-type]
    ax, ay, az = (float(v) for v in sample.accel_m_s2)
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = ax, ay, az
    msg.linear_acceleration_covariance = _diag((accel_std ** 2,) * 3)  # type: ignore[arg-type]
    return msg


def base_state_to_odometry(state: BaseState, t_s: float, frame_id: str = "odom",
                           child_frame_id: str = "base_link") -> Odometry:
    """/ground_truth/odom: true pose in the world (= odom at spawn) and body-frame twist."""
    msg = Odometry()
    msg.header.stamp = time_to_stamp(t_s)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    p = msg.pose.pose
    p.position.x, p.position.y, p.position.z = (float(v) for v in state.position_m)
    w, x, y, z = (float(v) for v in state.quat_wxyz)
    p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z = w, x, y, z
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.linear.z = (float(v) for v in state.linear_body_m_s)
    t.angular.x, t.angular.y, t.angular.z = (float(v) for v in state.angular_body_rad_s)
    tiny = [0.0] * 36
    for k in range(6):
        tiny[7 * k] = 1e-9
    msg.pose.covariance = tiny
    msg.twist.covariance = tiny
    return msg


def navsat_fix_msg(fix: tuple[float, float, float], t_s: float, frame_id: str,
                   horizontal_std_m: float, vertical_std_m: float,
                   reading: GpsReading | None = None) -> NavSatFix:
    """/gps/fix: an RTK-fixed position with its diagonal covariance, or what a sky-view
    ``reading`` says (status, service, covariance and its type; NO_FIX with NaN)."""
    if reading is not None:
        return _navsat_fix_from_reading(fix, t_s, frame_id, reading)
    msg = NavSatFix()
    msg.header.stamp = time_to_stamp(t_s)
    msg.header.frame_id = frame_id
    msg.status.status = NavSatStatus.STATUS_GBAS_FIX
    msg.status.service = NavSatStatus.SERVICE_GPS
    msg.latitude, msg.longitude, msg.altitude = fix
    h, v = horizontal_std_m ** 2, vertical_std_m ** 2
    msg.position_covariance = [h, 0.0, 0.0, 0.0, h, 0.0, 0.0, 0.0, v]
    msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
    return msg


def _navsat_fix_from_reading(fix: tuple[float, float, float], t_s: float, frame_id: str,
                             reading: GpsReading) -> NavSatFix:
    msg = NavSatFix()
    msg.header.stamp = time_to_stamp(t_s)
    msg.header.frame_id = frame_id
    msg.status.status = reading.status
    msg.status.service = reading.service
    msg.latitude, msg.longitude, msg.altitude = (float(v) for v in fix)
    if reading.covariance_type == NavSatFix.COVARIANCE_TYPE_UNKNOWN:
        msg.position_covariance = [0.0] * 9
    else:
        h, v = reading.horizontal_std_m ** 2, reading.vertical_std_m ** 2
        msg.position_covariance = [h, 0.0, 0.0, 0.0, h, 0.0, 0.0, 0.0, v]
    msg.position_covariance_type = reading.covariance_type
    return msg


def image_to_msg(image: NDArray[np.uint8], t_s: float, frame_id: str) -> Image:
    """sensor_msgs/Image from an (H, W) mono8 or (H, W, 3) rgb8 array."""
    if image.dtype != np.uint8 or image.ndim not in (2, 3):
        msg_text = f"expected uint8 (H, W) or (H, W, 3) image, got {image.dtype} {image.shape}"
        raise SimConfigError(msg_text)
    msg = Image()
    msg.header.stamp = time_to_stamp(t_s)
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(image.shape[0]), int(image.shape[1])
    msg.encoding = "mono8" if image.ndim == 2 else "rgb8"
    msg.step = msg.width * (1 if image.ndim == 2 else 3)
    msg.data = np.ascontiguousarray(image).tobytes()
    return msg


def camera_info_msg(model: StereoCameraModel, t_s: float, frame_id: str,
                    right: bool) -> CameraInfo:
    """Rectified CameraInfo; the right camera carries the baseline in P[3] = −f·b."""
    msg = CameraInfo()
    msg.header.stamp = time_to_stamp(t_s)
    msg.header.frame_id = frame_id
    msg.width, msg.height = model.width_px, model.height_px
    msg.distortion_model = "plumb_bob"
    msg.d = [0.0] * 5
    msg.k = model.k_matrix()
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = model.p_matrix(right)
    return msg
