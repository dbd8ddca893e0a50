"""Does VO's heading error grow as its frames say? A check for a rate bias, per bag.

    uv run python scripts/vo_heading_growth.py BAG... [--horizons 10,30,100] [--json]

For each bag with ground truth (``mario drive --camera vga --record``): over every window of
each horizon, the RMS change of /vo/odom's heading error against the square root of the
window's summed stated yaw-rate variance × dt² (:func:`mario_tools.drive_metrics.
heading_growth`). Near 1 : 1 at every horizon, VO's heading does what its frames state, a
random walk, and a rate-bias state on top of it double-counts; a ratio that grows with the
horizon is a bias (docs/fusion.md, *VO's yaw rate has no bias*).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from mario_fusion.bag_records import records_from_bag
from mario_fusion.config import load_params_file, parse_params
from mario_tools.drive import fusion_config_path
from mario_tools.drive_metrics import heading_growth
from mario_tools.evaluate import trajectories_from_bag


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bags", nargs="+", type=Path)
    parser.add_argument("--horizons", default="10,30,100", help="seconds (default: %(default)s)")
    parser.add_argument("--json", action="store_true", help="one JSON object per bag")
    args = parser.parse_args(argv)
    horizons = tuple(float(h) for h in args.horizons.split(","))
    config = parse_params(load_params_file(fusion_config_path("svo_wo_imu")))  # VO is odom0
    vo_sensor = next(s.name for s in config.sensors if s.topic == "/vo/odom")
    for bag in args.bags:
        gt, estimates, _ = trajectories_from_bag(bag)
        frames = sorted((r for r in records_from_bag(bag, config) if r.sensor == vo_sensor),
                        key=lambda r: r.stamp_s)
        stamps = np.array([r.stamp_s for r in frames])
        var = np.array([r.twist_covariance[5, 5] for r in frames])
        vo = estimates["vo"]  # the same /vo/odom messages: at its stamps, exact
        rows = heading_growth(gt, vo, np.interp(vo.t_s, stamps, var), horizons)
        if args.json:
            print(json.dumps({"bag": str(bag), "growth": rows}))
            continue
        cells = ", ".join(f"{r['horizon_s']:.0f} s: {r['actual_rad'] * 1e3:.1f} "
                          f"(stated {r['stated_rad'] * 1e3:.1f}) mrad" for r in rows)
        print(f"{bag}: {cells}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
