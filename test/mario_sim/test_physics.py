"""The twin's physics: the model compiles from the URDF and MARIO moves only by rolling."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from mario_description.worlds import make_world
from mario_sim.model_builder import build_mjcf
from mario_sim.physics import MarioPhysics

R = 0.0825


@pytest.fixture(scope="module")
def flat():
    return make_world("flat")


def _settle(p: MarioPhysics) -> None:
    p.command(np.zeros(4), np.zeros(4))
    p.step(250)


@pytest.mark.parametrize("world", ["flat", "orchard"])
def test_scene_compiles_and_steps_under_noisy_control_without_warnings(world):
    xml, assets = build_mjcf(make_world(world))
    model = mujoco.MjModel.from_xml_string(xml, assets)
    assert model.opt.timestep <= 0.002  # >= 500 Hz physics
    assert model.body_mass.sum() == pytest.approx(10.0)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for _ in range(500):  # one second
        data.ctrl[:] = np.clip(rng.normal(0, 1, model.nu), *model.actuator_ctrlrange.T)
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning)
    assert np.all(np.isfinite(data.qpos))


def test_rests_on_its_wheels_and_imu_reads_gravity(flat):
    p = MarioPhysics(flat)
    _settle(p)
    s = p.base_state()
    assert s.position_m[2] == pytest.approx(R, abs=2e-3)  # axle height = wheel radius
    np.testing.assert_allclose(p.imu_accel_m_s2(), [0, 0, 9.81], atol=0.02)
    np.testing.assert_allclose(s.linear_body_m_s, 0, atol=1e-3)


@pytest.mark.parametrize(("steer", "speed_sign", "expected_dir"), [
    (0.0, 1, (1.0, 0.0)),            # forward
    (0.0, -1, (-1.0, 0.0)),          # reverse
    (math.pi / 2, 1, (0.0, 1.0)),    # crab left
    (-math.pi / 4, 1, (math.sqrt(0.5), -math.sqrt(0.5))),  # crab diagonally right
])
def test_rolling_wheels_move_the_base_the_commanded_way(flat, steer, speed_sign, expected_dir):
    p = MarioPhysics(flat)
    _settle(p)
    p.command(np.full(4, steer), np.zeros(4))
    p.step(300)  # let the servos reach the angle (6.3 rad/s)
    start = p.base_state().position_m.copy()
    v = 0.4
    p.command(np.full(4, steer), np.full(4, speed_sign * v / R))
    p.step(1000)  # 2 s
    moved = p.base_state().position_m[:2] - start[:2]
    assert np.linalg.norm(moved) == pytest.approx(2 * v, rel=0.1)  # rolling, 0.4 m/s, ramp
    assert np.dot(moved / np.linalg.norm(moved), expected_dir) > 0.995


def test_spot_turn_yaws_about_the_centre(flat):
    p = MarioPhysics(flat)
    _settle(p)
    w = np.array([[0.188, -0.188], [0.188, 0.188], [-0.188, 0.188], [-0.188, -0.188]])
    steer = np.arctan2(w[:, 0], -w[:, 1])  # tangent to the circle through each wheel
    p.command(steer, np.zeros(4))
    p.step(400)
    yaw_rate = 0.5
    p.command(steer, np.full(4, yaw_rate * np.hypot(0.188, 0.188) / R))
    p.step(1000)
    s = p.base_state()
    assert s.angular_body_rad_s[2] == pytest.approx(yaw_rate, rel=0.05)
    assert np.linalg.norm(s.position_m[:2]) < 0.03


def test_wheels_can_slip_when_the_motor_outpulls_friction(flat):
    p = MarioPhysics(flat)
    _settle(p)
    p.model.geom_friction[:, 0] = 0.05  # a wet, muddy patch everywhere
    p.command(np.zeros(4), np.full(4, 15.0))
    p.step(250)
    rim_speed = p.wheel_speeds_rad_s().mean() * R
    body_speed = p.base_state().linear_body_m_s[0]
    assert rim_speed > body_speed + 0.2  # wheel surface outruns the body: slip


def test_steering_rate_is_limited_like_the_servo(flat):
    p = MarioPhysics(flat)
    _settle(p)
    p.command(np.full(4, math.pi / 2), np.zeros(4))
    for _ in range(10):  # 0.1 s in 10 ms ticks, as the twin steps
        p.step(5)
    # at most 6.3 rad/s × 0.1 s = 0.63 rad, and the servo is moving
    assert np.all(p.steer_angles_rad() < 0.65)
    assert np.all(p.steer_angles_rad() > 0.3)


@pytest.mark.xfail(strict=True, reason=(
    "an open finding (docs/sim.md, Steering servos: needs the real servo measured): "
    "nothing models the servo motor's back-EMF, so a saturated 1 N m servo "
    "accelerates the 0.004 kg m^2 steering at 250 rad/s^2 past its slewed target to ~10 rad/s; "
    "a torque-speed-line damping (effort / rated speed = 0.159 N m s/rad) keeps it at 5.4 rad/s "
    "but then the icr-sweep's measured wheel at the axis stalls with avoidance (docs/sim.md)"))
def test_steering_joint_never_outruns_the_servo_rated_speed(flat):
    """Steps of 1.2 rad back and forth while the wheels roll: the target slews at 6.3 rad/s
    and the joint itself, pushed by a saturated 1 N m servo against ground scrub, must stay
    below the URDF's rated 6.3 rad/s, as a real servo's motor cannot outrun its no-load
    speed (the icr-sweep drive measured 10-11 rad/s on /joint_states)."""
    p = MarioPhysics(flat)
    _settle(p)
    fastest = 0.0
    for k in range(8):
        p.command(np.full(4, 0.6 if k % 2 else -0.6), np.full(4, 3.0))
        for _ in range(50):  # 0.5 s in 10 ms ticks
            p.step(5)
            fastest = max(fastest, float(np.abs(p.steer_rates_rad_s()).max()))
    assert fastest > 3.0  # it did move at speed
    assert fastest <= 6.3


def test_a_spot_turn_does_not_outrun_its_wheels(flat):
    """Wheels set tangent to their circles about the centre, their rates ramped (raised
    cosine, 1 s) to a 0.6 rad/s spot turn: rolling without slip turns the body at what the
    wheels' forward kinematics say, and a driven wheel's slip can only make it turn less.
    Under the implicitfast integrator the chassis led by 0.041 rad/s on average over the
    ramp (docs/sim.md, *The integrator and the wheels*)."""
    from mario_base.odometry import twist_from_wheels
    from mario_base.params import BaseParams

    params = BaseParams()
    W = params.wheel_xy_m
    tangent = np.arctan2(W[:, 0], -W[:, 1])
    psi = (tangent + math.pi / 2) % math.pi - math.pi / 2  # within ±90°, the speed flips
    sign = np.sign(np.cos(tangent - psi))
    p = MarioPhysics(flat)
    p.command(psi, np.zeros(4))
    p.step(500)
    ahead = []
    for k in range(1, 101):  # 1 s in 10 ms ticks
        scale = 0.5 - 0.5 * math.cos(math.pi * k / 100)
        p.command(psi, sign * 0.6 * scale * np.hypot(W[:, 0], W[:, 1]) / R)
        p.step(5)
        wheels = twist_from_wheels(params, p.steer_angles_rad(), p.wheel_speeds_rad_s())[2]
        ahead.append(float(p.base_state().angular_body_rad_s[2] - wheels))
    assert p.base_state().angular_body_rad_s[2] > 0.5  # it did turn
    assert np.mean(ahead) < 0.01  # on average over the ramp: the contact jitters either way


def test_on_a_straight_ramp_the_chassis_moves_with_its_wheels(flat):
    """Driving straight, ramped to 0.5 m/s and held: the body's speed is the wheels' rim
    speed (rolling), to under 1 mm/s RMS. Under implicitfast it was 5 mm/s, the chassis
    running ahead of its rims in the ramp and behind them after (docs/sim.md)."""
    p = MarioPhysics(flat)
    _settle(p)
    gap = []
    for k in range(1, 301):  # 3 s in 10 ms ticks: 1 s raised-cosine ramp, then steady
        scale = 0.5 - 0.5 * math.cos(math.pi * min(k, 100) / 100)
        p.command(np.zeros(4), np.full(4, 0.5 * scale / R))
        p.step(5)
        gap.append(p.base_state().linear_body_m_s[0] - R * p.wheel_speeds_rad_s().mean())
    assert p.base_state().linear_body_m_s[0] == pytest.approx(0.5, rel=0.02)  # it did drive
    assert math.sqrt(np.mean(np.square(gap))) < 1e-3


def test_a_wheel_in_the_air_settles_on_its_command(flat):
    """Lifted clear of the ground, a wheel spun up to 10 rad/s holds it without chattering:
    the speed loop is explicit, so its gain must stay under 2·I/h (a gain of 5 on this
    wheel's 0.004 kg m² limit-cycles by ±0.3 rad/s at the motor's torque limit)."""
    p = MarioPhysics(flat)
    p.model.opt.gravity[:] = 0.0
    p.data.qpos[2] += 0.5  # the free joint's z: half a metre up
    mujoco.mj_forward(p.model, p.data)
    p.command(np.zeros(4), np.full(4, 10.0))
    p.step(400)
    speeds = []
    for _ in range(50):
        p.step(1)
        speeds.append(p.wheel_speeds_rad_s())
    speeds = np.array(speeds)
    assert np.all(np.abs(speeds.mean(axis=0) - 10.0) < 0.1)
    assert np.ptp(speeds, axis=0).max() < 0.01


def test_non_finite_commands_are_held_safe(flat):
    p = MarioPhysics(flat)
    _settle(p)
    p.command(np.array([np.nan, 0, 0, 0]), np.array([np.inf, np.nan, 0, 0]))
    p.step(100)
    assert np.all(np.isfinite(p.data.ctrl))
    assert np.all(np.abs(p.wheel_speeds_rad_s()) < 0.5)
