"""robot_localization's own regression: replay its bags, final position within its tolerances.

The peer's test (test_localization_node_bag_pose_tester.cpp) plays the bag with sim time
and checks the last /odometry/filtered position against expected_outcomes.json. We replay
the same messages through the offline runner (the node's filter core) with the peer's own
parameter files, unedited except for the IMU mount of bag 1, which the peer publishes with
tf (ROS 1 ``static_transform_publisher 0 -0.3 0.52 -1.570796327 0 1.570796327`` =
x y z yaw pitch roll) and we pass as ``static_transforms.imu_link`` = x y z roll pitch yaw.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mario_fusion.bag_records import records_from_bag
from mario_fusion.config import load_params_file, parse_params
from mario_fusion.fusion import FusionCore
from mario_fusion.offline import run_filter

# ROS 1 argument order is x y z yaw pitch roll; ours is x y z roll pitch yaw.
_BAG1_IMU_MOUNT = [0.0, -0.3, 0.52, 1.570796327, 0.0, -1.570796327]


def _peer(shared_data: Path) -> Path:
    folder = shared_data / "robot_localization"
    if not (folder / "expected_outcomes.json").is_file():
        pytest.skip(f"robot_localization bags absent from {folder}")
    return folder


@pytest.mark.slow
@pytest.mark.parametrize(("case", "bag", "yaml_name", "node", "extra"), [
    ("ekf_bag1", "test1.bag", "test_ekf_localization_node_bag1.yaml",
     "test_ekf_localization_node_bag1_ekf", {"static_transforms": {"imu_link": _BAG1_IMU_MOUNT}}),
    ("ekf_bag2", "test2.bag", "test_ekf_localization_node_bag2.yaml",
     "test_ekf_localization_node_bag2_ekf", {}),
    # The UKF (filter_type: ukf, alpha 0.001 kappa 0 beta 2) on filterpy, same files.
    ("ukf_bag1", "test1.bag", "test_ukf_localization_node_bag1.yaml",
     "test_ukf_localization_node_bag1_ukf", {"static_transforms": {"imu_link": _BAG1_IMU_MOUNT}}),
    ("ukf_bag2", "test2.bag", "test_ukf_localization_node_bag2.yaml",
     "test_ukf_localization_node_bag2_ukf", {}),
])
def test_final_position_within_peer_tolerance(shared_data: Path, case: str, bag: str,
                                              yaml_name: str, node: str, extra: dict) -> None:
    folder = _peer(shared_data)
    expected = json.loads((folder / "expected_outcomes.json").read_text())["tests"][case]
    params = load_params_file(folder / yaml_name, node)
    params.update(extra)
    config = parse_params(params)
    assert config.unknown_parameters == ()  # the peer's file is understood as written
    assert config.filter_type == case[:3]
    core = FusionCore(config)
    times, states, covs = run_filter(config, records_from_bag(folder / bag, config), core)
    final = states[-1, :3]
    error = float(np.linalg.norm(final - np.array(expected["final"])))
    assert error < expected["tolerance"], (case, final, expected["final"], error)
    # Sampled like the node: at `frequency` over the bag's duration, stamps never decrease.
    duration = times[-1] - times[0]
    assert len(times) == pytest.approx(duration * config.frequency_hz, rel=0.05)
    assert np.all(np.diff(times) >= 0)
    assert core.stats.invalid == {}
    # Covariances stay symmetric positive definite all the way.
    last = covs[-1]
    np.testing.assert_allclose(last, last.T, atol=1e-12)
    assert np.linalg.eigvalsh(last).min() > 0


def test_bag2_z_noise_discrepancy_is_within_tolerance_either_way(shared_data: Path) -> None:
    """ROS 1's .test file has z process noise 0.4 where the ROS 2 yaml has 0.04: both pass."""
    folder = _peer(shared_data)
    expected = json.loads((folder / "expected_outcomes.json").read_text())["tests"]["ekf_bag2"]
    params = load_params_file(folder / "test_ekf_localization_node_bag2.yaml",
                              "test_ekf_localization_node_bag2_ekf")
    q = list(params["process_noise_covariance"])
    assert q[2 * 15 + 2] == pytest.approx(0.04)
    q[2 * 15 + 2] = 0.4
    params["process_noise_covariance"] = q
    config = parse_params(params)
    _, states, _ = run_filter(config, records_from_bag(folder / "test2.bag", config))
    error = float(np.linalg.norm(states[-1, :3] - np.array(expected["final"])))
    assert error < expected["tolerance"]
