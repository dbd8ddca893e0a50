"""Thesis Table 8.1's best chain on recorded camera drives, built four ways, 2-D RMSE (m).

    uv run python scripts/filtered_chain.py BAG...

Each chain is mario_fusion/config/svo_wo_imu.yaml over the bag (the offline runner, the
node's own core) with odom0 taken from:

* ``raw``: the bag's /vo/odom (SVO + WO + IMU);
* ``corr``: the bag's /vo/odom_corrected (the drift corrector as the drive ran it);
* ``track``: svo_filtered.yaml run offline over that, its poses at VO's stamps with raw VO's
  twist and covariance (how the drift experiments built SVO_ANFIS-Filtered until 25 Dec);
* ``messages``: the same smoother's messages as the vo_smoother node publishes them
  (``drift_data.filtered_records``; what ``mario eval-drift --cases`` builds now);
* ``recorded``: the bag's own /vo/odom_filtered (the live smoother, with the file the bag
  was recorded with).

``vo`` is raw VO alone. One JSON line per bag. docs/drift.md, *The Filtered stage states
VO's rate*.
"""

from __future__ import annotations

import argparse
import json

from mario_fusion.bag_records import records_from_bag
from mario_fusion.config import load_params_file, parse_params
from mario_tools.drift_data import filtered_records, fused_trajectory, records_trajectory
from mario_tools.drive import fusion_config_path
from mario_tools.drive_metrics import estimate_drift
from mario_tools.evaluate import trajectories_from_bag
from mario_tools.metrics import Trajectory, path_length_m


def main() -> int:
    """Print each bag's row."""
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="+")
    a = p.parse_args()
    for bag in a.bags:
        gt, est, _ = trajectories_from_bag(bag)
        length = path_length_m(gt.xyz)

        def rmse(track: Trajectory, gt: Trajectory = gt, length: float = length) -> float:
            return round(estimate_drift(gt, track, length)["rmse_2d_m"], 3)

        if "vo_corrected" not in est:
            raise SystemExit(f"{bag}: no /vo/odom_corrected (record with the drift corrector)")
        corr = est["vo_corrected"]
        messages = filtered_records(bag, corr)
        smoothed = records_trajectory(messages)
        t = est["vo"].t_s[(est["vo"].t_s >= smoothed.t_s[0]) & (est["vo"].t_s <= smoothed.t_s[-1])]
        row = {"bag": bag, "distance_m": round(length, 1), "vo": rmse(est["vo"]),
               "raw": rmse(fused_trajectory(bag, None)),
               "corr": rmse(fused_trajectory(bag, corr)),
               "track": rmse(fused_trajectory(bag, smoothed.at(t))),
               "messages": rmse(fused_trajectory(bag, None, vo_records=messages))}
        if "vo_corrected_filtered" in est:
            cfg = parse_params({**load_params_file(fusion_config_path("svo_wo_imu")),
                                "odom0": "/vo/odom_filtered"})
            recorded = [r for r in records_from_bag(bag, cfg) if r.sensor == "odom0"]
            row["recorded"] = rmse(fused_trajectory(bag, None, vo_records=recorded))
        print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
