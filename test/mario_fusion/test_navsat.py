"""navsat_transform's core against robot_localization's own conversion vectors and cases."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pyproj
import pytest

from mario_fusion.errors import FusionConfigError, MeasurementError
from mario_fusion.navsat import (
    COVARIANCE_TYPE_DIAGONAL_KNOWN,
    COVARIANCE_TYPE_UNKNOWN,
    STATUS_GBAS_FIX,
    STATUS_NO_FIX,
    GpsFix,
    NavsatConfig,
    NavsatTransform,
    check_fix,
    ll_to_utm,
    parse_navsat_params,
    utm_to_ll,
)

_GEOD = pyproj.Geod(ellps="WGS84")


def _fix(lat: float, lon: float, alt: float = 0.0, t: float = 0.0, std: float = 0.02,
         status: int = STATUS_GBAS_FIX, cov_type: int = COVARIANCE_TYPE_DIAGONAL_KNOWN) -> GpsFix:
    return GpsFix(t, status, lat, lon, alt, np.diag([std**2, std**2, (2 * std) ** 2]), cov_type)


def _vectors(shared_data: Path) -> dict:
    path = shared_data / "navsat" / "conversion_vectors.json"
    if not path.is_file():
        pytest.skip(f"{path} absent")
    return json.loads(path.read_text())


def test_robot_localization_conversion_vectors(shared_data: Path) -> None:
    for case in _vectors(shared_data)["cases"]:
        utm = ll_to_utm(case["lat"], case["lon"])
        assert utm.northing_m == pytest.approx(case["utm_northing"], abs=0.01)
        assert utm.easting_m == pytest.approx(case["utm_easting"], abs=0.01)
        assert utm.zone == case["utm_zone"]
        assert utm.gamma_deg == pytest.approx(case["gamma_deg"], abs=0.01)
        lat, lon = utm_to_ll(case["utm_northing"], case["utm_easting"], case["utm_zone"])
        assert lat == pytest.approx(case["lat"], abs=1e-5)
        assert lon == pytest.approx(case["lon"], abs=1e-5)


@pytest.mark.parametrize("local", [False, True])
def test_zone_crossing_does_not_jump(shared_data: Path, local: bool) -> None:
    """robot_localization's case: datum (1, 4); points at lat 10, lon 4.5, 5.5, 6.5 (6.5 is in
    zone 32, the datum in 31): the map-frame distances stay what the ground says."""
    _vectors(shared_data)
    assert ll_to_utm(10.0, 6.5).zone.startswith("32") and ll_to_utm(1.0, 4.0).zone == "31N"
    nav = NavsatTransform(NavsatConfig(use_local_cartesian=local))
    nav.set_datum(_fix(1.0, 4.0), 0.0, np.zeros(3), 0.0)
    pts = [nav.to_world(_fix(10.0, lon), 0.0).position_m[:2] for lon in (4.5, 5.5, 6.5)]
    d01, d12, d02 = (float(np.linalg.norm(pts[j] - pts[i])) for i, j in ((0, 1), (1, 2), (0, 2)))
    assert d01 < 120e3 and d12 < 120e3 and d02 < 240e3  # robot_localization's bounds
    # ... and tighter: the steps across the boundary match the ellipsoid's distance (UTM's
    # scale error 3.5 degrees off the central meridian is about 0.2 %).
    for (a, b), d in (((4.5, 5.5), d01), ((5.5, 6.5), d12)):
        truth = _GEOD.inv(a, 10.0, b, 10.0)[2]
        assert d == pytest.approx(truth, rel=2e-3 if not local else 2e-2)
    assert d12 == pytest.approx(d01, rel=3e-3 if not local else 3e-2)


def test_datum_from_first_fix_heading_and_antenna_offset() -> None:
    """The robot at world (2, 1) facing world +y (yaw 90 deg) while its true heading is north:
    the world frame is ENU rotated by 0; a fix 10 m north is 10 m along world +y; the antenna
    0.3 m ahead of base_link is removed along the heading."""
    cfg = NavsatConfig(antenna_offset_m=(0.3, 0.0, 0.0), use_local_cartesian=True)
    nav = NavsatTransform(cfg)
    lat0, lon0 = 55.944904, -3.186693
    # Antenna 0.3 m north of the robot origin (robot faces north).
    alon, alat, _ = _GEOD.fwd(lon0, lat0, 0.0, 0.3)
    nav.set_datum(_fix(alat, alon), math.pi / 2, np.array([2.0, 1.0, 0.0]), math.pi / 2)
    assert nav.to_world(_fix(alat, alon), math.pi / 2).position_m[:2] == pytest.approx(
        [2.0, 1.0], abs=1e-6)
    lon1, lat1, _ = _GEOD.fwd(alon, alat, 0.0, 10.0)
    p = nav.to_world(_fix(lat1, lon1), math.pi / 2).position_m
    assert p[:2] == pytest.approx([2.0, 11.0], abs=1e-3)
    # Turned to face east (world yaw 0): the antenna is 0.3 m east of the origin now.
    lon2, lat2, _ = _GEOD.fwd(lon0, lat0, 90.0, 0.3)
    assert nav.to_world(_fix(lat2, lon2), 0.0).position_m[:2] == pytest.approx([2.0, 1.0],
                                                                               abs=1e-3)
    # Back to lat/lon (/gps/filtered).
    lat, lon, _ = nav.to_geodetic(np.array([2.0, 11.0, 0.0]))
    assert _GEOD.inv(lon, lat, lon1, lat1)[2] < 0.31  # the antenna is 0.3 m ahead


def test_utm_world_frame_includes_grid_convergence() -> None:
    """At 51.4 N 5.5 E (gamma 1.95 deg) a true-north step is along world +y when the robot's
    world yaw equals its true heading: UTM's grid rotation is compensated."""
    nav = NavsatTransform(NavsatConfig())
    lat0, lon0 = 51.423964, 5.494271
    nav.set_datum(_fix(lat0, lon0), 0.0, np.zeros(3), 0.0)
    lon1, lat1, _ = _GEOD.fwd(lon0, lat0, 0.0, 100.0)
    p = nav.to_world(_fix(lat1, lon1), 0.0).position_m
    assert p[0] == pytest.approx(0.0, abs=0.05) and p[1] == pytest.approx(100.0, rel=1e-3)


