"""Field conditions: the height field is the generator's ground, seeds reproduce the world
and the robot, mud slips more than dry grass, and ``ideal`` is the twin as it was."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mario_description.worlds import DRY_GRASS, MUD, make_world
from mario_sim import conditions as cnd
from mario_sim.errors import SimConfigError
from mario_sim.model_builder import build_mjcf
from mario_sim.physics import MarioPhysics
from mario_sim.twin import Twin, TwinParams

R = 0.0825


@pytest.fixture(scope="module")
def field_orchard():
    return make_world("orchard", 3, cnd.resolve("field").terrain(), row_length_m=20.0)


def _ray_height(p: MarioPhysics, x: float, y: float) -> float:
    """Height of the collision ground at (x, y): a ray cast down, seeing only group 3."""
    import mujoco  # after mario_sim.physics: it picks the headless GL platform first

    groups = np.zeros(6, dtype=np.uint8)
    groups[3] = 1  # the collision height field (the visual copy is in group 0)
    geom = np.zeros(1, dtype=np.int32)
    top = 5.0
    d = mujoco.mj_ray(p.model, p.data, np.array([x, y, top]), np.array([0.0, 0.0, -1.0]),
                      groups, 1, -1, geom)
    assert p.model.geom(int(geom[0])).name == "ground"
    return top - d


def test_height_field_under_the_wheels_is_the_generators_ground(field_orchard):
    p = MarioPhysics(field_orchard)
    t = field_orchard.terrain
    rng = np.random.default_rng(7)
    # away from the robot at the origin (it is in group 3 too), inside the ground
    xs, ys = rng.uniform(2.0, 25.0, 150), rng.uniform(-6.0, 6.0, 150)
    probe = np.array([_ray_height(p, x, y) for x, y in zip(xs, ys, strict=True)])
    # at grid nodes the ray must land on the generator's height (float32 storage)
    c = np.round((xs - t.x0_m) / t.grid_m)
    r = np.round((ys - t.y0_m) / t.grid_m)
    xn, yn = t.x0_m + c * t.grid_m, t.y0_m + r * t.grid_m
    nodes = np.array([_ray_height(p, x, y) for x, y in zip(xn, yn, strict=True)])
    np.testing.assert_allclose(nodes, t.height_at(xn, yn), atol=1e-4)
    # between nodes MuJoCo interpolates on two triangles per cell: it differs from the
    # bilinear surface of the four corners by at most half the cell's twist
    assert np.ptp(t.heights_m) > 0.05  # there is relief to find
    fc, fr = (xs - t.x0_m) / t.grid_m, (ys - t.y0_m) / t.grid_m
    c0, r0 = np.floor(fc).astype(int), np.floor(fr).astype(int)
    u, v = fc - c0, fr - r0
    h = t.heights_m
    h00, h01, h10, h11 = h[r0, c0], h[r0, c0 + 1], h[r0 + 1, c0], h[r0 + 1, c0 + 1]
    bilinear = (h00 * (1 - u) * (1 - v) + h01 * u * (1 - v) + h10 * (1 - u) * v + h11 * u * v)
    twist = np.abs(h00 - h01 - h10 + h11)
    assert np.all(np.abs(probe - bilinear) <= twist / 2 + 2e-4)
    # and the grid is fine enough that the generator's own sum is within 5 mm everywhere
    np.testing.assert_allclose(probe, t.height_at(xs, ys), atol=5e-3)


def test_the_robot_pitches_and_rolls_on_rough_ground_from_contact(field_orchard):
    p = MarioPhysics(field_orchard)
    p.command(np.zeros(4), np.zeros(4))
    p.step(250)
    p.command(np.zeros(4), np.full(4, 0.5 / R))
    roll_pitch = []
    for _ in range(300):  # 3 s at 0.5 m/s
        p.step(5)
        w, x, y, z = p.base_state().quat_wxyz
        roll_pitch.append((math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
                           math.asin(2 * (w * y - z * x))))
    rp = np.array(roll_pitch)
    assert np.ptp(rp[:, 0]) > math.radians(0.3)
    assert np.ptp(rp[:, 1]) > math.radians(0.3)
    assert all(w.number == 0 for w in p.data.warning)  # stable contact at 500 Hz
    assert p.base_state().position_m[0] > 1.2  # and it drove on


def test_same_seed_same_ground_friction_and_robot_other_seed_other():
    c = cnd.resolve("field")
    a, b = (make_world("orchard", 5, c.terrain(), row_length_m=20.0).terrain for _ in range(2))
    other = make_world("orchard", 6, c.terrain(), row_length_m=20.0).terrain
    np.testing.assert_array_equal(a.heights_m, b.heights_m)
    np.testing.assert_array_equal(a.mu, b.mu)
    assert not np.allclose(a.heights_m, other.heights_m)
    assert not np.array_equal(a.surface, other.surface)
    ia, ib, io = (cnd.draw_imperfections(c, s) for s in (5, 5, 6))
    np.testing.assert_array_equal(ia.wheel_radius_scale, ib.wheel_radius_scale)
    np.testing.assert_array_equal(ia.steer_zero_offset_rad, ib.steer_zero_offset_rad)
    assert not np.allclose(ia.wheel_radius_scale, io.wheel_radius_scale)
    # the bounds hold
    assert np.all(np.abs(ia.wheel_radius_scale - 1) <= c.wheel_radius_error_max_frac)
    assert np.all(np.abs(ia.steer_zero_offset_rad)
                  <= math.radians(c.servo_zero_offset_max_deg))


def test_friction_map_covers_the_preset_fractions_inside_documented_ranges():
    c = cnd.resolve("field")
    t = make_world("orchard", 1, c.terrain(), row_length_m=40.0).terrain
    for label, frac, lo, hi in ((MUD, c.mud_fraction, c.mu_mud_min, c.mu_mud_max),
                                (DRY_GRASS, 1 - c.mud_fraction - c.wet_fraction,
                                 c.mu_dry_min, c.mu_dry_max)):
        sel = t.surface == label
        assert sel.mean() == pytest.approx(frac, abs=0.01)
        assert lo <= t.mu[sel].min() and t.mu[sel].max() <= hi


def _spot(t, label: int) -> tuple[float, float]:
    """A point whose 1 m square is all ``label`` (the robot fits inside)."""
    n = round(1.0 / t.friction_cell_m)
    s = (t.surface == label).astype(int)
    win = np.lib.stride_tricks.sliding_window_view(s, (n, n)).sum(axis=(2, 3))
    r, c = np.argwhere(win == n * n)[len(np.argwhere(win == n * n)) // 2]
    return (t.x0_m + (c + n / 2) * t.friction_cell_m, t.y0_m + (r + n / 2) * t.friction_cell_m)


def test_a_wheel_on_mud_slips_more_than_on_dry_grass_under_the_same_torque():
    # flat ground with patches only, so slope and bumps play no part
    c = cnd.resolve("field", {"bump_rms_m": 0, "rut_depth_m": 0, "ridge_height_m": 0,
                              "cross_slope_rad": 0, "mud_fraction": 0.3})
    world = make_world("flat", 2, c.terrain())
    slip = {}
    for label in (MUD, DRY_GRASS):
        x, y = _spot(world.terrain, label)
        p = MarioPhysics(world, spawn_xy_yaw=(x, y, 0.0))
        p.command(np.zeros(4), np.zeros(4))
        p.step(250)
        mu = p.wheel_friction()
        assert np.all(world.terrain.surface_at(*p.wheel_ground_xy_m().T) == label)
        p.command(np.zeros(4), np.full(4, 15.0))  # full speed: the motors' 1 N m limit pulls
        p.step(150)  # 0.3 s
        rim = p.wheel_speeds_rad_s().mean() * R
        body = p.base_state().linear_body_m_s[0]
        slip[label] = (rim - body) / rim
        assert 0 < mu.max() < 0.9
    assert slip[MUD] > slip[DRY_GRASS] + 0.1
    assert slip[MUD] > 0.2


def test_ideal_is_the_twin_as_it_was():
    twin = Twin(TwinParams(world="flat"))
    xml, _ = build_mjcf(twin.world)
    assert 'type="plane"' in xml and "hfield" not in xml
    assert "priority" not in xml and "dyntype" not in xml
    m = twin.physics.model
    np.testing.assert_allclose(m.geom_friction[twin.physics._wheel_geoms, 0], 0.9)
    assert twin.magnetic is None and twin.world.terrain is None
    twin.command(np.full(4, 0.3), np.full(4, 4.0))
    for _ in range(50):
        twin.tick()
    np.testing.assert_array_equal(twin.physics.servo_angles_rad(),
                                  twin.physics.steer_angles_rad())
    twin.close()


def test_every_preset_field_can_be_overridden_by_name_and_typos_are_refused():
    p = TwinParams.from_mapping({"conditions": "field", "rut_depth_m": 0.1,
                                 "mud_fraction": float("nan")})
    c = p.field_conditions()
    assert c.rut_depth_m == 0.1
    assert c.mud_fraction == cnd.PRESET_CHANGES["field"]["mud_fraction"]  # NaN: preset's
    for name in cnd.CONDITION_FIELDS:
        value = getattr(cnd.Conditions(), name) + 0.01
        assert getattr(cnd.resolve("ideal", {name: value}), name) == value
    with pytest.raises(SimConfigError, match="unknown twin parameters"):
        TwinParams.from_mapping({"rut_depht_m": 0.1})
    with pytest.raises(SimConfigError, match="unknown conditions"):
        TwinParams(conditions="swamp")
    with pytest.raises(SimConfigError, match="mud"):
        cnd.resolve("field", {"mu_mud_min": 0.5, "mu_mud_max": 0.2})


def test_imperfect_robot_reports_servo_not_wheel_angles():
    c = replace(cnd.resolve("ideal"), servo_zero_offset_max_deg=1.0)
    imp = cnd.draw_imperfections(c, 0)
    p = MarioPhysics(make_world("flat"), steer_zero_offset_rad=imp.steer_zero_offset_rad,
                     steer_backlash_rad=math.radians(0.325))
    p.command(np.full(4, 0.2), np.zeros(4))
    p.step(300)
    # the servos read their command; the wheels sit at command + zero offset
    np.testing.assert_allclose(p.servo_angles_rad(), 0.2, atol=math.radians(0.3))
    np.testing.assert_allclose(p.steer_angles_rad(), 0.2 + imp.steer_zero_offset_rad,
                               atol=math.radians(0.3))


def test_rough_ground_shakes_the_imu_through_the_chassis():
    spread = {}
    for name in ("ideal", "field"):
        world = make_world("orchard", 3, cnd.resolve(name).terrain(), row_length_m=20.0)
        p = MarioPhysics(world)
        p.command(np.zeros(4), np.zeros(4))
        p.step(250)
        p.command(np.zeros(4), np.full(4, 0.5 / R))
        p.step(250)
        az = []
        for _ in range(200):  # 2 s at 0.5 m/s, sampled at 100 Hz
            p.step(5)
            az.append(p.imu_accel_m_s2()[2])
        spread[name] = float(np.std(az))
    assert spread["field"] > 5 * spread["ideal"]
    assert spread["field"] > 0.1  # m/s², vibration a real IMU would feel


def test_ahrs_heading_wanders_near_the_steel_posts_of_the_rows():
    twin = Twin(TwinParams(world="orchard", conditions="field", row_length_m=40.0))
    mag = twin.magnetic
    assert mag is not None and len(mag.posts_xy_m) > 4
    # along the alley centre, 1.5 m from the rows: at most (1/1.5)³ of 3 deg per post
    # (0.9 deg), less where the two facing posts' errors have opposite signs
    errs = np.degrees([mag.heading_error_rad(np.array([x, 0.0])) for x in np.arange(0, 40, 0.1)])
    assert 0.05 < np.abs(errs).max() < 2 * 0.9
    assert np.ptp(errs) > 0.05  # it wanders as the robot passes the posts
    # right next to a post it reaches the documented magnitude
    post = mag.posts_xy_m[0]
    near = abs(math.degrees(mag.heading_error_rad(post + np.array([0.0, 1.0]))))
    assert 1.0 < near < 2 * cnd.resolve("field").magnetic_heading_error_deg
    twin.close()


def test_commands_reach_the_motors_after_the_serial_latency():
    delay = cnd.resolve("field").command_delay_s
    twin = Twin(TwinParams(world="flat", conditions="field"))
    for _ in range(100):
        twin.tick()
    t0 = twin.time_s
    twin.command(np.zeros(4), np.full(4, 6.0))
    started = None
    while twin.time_s < t0 + 2 * delay + 0.1:
        twin.tick()
        if started is None and np.abs(twin.physics.wheel_speeds_rad_s()).max() > 0.2:
            started = twin.time_s - t0
    assert started is not None and delay <= started < delay + 0.06
    twin.close()


def test_ideal_ground_is_terrain_params_defaults_and_names_match() -> None:
    """Conditions carries TerrainParams' fields by name; a field added to one and not the
    other, or a default that drifts, would make `ideal` a different ground."""
    from dataclasses import fields

    from mario_description.worlds import TerrainParams

    terrain_names = {f.name for f in fields(TerrainParams)}
    assert terrain_names <= set(cnd.CONDITION_FIELDS)
    assert cnd.Conditions().terrain() == TerrainParams()
    assert cnd.resolve("field").terrain().bump_rms_m == cnd.PRESET_CHANGES["field"]["bump_rms_m"]


def test_twin_parameters_take_yaml_integers_for_floats_and_refuse_wrong_types():
    """The node declares with dynamic typing; from_mapping gives each value its field's type."""
    p = TwinParams.from_mapping({"camera_latency_s": 0, "real_time_factor": 1, "seed": 3.0,
                                 "quantise_encoders": False, "world": "orchard"})
    assert isinstance(p.camera_latency_s, float) and p.camera_latency_s == 0.0
    assert isinstance(p.real_time_factor, float) and p.real_time_factor == 1.0
    assert isinstance(p.seed, int) and p.seed == 3
    for name, bad in (("seed", 2.5), ("seed", "3"), ("camera_latency_s", "0"),
                      ("camera_latency_s", True), ("quantise_encoders", 1), ("world", 3)):
        with pytest.raises(SimConfigError, match=f"twin parameter {name} must be a"):
            TwinParams.from_mapping({name: bad})
