"""robot_localization's test1.bag (a Husky with a real /fix) through navsat + EKF, offline.

The EKF is the peer's own bag-1 file; GPS adds /odometry/gps (x, y, gate 4 sigma). The
heading of the datum comes from the filter's yaw (use_odometry_yaw) plus a yaw_offset that
aligns the first 60 s of the GPS-free track with the GPS course (the bag's IMU reads
magnetic heading in its own convention: no declination or offset is recorded with it).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mario_fusion.config import load_params_file, parse_params
from mario_fusion.navsat import NavsatConfig
from mario_fusion.navsat_offline import (
    heading_offset_rad,
    records_and_fixes_from_bag,
    run_filter_with_gps,
    track_vs_fixes,
)

_BAG1_IMU_MOUNT = [0.0, -0.3, 0.52, 1.570796327, 0.0, -1.570796327]


@pytest.mark.slow
def test_bag1_with_gps_stays_on_the_fixes(shared_data: Path) -> None:
    folder = shared_data / "robot_localization"
    if not (folder / "test1.bag").is_file():
        pytest.skip(f"{folder / 'test1.bag'} absent")
    params = load_params_file(folder / "test_ekf_localization_node_bag1.yaml",
                              "test_ekf_localization_node_bag1_ekf")
    params["static_transforms"] = {"imu_link": _BAG1_IMU_MOUNT}
    base = parse_params(params)
    nav = NavsatConfig(use_odometry_yaw=True, delay_s=3.0, zero_altitude=True)
    t0, s0, fixes0, _ = run_filter_with_gps(
        base, nav, records_and_fixes_from_bag(folder / "test1.bag", base, "/fix"), None)
    offset = heading_offset_rad(t0, s0, fixes0)
    params.update({"odom1": "/odometry/gps", "odom1_config": [True, True] + [False] * 13,
                   "odom1_pose_rejection_threshold": 4.0, "odom1_queue_size": 10})
    with_gps = parse_params(params)
    nav = NavsatConfig(use_odometry_yaw=True, delay_s=3.0, zero_altitude=True,
                       yaw_offset_rad=offset)
    t1, s1, fixes1, info = run_filter_with_gps(
        with_gps, nav, records_and_fixes_from_bag(folder / "test1.bag", with_gps, "/fix"),
        "odom1")
    assert info["refused"] == {} and len(fixes1) > 900
    fused = track_vs_fixes(t1, s1, fixes1)
    # The fixes are single-point (sigma 0.8-1.1 m): the fused track stays within them ...
    assert fused["rms_m"] < 1.2 and fused["final_m"] < 2.0, fused
    # ... where the GPS-free EKF (the peer's regression reference) drifts tens of metres off
    # the GPS over the 357 m drive, even after the best rigid alignment.
    # (The datum is taken before any fix is fused, so both runs share it and its fixes.)
    alone = track_vs_fixes(t0, s0, fixes1)
    assert alone["aligned_rms_m"] > 10 * fused["aligned_rms_m"], (alone, fused)
    expected = json.loads((folder / "expected_outcomes.json").read_text())["tests"]["ekf_bag1"]
    assert np.linalg.norm(s0[-1, :3] - expected["final"]) < expected["tolerance"]
