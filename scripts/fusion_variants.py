"""A fusion configuration, with overrides, over recorded drives: 2-D / 3-D RMSE vs ground truth.

    uv run python scripts/fusion_variants.py BAG... [--config svo_wo_imu] \\
        [--set odom0_differential=false --set imu0_relative=false]

For each bag: wheel odometry, VO and the live /odometry/filtered as recorded, then the
offline runner (:func:`mario_fusion.offline.run_filter`, the node's own core) with
mario_fusion/config/CONFIG.yaml, the drives' 50 Hz and every ``--set`` on top (values are
YAML). One JSON line per bag. docs/fusion.md, *Which settings the camera drives ran*.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import yaml

from mario_fusion.bag_records import records_from_bag
from mario_fusion.config import load_params_file, parse_params
from mario_fusion.offline import run_filter
from mario_tools.drive import fusion_config_path
from mario_tools.evaluate import trajectories_from_bag


def _rmse(gt, t_s: np.ndarray, xyz: np.ndarray) -> tuple[float, float]:
    """(2-D, 3-D) position RMSE of a track against ground truth at its own stamps, m."""
    order = np.argsort(t_s, kind="stable")
    t_s, xyz = t_s[order], xyz[order]
    g = gt.at(np.clip(t_s, gt.t_s[0], gt.t_s[-1])).xyz
    e2 = np.hypot(xyz[:, 0] - g[:, 0], xyz[:, 1] - g[:, 1])
    e3 = np.linalg.norm(xyz - g, axis=1)
    return round(float(np.sqrt(np.mean(e2 ** 2))), 3), round(float(np.sqrt(np.mean(e3 ** 2))), 3)


def main() -> int:
    """Score the configuration on each bag."""
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="+")
    p.add_argument("--config", default="svo_wo_imu")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE")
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
                row[key] = _rmse(gt, est[key].t_s, est[key].xyz)
        t_s, states, _ = run_filter(config, records_from_bag(bag, config))
        row["offline"] = _rmse(gt, t_s, states[:, :3])
        print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
