"""The shipped WO + IMU configuration is no worse than wheel odometry on real twin drives.

The repository's sample bags (bags/mixed: forward, crab, spot turn, arcs on the flat field;
bags/crab_vga: a crab square) replayed through wo_imu.yaml offline; 2-D RMSE against the
bag's /ground_truth/odom. Records are replayed at their stamps: the bag's receive times lag
the stamps by seconds under load (the recorder's delivery), which the node in the drive does
not see (the twin waits in lockstep).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mario_fusion.bag_records import at_stamps, records_from_bag
from mario_fusion.config import load_params_file, parse_params
from mario_fusion.offline import run_filter

REPO = Path(__file__).resolve().parents[2]


def _ground_truth_and_wo(bag: Path) -> tuple[np.ndarray, np.ndarray]:
    from rosbags.highlevel import AnyReader

    rows: dict[str, list] = {"/ground_truth/odom": [], "/wheel/odom": []}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic in rows]
        for conn, _, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, conn.msgtype)
            p = m.pose.pose.position
            rows[conn.topic].append((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                                     p.x, p.y))
    return np.array(rows["/ground_truth/odom"]), np.array(rows["/wheel/odom"])


def _rmse(gt: np.ndarray, t: np.ndarray, xy: np.ndarray) -> float:
    k = (t >= gt[0, 0]) & (t <= gt[-1, 0])
    e = np.hypot(xy[k, 0] - np.interp(t[k], gt[:, 0], gt[:, 1]),
                 xy[k, 1] - np.interp(t[k], gt[:, 0], gt[:, 2]))
    return float(np.sqrt(np.mean(e ** 2)))


@pytest.mark.slow
@pytest.mark.parametrize("bag", ["mixed", "crab_vga"])
def test_wo_imu_is_no_worse_than_wheel_odometry(bag: str) -> None:
    path = REPO / "bags" / bag
    if not path.is_dir():
        pytest.skip(f"sample bag {path} absent")
    gt, wo = _ground_truth_and_wo(path)
    config = parse_params(load_params_file(REPO / "mario_fusion" / "config" / "wo_imu.yaml"))
    records = at_stamps(records_from_bag(path, config))
    times, states, _ = run_filter(config, records)
    fused = _rmse(gt, times, states[:, :2])
    alone = _rmse(gt, wo[:, 0], wo[:, 1:])
    assert fused <= alone, (bag, fused, alone)
