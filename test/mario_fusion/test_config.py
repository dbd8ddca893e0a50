"""Parameters: robot_localization names and defaults, unknown names reported, bad values quoted."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mario_fusion.config import SensorKind, load_params_file, parse_params
from mario_fusion.errors import FusionConfigError

CONFIG_DIR = Path(__file__).resolve().parents[2] / "mario_fusion" / "config"
_MASK_VX = [False] * 6 + [True] + [False] * 8


def test_defaults_are_robot_localizations() -> None:
    cfg = parse_params({})
    assert cfg.frequency_hz == 30.0
    assert cfg.sensor_timeout_s == pytest.approx(1 / 30)
    assert cfg.world_frame == "odom" and cfg.base_link_frame == "base_link"
    # filter_base.cpp reset(): the default process noise diagonal.
    assert np.diag(cfg.process_noise_matrix).tolist() == [
        0.05, 0.05, 0.06, 0.03, 0.03, 0.06, 0.025, 0.025, 0.04, 0.01, 0.01, 0.02, 0.01, 0.01,
        0.015]
    assert np.allclose(cfg.initial_covariance_matrix, np.eye(15) * 1e-9)
    assert cfg.gravitational_acceleration_mps2 == 9.80665


def test_sensor_parts_thresholds_and_mask_filtering() -> None:
    cfg = parse_params({
        "odom0": "/wheel/odom", "odom0_config": [True] * 15,
        "odom0_pose_rejection_threshold": 5, "odom0_twist_rejection_threshold": 2.5,
        "imu0": "/imu/data", "imu0_config": [True] * 15,
        "imu0_angular_velocity_rejection_threshold": 3,
        "imu0_linear_acceleration_rejection_threshold": 4,
        "imu0_remove_gravitational_acceleration": True,
        "pose0": "/vo/pose", "pose0_config": [True] * 15, "pose0_rejection_threshold": 7,
    })
    odom, imu, pose = cfg.sensor("odom0"), cfg.sensor("imu0"), cfg.sensor("pose0")
    assert odom.kind == SensorKind.ODOM and odom.mask == (True,) * 12 + (False,) * 3
    assert imu.mask == (False,) * 3 + (True,) * 3 + (False,) * 3 + (True,) * 6
    assert pose.mask == (True,) * 6 + (False,) * 9
    assert (odom.pose_rejection_threshold, odom.twist_rejection_threshold) == (5.0, 2.5)
    assert imu.twist_rejection_threshold == 3.0
    assert imu.linear_acceleration_rejection_threshold == 4.0
    assert imu.pose_rejection_threshold == math.inf
    assert pose.pose_rejection_threshold == 7.0
    assert imu.remove_gravitational_acceleration
    assert cfg.sensor_for_topic("imu/data") is imu
    assert any("does not carry" in w for w in cfg.warnings)


def test_unknown_names_are_reported_not_dropped() -> None:
    cfg = parse_params({"frequency": 10, "odom0": "/o", "odom0_config": _MASK_VX,
                        "odom0_differentail": True, "two_d_mod": True, "use_control": False})
    assert cfg.unknown_parameters == ("odom0_differentail", "two_d_mod")
    assert cfg.ignored_parameters == ("use_control",)


@pytest.mark.parametrize(("params", "quoted"), [
    ({"frequency": 0}, "0"),
    ({"frequency": "fast"}, "fast"),
    ({"odom0": "/o", "odom0_config": [True] * 6}, "6"),
    ({"odom0": "/o"}, "odom0_config"),
    ({"odom1": "/o", "odom1_config": _MASK_VX}, "odom0"),
    ({"process_noise_covariance": [0.1] * 10}, "10"),
    ({"two_d_mode": "maybe"}, "maybe"),
    ({"odom0": "/o", "odom0_config": _MASK_VX, "odom0_twist_rejection_threshold": -1}, "-1"),
    ({"static_transforms": {"imu_link": [0, 0, 0]}}, "imu_link"),
    ({"world_frame": "earth"}, "earth"),
])
def test_bad_values_raise_quoting_them(params: dict, quoted: str) -> None:
    with pytest.raises(FusionConfigError, match=quoted):
        parse_params(params)


def test_static_transforms_nested_or_dotted() -> None:
    a = parse_params({"static_transforms": {"imu_link": [0, -0.3, 0.52, 1.5, 0, -1.5]}})
    b = parse_params({"static_transforms.imu_link": [0, -0.3, 0.52, 1.5, 0, -1.5]})
    assert a.static_transforms == b.static_transforms
    assert a.static_transforms["imu_link"].translation_m == (0.0, -0.3, 0.52)


def test_peer_yaml_files_parse_with_no_unknown_names(shared_data: Path) -> None:
    folder = shared_data / "robot_localization"
    for name in ("test_ekf_localization_node_bag1.yaml", "test_ekf_localization_node_bag2.yaml"):
        node = name.removesuffix(".yaml").replace("test_ekf_localization_node_", "")
        params = load_params_file(folder / name, f"test_ekf_localization_node_{node}_ekf")
        # Without a node name, the one entry that has filter sources is picked (not *_pose).
        assert load_params_file(folder / name) == params
        with pytest.raises(FusionConfigError, match="no entry"):
            load_params_file(folder / name, "some_other_node")
        cfg = parse_params(params)
        assert cfg.unknown_parameters == ()
        assert {s.name for s in cfg.sensors} == {"odom0", "imu0"}
    ukf = parse_params(load_params_file(folder / "test_ukf_localization_node_bag1.yaml",
                                        "test_ukf_localization_node_bag1_ukf"))
    assert ukf.unknown_parameters == ()  # the UKF's names are known and used
    assert (ukf.filter_type, ukf.alpha, ukf.kappa, ukf.beta) == ("ukf", 0.001, 0.0, 2.0)
    with pytest.raises(FusionConfigError, match="filter_type"):
        parse_params({"filter_type": "pf"})


@pytest.mark.parametrize(("name", "sources"), [
    ("wo_imu.yaml", {"odom0": ("/wheel/odom", ["vx", "vy", "vyaw"]),
                     "imu0": ("/imu/data", ["yaw"])}),
    ("wo_imu_rl.yaml", {"odom0": ("/wheel/odom", ["vx", "vy", "vyaw"]),
                        "imu0": ("/imu/data", ["yaw"])}),
    ("wo_imu_gps.yaml", {"odom0": ("/wheel/odom", ["vx", "vy", "vyaw"]),
                         "imu0": ("/imu/data", ["yaw"]), "odom1": ("/odometry/gps", ["x", "y"])}),
    ("svo_wo_imu_gps.yaml", {"odom0": ("/vo/odom", ["x", "y", "z"]),
                             "odom1": ("/wheel/odom", ["x", "y"]),
                             "imu0": ("/imu/data", ["roll", "pitch", "yaw"]),
                             "odom2": ("/odometry/gps", ["x", "y"])}),
    ("svo_imu.yaml", {"odom0": ("/vo/odom", ["x", "y", "z"]),
                      "imu0": ("/imu/data", ["roll", "pitch", "yaw"])}),
    ("svo_wo_imu.yaml", {"odom0": ("/vo/odom", ["x", "y", "z"]),
                         "odom1": ("/wheel/odom", ["x", "y"]),
                         "imu0": ("/imu/data", ["roll", "pitch", "yaw"])}),
    ("svo_wo_imu_rl.yaml", {"odom0": ("/vo/odom", ["x", "y", "z"]),
                            "odom1": ("/wheel/odom", ["x", "y"]),
                            "imu0": ("/imu/data", ["roll", "pitch", "yaw"])}),
    ("svo_filtered.yaml", {"odom0": ("/vo/odom_corrected",
                                     ["x", "y", "z", "roll", "pitch", "yaw",
                                      "vx", "vy", "vz", "vroll", "vpitch", "vyaw"])}),
])
def test_thesis_configurations_table_8_1(name: str, sources: dict) -> None:
    names = ["x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz",
             "vroll", "vpitch", "vyaw", "ax", "ay", "az"]
    cfg = parse_params(load_params_file(CONFIG_DIR / name))
    assert cfg.unknown_parameters == () and cfg.ignored_parameters == ()
    got = {s.name: (s.topic, [names[i] for i, m in enumerate(s.mask) if m]) for s in cfg.sensors}
    assert got == sources
    assert cfg.two_d_mode == name.startswith("wo_imu")
    if name.startswith("svo_wo_imu"):  # VO and WO as motion, GPS (if any) the one absolute
        assert {s.name: s.differential for s in cfg.sensors if s.kind.value == "odom"} == {
            n: n != "odom2" for n in sources if n.startswith("odom")}
        assert cfg.sensor("imu0").relative
    if "imu0" in sources:  # the twin's IMU mount (DESIGN.md §1)
        assert cfg.static_transforms["imu_link"].translation_m == (-0.16, -0.05, 0.51)


@pytest.mark.parametrize(("name", "exact"), [
    ("wo_imu.yaml", "odom0"), ("wo_imu_gps.yaml", "odom0"), ("wo_imu_rl.yaml", None),
    ("wo_imu_heading_bias.yaml", None), ("svo_wo_imu.yaml", "odom1"),
    ("svo_wo_imu_rl.yaml", None), ("svo_wo_imu_gps.yaml", "odom1"),
])
def test_which_files_weigh_two_hypotheses_about_the_wheels(name: str, exact: str | None) -> None:
    """The shipped WO + IMU and SVO + WO + IMU files run the heading filter's bank on the
    wheels (docs/fusion.md, *Two hypotheses about the wheels*); the robot_localization-only
    files do not. The camera file with GPS also takes the GPS track (since 24 Dec)."""
    cfg = parse_params(load_params_file(CONFIG_DIR / name))
    hb = cfg.heading_bias
    assert (hb.exact_rate_source if hb is not None else None) == exact
    if exact is not None:
        wheels = next(r for r in hb.rate_sources if r.sensor == exact)
        assert cfg.sensor(exact).topic == "/wheel/odom" and wheels.turn_noise > 0.0
    if name == "svo_wo_imu_gps.yaml":  # VO's track, corrected by navsat's fixes
        assert hb is not None and hb.track_source == "odom0" and hb.fix_source == "odom2"
        assert cfg.sensor("odom0").topic == "/vo/odom"
        assert cfg.sensor("odom2").topic == "/odometry/gps"
