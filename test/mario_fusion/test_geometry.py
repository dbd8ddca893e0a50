"""Rotation helpers: round trips and the ROS roll-pitch-yaw convention."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mario_fusion.geometry import (
    quaternion_from_rpy,
    rotate_mask,
    rotation_from_quaternion,
    rotation_from_rpy,
    rpy_from_quaternion,
    rpy_from_rotation,
    wrap_angle,
    yaw_rate_row,
)

angle = st.floats(-math.pi + 1e-6, math.pi - 1e-6)
pitch = st.floats(-math.pi / 2 + 1e-3, math.pi / 2 - 1e-3)


@given(angle, pitch, angle)
def test_rpy_round_trips_through_matrix_and_quaternion(r: float, p: float, y: float) -> None:
    R = rotation_from_rpy(r, p, y)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) > 0
    np.testing.assert_allclose(rpy_from_rotation(R), (r, p, y), atol=1e-9)
    q = quaternion_from_rpy(r, p, y)
    np.testing.assert_allclose(rotation_from_quaternion(q), R, atol=1e-12)
    np.testing.assert_allclose(rpy_from_quaternion(q), (r, p, y), atol=1e-9)


def test_yaw_of_quarter_turn_maps_x_to_y() -> None:
    R = rotation_from_rpy(0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    # Positive pitch turns x down (REP-103: y axis to the left, right-handed).
    np.testing.assert_allclose(rotation_from_rpy(0, 0.3, 0) @ [1, 0, 0],
                               [math.cos(0.3), 0, -math.sin(0.3)], atol=1e-15)


@given(st.floats(-100, 100))
def test_wrap_angle_lands_in_half_open_interval(a: float) -> None:
    w = wrap_angle(a)
    assert -math.pi <= w < math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


def test_rotated_mask_follows_axes() -> None:
    R = rotation_from_rpy(0, 0, math.pi / 2)  # sensor x is robot y
    assert rotate_mask(R, np.array([True, False, False])).tolist() == [False, True, False]
    assert rotate_mask(np.eye(3), np.array([False, False, True])).tolist() == [False, False, True]


@given(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6), angle,
       st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3))
def test_the_yaw_rate_row_is_the_derivative_of_the_euler_yaw(
        r: float, p: float, y: float, w: list[float]) -> None:
    """ψ̇ = g·ω for a body rate ω: the Euler yaw of R·exp(dt [ω]×), differentiated."""
    omega = np.array(w)
    dt = 1e-6
    angle_rad = float(np.linalg.norm(omega)) * dt
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) * dt
    step = np.eye(3) + K + K @ K * (0.5 if angle_rad < 1e-9 else
                                    (1 - math.cos(angle_rad)) / angle_rad ** 2)
    R = rotation_from_rpy(r, p, y)
    yaw_after = rpy_from_rotation(R @ step)[2]
    rate = wrap_angle(yaw_after - y) / dt
    assert float(yaw_rate_row(r, p) @ omega) == pytest.approx(rate, abs=1e-4)