def test_datum_parameter_sets_world_origin_and_heading() -> None:
    cfg = parse_navsat_params({"datum": [55.944904, -3.186693, math.pi / 2],
                               "wait_for_datum": True})
    nav = NavsatTransform(cfg)
    nav.set_datum_from_parameter(0.0)
    lon1, lat1, _ = _GEOD.fwd(-3.186693, 55.944904, 0.0, 5.0)  # 5 m north = world +x
    assert nav.to_world(_fix(lat1, lon1), 0.0).position_m[:2] == pytest.approx([5.0, 0.0],
                                                                                abs=0.01)


@pytest.mark.parametrize(("fix", "reason"), [
    (_fix(float("nan"), 5.0), "nan"),
    (_fix(51.0, 5.0, status=STATUS_NO_FIX), "no_fix"),
    (_fix(51.0, 5.0, std=0.0), "no_covariance"),
    (_fix(51.0, 5.0, cov_type=COVARIANCE_TYPE_UNKNOWN), "no_covariance"),
])
def test_bad_fixes_are_refused_with_reason(fix: GpsFix, reason: str) -> None:
    with pytest.raises(MeasurementError) as err:
        check_fix(fix)
    assert err.value.reason == reason
    nav = NavsatTransform(NavsatConfig())
    nav.set_datum(_fix(51.0, 5.0), 0.0, np.zeros(3), 0.0)
    with pytest.raises(MeasurementError):
        nav.to_world(fix, 0.0)


def test_peer_parameter_files_parse_and_unknown_names_are_refused(shared_data: Path) -> None:
    import yaml

    folder = shared_data / "navsat"
    doc = yaml.safe_load((folder / "navsat_transform.yaml").read_text())
    cfg = parse_navsat_params(doc["navsat_transform_node"]["ros__parameters"])
    assert cfg.delay_s == 3.0 and cfg.datum == (55.944904, -3.186693, 0.0)
    dual = yaml.safe_load((folder / "dual_ekf_navsat_example.yaml").read_text())
    cfg = parse_navsat_params(dual["navsat_transform"]["ros__parameters"])
    assert cfg.yaw_offset_rad == pytest.approx(math.pi / 2) and cfg.publish_filtered_gps
    assert cfg.broadcast_cartesian_transform
    with pytest.raises(FusionConfigError, match="magnetic_declination_radian"):
        parse_navsat_params({"magnetic_declination_radian": 0.04})
    with pytest.raises(FusionConfigError, match="datum"):
        parse_navsat_params({"wait_for_datum": True})


