"""A fusion configuration, with overrides, over recorded drives: 2-D / 3-D RMSE vs ground truth.

    uv run python scripts/fusion_variants.py BAG... [--config svo_wo_imu] \\
        [--set odom0_differential=false --set imu0_relative=false] [--at-stamps] \\
        [--scale-covariance odom1=30] [--base-set odom_var_slip_gain=1]

For each bag: wheel odometry, VO and the live /odometry/filtered as recorded, then the
offline runner (:func:`mario_fusion.offline.run_filter`, the node's own core) with
mario_fusion/config/CONFIG.yaml, the drives' 50 Hz and every ``--set`` on top (values are
YAML). ``--base-set`` re-runs the base's wheel odometry (:class:`WheelOdometry`) over the
bag's /joint_states with those BaseParams and gives /wheel/odom's records the covariances it
would have published. One JSON line per bag. docs/fusion.md, *Which settings the camera
drives ran*.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np
import yaml

from mario_base.params import BaseParams
from mario_base.ros_conversions import planar_cov_to_ros
from mario_fusion.bag_records import at_stamps, records_from_bag
from mario_fusion.config import load_params_file, parse_params
from mario_fusion.measurements import AnyMeasurement
from mario_fusion.offline import run_filter
from mario_tools.drive import fusion_config_path
from mario_tools.drive_metrics import estimate_drift
from mario_tools.evaluate import (
    gps_fixes_from_bag,
    trajectories_from_bag,
    trajectory_from_states,
    wheel_odometry_over_bag,
)
from mario_tools.gps_metrics import gps_figures
from mario_tools.metrics import Trajectory, path_length_m


def _rmse(gt: Trajectory, est: Trajectory) -> tuple[float, float]:
    """(2-D, 3-D) average drift of ``est`` against ground truth (eq 6.6, as drives report), m."""
    d = estimate_drift(gt, est, path_length_m(gt.xyz))
    return round(d["rmse_2d_m"], 4), round(d["rmse_3d_m"], 4)


def _gps_summary(figures: dict) -> dict:
    """Issue 13's GPS figures, rounded: worst 2-D error, row ends, RTK handover, largest step."""
    ends = figures.get("row_ends", {})
    return {"max_m": round(figures["gps"].get("fused_max_error_m") or math.nan, 3),
            "row_ends_m": [round(p["error_m"], 3) for p in ends.get("per_row_end", [])],
            "max_rtk_m": round(ends.get("max_rtk_error_m") or math.nan, 3),
            "largest_step_m": round(figures["gps"].get("largest_step_jump_m") or math.nan, 3)}


_COVARIANCES = ("pose_covariance", "twist_covariance", "covariance", "orientation_covariance",
                "angular_velocity_covariance", "linear_acceleration_covariance")


def _scaled(record: AnyMeasurement, k: float) -> AnyMeasurement:
    """``record`` with every covariance it carries multiplied by ``k`` (an IMU's −1, "not
    provided", stays as it is)."""
    changes = {name: getattr(record, name) * k for name in _COVARIANCES
               if hasattr(record, name) and getattr(record, name).flat[0] >= 0.0}
    return dataclasses.replace(record, **changes)


def _ros_cov(cov3: np.ndarray) -> np.ndarray:
    """A planar (x, y, yaw) covariance as /wheel/odom's 6 × 6 (the base's layout)."""
    return np.asarray(planar_cov_to_ros(cov3)).reshape(6, 6)


def _rerun_wheel_odometry(bag: str, records: list[AnyMeasurement], sensor: str,
                          base: BaseParams) -> list[AnyMeasurement]:
    """``records`` with the wheel source's covariances as ``base`` would have published them."""
    by_stamp: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for stamp, odom, twist in wheel_odometry_over_bag(bag, base):
        if twist is not None:
            by_stamp[round(stamp, 6)] = (odom.state.pose[:2].copy(),
                                         _ros_cov(odom.state.covariance),
                                         _ros_cov(odom.twist_covariance(twist)))
    out, replaced = [], 0
    for r in records:
        if r.sensor == sensor and round(r.stamp_s, 6) in by_stamp:
            xy, pose_cov, twist_cov = by_stamp[round(r.stamp_s, 6)]
            if np.hypot(*(xy - r.position_m[:2])) > 1e-6:
                msg = (f"{bag}: re-run wheel odometry is at {xy} where /wheel/odom was at "
                       f"{r.position_m[:2]} (t = {r.stamp_s}): not the base's parameters")
                raise SystemExit(msg)
            r = dataclasses.replace(r, pose_covariance=pose_cov, twist_covariance=twist_cov)
            replaced += 1
        out.append(r)
    if replaced == 0:
        raise SystemExit(f"{bag}: no /wheel/odom record matched a /joint_states stamp")
    return out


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
    p.add_argument("--row-length-m", type=float, default=None,
                   help="orchard alleys' length: add the GPS figures (max error, row ends, "
                        "largest step) of the offline track, from the bag's /gps/fix")
    p.add_argument("--base-set", dest="base_sets", action="append", default=[],
                   metavar="NAME=VALUE",
                   help="re-run the base's wheel odometry with this BaseParams value")
    a = p.parse_args()
    params = load_params_file(fusion_config_path(a.config))
    params["frequency"] = 50.0  # as mario drive runs it
    for item in a.sets:
        name, _, text = item.partition("=")
        params[name] = yaml.safe_load(text)
    config = parse_params(params)
    for bag in a.bags:
        gt, est, _ = trajectories_from_bag(bag)
        row: dict = {"bag": bag, "config": a.config, "set": a.sets,
                     "distance_m": round(path_length_m(gt.xyz), 2)}
        for key in ("wheel_odom", "vo", "fused"):
            if key in est:
                row[key] = _rmse(gt, est[key])
        records = list(records_from_bag(bag, config))
        if a.base_sets:
            base = BaseParams.from_mapping(
                {k: yaml.safe_load(v) for k, _, v in (i.partition("=") for i in a.base_sets)})
            wheel = next(s.name for s in config.sensors if s.topic == "/wheel/odom")
            records = _rerun_wheel_odometry(bag, records, wheel, base)
        for item in a.scales:
            source, _, k = item.partition("=")
            records = [_scaled(r, float(k)) if r.sensor == source else r for r in records]
        if a.at_stamps:
            records = at_stamps(records)
        t_s, states, _ = run_filter(config, records)
        offline = trajectory_from_states(t_s, states)
        row["offline"] = _rmse(gt, offline)
        if a.row_length_m is not None:
            fixes = gps_fixes_from_bag(bag)
            row["offline_gps"] = _gps_summary(gps_figures(
                fixes, gt, offline, float(gt.t_s[0]), float(gt.t_s[-1]), a.row_length_m))
            if "fused" in est:
                row["fused_gps"] = _gps_summary(gps_figures(
                    fixes, gt, est["fused"], float(gt.t_s[0]), float(gt.t_s[-1]),
                    a.row_length_m))
        print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
