"""Rotations as robot_localization uses them: ROS roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)).

Pure numpy. Quaternions are (x, y, z, w) as in geometry_msgs. Angles in radians.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

TAU = 2.0 * math.pi


def wrap_angle(angle_rad: float) -> float:
    """``angle_rad`` wrapped into [-π, π)."""
    return (angle_rad + math.pi) % TAU - math.pi


def wrap_angles(angles_rad: NDArray[np.float64]) -> NDArray[np.float64]:
    """Element-wise :func:`wrap_angle`."""
    return (angles_rad + math.pi) % TAU - math.pi


def rotation_from_rpy(roll_rad: float, pitch_rad: float, yaw_rad: float) -> NDArray[np.float64]:
    """(3, 3) rotation R = Rz(yaw) Ry(pitch) Rx(roll) (fixed axes x, y, z; REP-103)."""
    sr, cr = math.sin(roll_rad), math.cos(roll_rad)
    sp, cp = math.sin(pitch_rad), math.cos(pitch_rad)
    sy, cy = math.sin(yaw_rad), math.cos(yaw_rad)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def rpy_from_rotation(R: NDArray[np.float64]) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a (3, 3) rotation, pitch in [-π/2, π/2]."""
    sp = -float(R[2, 0])
    sp = max(-1.0, min(1.0, sp))
    pitch = math.asin(sp)
    if abs(sp) > 1.0 - 1e-12:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = math.atan2(-float(R[0, 1]), float(R[1, 1]))
    else:
        roll = math.atan2(float(R[2, 1]), float(R[2, 2]))
        yaw = math.atan2(float(R[1, 0]), float(R[0, 0]))
    return roll, pitch, yaw


def rotation_from_quaternion(q_xyzw: NDArray[np.float64]) -> NDArray[np.float64]:
    """(3, 3) rotation of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in q_xyzw)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def quaternion_from_rpy(roll_rad: float, pitch_rad: float, yaw_rad: float) -> NDArray[np.float64]:
    """Unit quaternion (x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return np.array([
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ])


def rpy_from_quaternion(q_xyzw: NDArray[np.float64]) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a unit quaternion (x, y, z, w)."""
    return rpy_from_rotation(rotation_from_quaternion(q_xyzw))


def yaw_rate_row(roll_rad: float, pitch_rad: float) -> NDArray[np.float64]:
    """g with ψ̇ = g · ω: the yaw rate of R = Rz(ψ) Ry(θ) Rx(φ) from the body angular velocity.

    The ZYX Euler-rate kinematics, ψ̇ = (sin φ·ω_y + cos φ·ω_z) / cos θ. Level, it is ω_z;
    tilted, a body rate about y turns the heading too (rough ground: docs/fusion.md, *The
    heading filter's rates on rough ground*). cos θ is kept above 0.1 (|θ| < 84°).
    """
    cp = max(math.cos(pitch_rad), 0.1)
    return np.array([0.0, math.sin(roll_rad) / cp, math.cos(roll_rad) / cp])


def block_rotation(R: NDArray[np.float64]) -> NDArray[np.float64]:
    """(6, 6) block-diagonal diag(R, R): rotates a 6x6 pose or twist covariance."""
    out = np.zeros((6, 6))
    out[:3, :3] = R
    out[3:, 3:] = R
    return out


def rotate_mask(R: NDArray[np.float64], mask3: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Which axes a masked 3-vector touches after rotation by R (robot_localization's rule).

    Row i of R·diag(mask) with a norm >= 1e-6 marks axis i as measured.
    """
    rotated = R @ np.diag(mask3.astype(np.float64))
    return np.linalg.norm(rotated, axis=1) >= 1e-6