def test_max_horizontal_std_refuses_float_but_not_the_datum_parameter() -> None:
    cfg = NavsatConfig(max_horizontal_std_m=0.1, datum=(51.0, 5.0, 0.0), wait_for_datum=True)
    nav = NavsatTransform(cfg)
    nav.set_datum_from_parameter(0.0)
    assert nav.to_world(_fix(51.0, 5.0, std=0.02), 0.0).position_m[:2] == pytest.approx(
        [0.0, 0.0], abs=1e-6)
    with pytest.raises(MeasurementError) as err:
        nav.to_world(_fix(51.0, 5.0, std=0.5), 0.0)
    assert err.value.reason == "too_uncertain"


@pytest.mark.slow
def test_node_refuses_unknown_parameters(ros_domain: int) -> None:
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-m", "mario_fusion.navsat_node", "--ros-args", "-p",
         "magnetic_declination_radian:=0.04"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "unknown navsat_transform parameters ['magnetic_declination_radian']" in proc.stderr


@pytest.mark.slow
def test_node_in_lockstep_answers_every_fix_as_it_arrives(ros_domain: int, tmp_path: Path,
                                                          dds_driver) -> None:
    """lockstep: each fix, used or not, is answered on navsat/status with its stamp, and a
    used one reaches odometry/gps at once (the timer is too slow to have published it)."""
    import subprocess
    import sys
    import time

    from diagnostic_msgs.msg import DiagnosticStatus
    from nav_msgs.msg import Odometry
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import NavSatFix

    from mario_tools.ros_env import graph_env

    log = tmp_path / "navsat.log"
    proc = subprocess.Popen(
        [sys.executable, "-m", "mario_fusion.navsat_node", "--ros-args",
         "-p", "lockstep:=true", "-p", "frequency:=0.01", "-p", "max_horizontal_std:=0.1",
         "-p", "wait_for_datum:=true", "-p", "datum:=[53.0, 8.0, 0.0]"],
        env=graph_env(ros_domain), stdout=log.open("w"), stderr=subprocess.STDOUT)
    node, executor = dds_driver
    try:
        pub = node.create_publisher(NavSatFix, "/gps/fix", qos_profile_sensor_data)
        statuses: list[DiagnosticStatus] = []
        odoms: list[Odometry] = []
        status_sub = node.create_subscription(DiagnosticStatus, "/navsat/status",
                                              statuses.append, 10)
        node.create_subscription(Odometry, "/odometry/gps", odoms.append, 10)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and (pub.get_subscription_count() == 0
                                               or status_sub.get_publisher_count() == 0):
            assert proc.poll() is None, log.read_text()
            executor.spin_once(timeout_sec=0.1)
        time.sleep(0.5)  # let the node's reader match this writer too
        sent = []
        for k, (status, std) in enumerate([(2, 0.015), (-1, 0.015), (2, 0.5), (2, 0.015)]):
            fix = NavSatFix()
            fix.header.stamp.sec, fix.header.stamp.nanosec = 100 + k, 0
            fix.header.frame_id = "base_link"
            fix.status.status = status
            fix.latitude, fix.longitude = (53.0 + 1e-5 * k, 8.0) if status >= 0 else (
                math.nan, math.nan)
            fix.position_covariance = [std ** 2, 0, 0, 0, std ** 2, 0, 0, 0, 4 * std ** 2]
            fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
            pub.publish(fix)
            sent.append((100 + k) * 1_000_000_000)
            end = time.monotonic() + 5
            while time.monotonic() < end and len(statuses) <= k:
                executor.spin_once(timeout_sec=0.05)
        for _ in range(10):
            executor.spin_once(timeout_sec=0.05)
    finally:
        proc.send_signal(2)
        proc.wait(timeout=10)
    answers = [{kv.key: kv.value for kv in s.values} for s in statuses]
    assert [int(a["stamp_ns"]) for a in answers] == sent, log.read_text()
    assert [a["used"] for a in answers] == ["true", "false", "false", "true"]
    assert answers[1]["reason"] and answers[2]["reason"] == "too_uncertain"
    assert [o.header.stamp.sec for o in odoms] == [100, 103]
    assert odoms[1].pose.pose.position.y == pytest.approx(3 * 1e-5 * 111_250, rel=0.01)
