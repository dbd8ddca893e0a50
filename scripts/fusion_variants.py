"""A fusion configuration, with overrides, over recorded drives: 2-D / 3-D RMSE vs ground truth.

    uv run python scripts/fusion_variants.py BAG... [--config svo_wo_imu] \\
        [--set odom0_differential=false --set imu0_relative=false] [--at-stamps] \\
        [--scale-covariance odom1=30]

For each bag: wheel odometry, VO and the live /odometry/filtered as recorded, then the
offline runner (:func:`mario_fusion.offline.run_filter`, the node's own core) with
mario_fusion/config/CONFIG.yaml, the drives' 50 Hz and every ``--set`` on top (values are
YAML). One JSON line per bag. docs/fusion.md, *Which settings the camera drives ran*.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import yaml

from mario_fusion.bag_records import at_stamps, records_from_bag
from mario_fusion.config import load_params_file, parse_params
from mario_fusion.measurements import AnyMeasurement
from mario_fusion.offline import run_filter
from mario_tools.drive import fusion_config_path
from mario_tools.drive_metrics import estimate_drift
from mario_tools.evaluate import trajectories_from_bag, trajectory_from_states
from mario_tools.metrics import Trajectory, path_length_m


def _rmse(gt: Trajectory, est: Trajectory) -> tuple[float, float]:
    """(2-D, 3-D) average drift of ``est`` against ground truth (eq 6.6, as drives report), m."""
    d = estimate_drift(gt, est, path_length_m(gt.xyz))
    return round(d["rmse_2d_m"], 3), round(d["rmse_3d_m"], 3)


def _scaled(record: AnyMeasurement, k: float) -> AnyMeasurement:
    """``record`` with every covariance it carries multiplied by ``k``."""
    changes = {name: getattr(record, name) * k
               for name in ("pose_covariance", "twist_covariance", "covariance")
               if hasattr(record, name)}
    return dataclasses.replace(record, **changes)


def main() -> int:
    """Score the configuration on each bag."""
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="+")
    p.add_argument("--config", default="svo_wo_imu")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--scale-covariance", dest="scales", action="append", default=[],
                   metavar="SOURCE=K",
                   help="multiply one source's pose and twist covariances by K before "
                        "filtering (what if its driver stated K times the variance)")
    p.add_argument("--at-stamps", action="store_true",
                   help="replay at the header stamps, as the lockstep drive's node saw them, "
                        "not at the bag's receive times (a bag recorded under load lags)")
    a = p.parse_args()
    params = load_params_file(fusion_config_path(a.config))
    params["frequency"] = 50.0  # as mario drive runs it
    for item in a.sets:
        name, _, text = item.partition("=")
        params[name] = yaml.safe_load(text)
    config = parse_params(params)
    for bag in a.bags:
        gt, est, _ = trajectories_from_bag(bag)
        row: dict = {"bag": bag, "config": a.config, "set": a.sets}
        for key in ("wheel_odom", "vo", "fused"):
            if key in est:
                row[key] = _rmse(gt, est[key])
        records = list(records_from_bag(bag, config))
        for item in a.scales:
            source, _, k = item.partition("=")
            records = [_scaled(r, float(k)) if r.sensor == source else r for r in records]
        if a.at_stamps:
            records = at_stamps(records)
        t_s, states, _ = run_filter(config, records)
        row["offline"] = _rmse(gt, trajectory_from_states(t_s, states))
        print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
