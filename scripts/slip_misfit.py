"""What the wheels' Kabsch misfit sees on recorded drives: slip fraction ρ against the real error.

    uv run python scripts/slip_misfit.py BAG... [--window 1.0]

For each bag, the base's wheel odometry (:class:`mario_base.odometry.WheelOdometry`, gain 1)
runs over /joint_states and reports ρ (the windowed misfit per metre, over the samples
moving faster than 5 cm/s: median, p90, max), the slip bound it builds (m) and the
recorded wheel odometry's 2-D RMSE and largest error against ground truth, with the ratio
of that error to the bound: how much of the wheels' error the misfit sees. One JSON line
per bag. docs/base.md, *A covariance that follows slip*.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from mario_base.params import BaseParams
from mario_tools.drive_metrics import estimate_drift
from mario_tools.evaluate import trajectories_from_bag, wheel_odometry_over_bag
from mario_tools.metrics import path_length_m


def misfit_figures(bag: str, window_s: float) -> dict:
    """ρ statistics, the gain-1 slip bound and the wheel odometry's error for one bag."""
    params = BaseParams(odom_var_slip_gain=1.0, odom_slip_window_s=window_s)
    rho, odom = [], None
    for _, odom, twist in wheel_odometry_over_bag(bag, params):
        if twist is not None and np.hypot(twist[0], twist[1]) > 0.05:
            rho.append(odom.slip_fraction)
    if odom is None:
        raise SystemExit(f"{bag}: no /joint_states")
    gt, est, _ = trajectories_from_bag(bag)
    distance = path_length_m(gt.xyz)
    wo = estimate_drift(gt, est["wheel_odom"], distance)
    r = np.asarray(rho) if rho else np.zeros(1)
    return {"bag": bag, "distance_m": round(distance, 2),
            "rho_pct": {"median": round(100 * float(np.median(r)), 3),
                        "p90": round(100 * float(np.quantile(r, 0.9)), 3),
                        "max": round(100 * float(r.max()), 2)},
            "slip_bound_m": round(odom.slip_bound_m, 3),
            "wheel_odom": {"rmse_2d_m": round(wo["rmse_2d_m"], 3),
                           "max_2d_m": round(wo["max_2d_m"], 3)},
            "error_over_bound": round(wo["max_2d_m"] / max(odom.slip_bound_m, 1e-9), 1)}


def main() -> int:
    """Print each bag's figures."""
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="+")
    p.add_argument("--window", type=float, default=BaseParams().odom_slip_window_s,
                   help="misfit window, s (the base's odom_slip_window_s)")
    a = p.parse_args()
    for bag in a.bags:
        print(json.dumps(misfit_figures(bag, a.window)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
