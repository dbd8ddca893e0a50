"""Evaluate every odometry estimate in a bag against /ground_truth/odom (thesis Table 8.1).

  mario eval drive1                      # the table
  mario eval drive1 --report out/ --json # + markdown, JSON, TUM files and plots
  mario eval drive1 --cases              # + the Table 8.1 fusion configurations, offline

Per estimate (/wheel/odom -> wheel_odom, /vo/odom -> vo, /vo/odom_corrected ->
vo_corrected, /vo/odom_filtered -> vo_corrected_filtered, /odometry/filtered -> fused, any
other nav_msgs/Odometry by its name):
average drift as RMSE over samples, 2-D and 3-D (eq 6.6), its % of the ground-truth
path length, max drift; evo-style ATE unaligned and SE(3)-aligned (Umeyama), RPE over
about one second, and the KITTI segment metric (lengths scaled down for short paths).
The estimate is compared at its own stamps with the ground truth interpolated there.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mario_tools import metrics
from mario_tools.metrics import MetricsError, Trajectory

if TYPE_CHECKING:
    from mario_base.odometry import WheelOdometry
    from mario_base.params import BaseParams

GT_TOPIC = "/ground_truth/odom"
ODOMETRY = "nav_msgs/msg/Odometry"
#: Topic -> result key for the estimates the thesis compares.
KNOWN_ESTIMATES: dict[str, str] = {
    "/wheel/odom": "wheel_odom",
    "/vo/odom": "vo",
    "/vo/odom_corrected": "vo_corrected",
    "/vo/odom_filtered": "vo_corrected_filtered",
    "/odometry/filtered": "fused",
}
#: Seconds between the poses an RPE pair compares.
RPE_DELTA_S = 1.0
PROG = "mario eval"


class EvalError(ValueError):
    """A bag or trajectory that cannot be evaluated (no ground truth, no overlap...)."""


def estimate_key(topic: str) -> str:
    """Result key of an Odometry topic: the thesis names, else the topic as an identifier."""
    if topic in KNOWN_ESTIMATES:
        return KNOWN_ESTIMATES[topic]
    return re.sub(r"[^0-9A-Za-z]+", "_", topic).strip("_") or "odom"


# --------------------------------------------------------------------------- scoring


@dataclass(frozen=True)
class Comparison:
    """An estimate and the ground truth at the estimate's stamps (inside the overlap)."""

    est: Trajectory
    gt: Trajectory
    distance_m: NDArray[np.float64]  # (N,) ground-truth distance travelled at each sample, m


def compare(gt: Trajectory, est: Trajectory) -> Comparison:
    """Ground truth interpolated at ``est``'s stamps that lie within the ground truth's span."""
    if len(gt) < 2:
        msg = f"ground truth has {len(gt)} samples; at least 2 are needed"
        raise EvalError(msg)
    inside = (est.t_s >= gt.t_s[0]) & (est.t_s <= gt.t_s[-1])
    if inside.sum() < 2:
        msg = (f"estimate [{est.t_s[0] if len(est) else math.nan:.3f}, "
               f"{est.t_s[-1] if len(est) else math.nan:.3f}] s overlaps the ground truth "
               f"[{gt.t_s[0]:.3f}, {gt.t_s[-1]:.3f}] s in fewer than 2 samples")
        raise EvalError(msg)
    e = Trajectory(est.t_s[inside], est.xyz[inside], est.quat_xyzw[inside])
    g = gt.at(e.t_s)
    # distance along the full-rate ground truth, not the (maybe sparse) resampled one
    cum = metrics.cumulative_distance_m(gt.xyz)
    d = np.interp(e.t_s, gt.t_s, cum)
    return Comparison(e, g, d - d[0])


def score(gt: Trajectory, est: Trajectory, rpe_delta_s: float = RPE_DELTA_S) -> dict[str, Any]:
    """The metrics of one estimate (flat dict; lengths m, angles deg, percentages %)."""
    c = compare(gt, est)
    dist = float(c.distance_m[-1])
    drift = metrics.drift_stats(c.est.xyz, c.gt.xyz, distance_m=dist)
    out: dict[str, Any] = drift.as_dict()
    out["ate_m"] = metrics.ate(c.est.xyz, c.gt.xyz, "none").rmse_m
    n = len(c.est)
    out["ate_aligned_m"] = (metrics.ate(c.est.xyz, c.gt.xyz, "se3").rmse_m if n >= 3
                            else math.nan)
    dt = float(np.median(np.diff(c.est.t_s))) if n > 1 else math.nan
    delta = max(1, round(rpe_delta_s / dt)) if dt > 0 else 1
    est_poses, gt_poses = c.est.poses(), c.gt.poses()
    if n > delta:
        r = metrics.rpe(est_poses, gt_poses, delta)
        out.update(rpe_trans_m=r.trans_rmse_m, rpe_rot_deg=r.rot_rmse_deg,
                   rpe_delta_s=delta * dt)
    else:
        out.update(rpe_trans_m=math.nan, rpe_rot_deg=math.nan, rpe_delta_s=math.nan)
    kt, kr = metrics.kitti_errors(gt_poses, est_poses)
    out.update(kitti_trans_pct=kt, kitti_rot_deg_per_m=kr,
               kitti_lengths_m=list(metrics.kitti_lengths_for(dist)))
    out["samples"] = n
    out["duration_s"] = c.est.duration_s()
    return out


def evaluate_trajectories(gt: Trajectory, estimates: dict[str, Trajectory]
                          ) -> dict[str, Any]:
    """Scores of every estimate plus the ground truth's ``distance_m`` and ``duration_s``."""
    result: dict[str, Any] = {}
    for key, est in estimates.items():
        try:
            result[key] = score(gt, est)
        except (EvalError, MetricsError) as err:
            result[key] = {"error": str(err)}
    result["distance_m"] = gt.path_length_m()
    result["duration_s"] = gt.duration_s()
    return result


# --------------------------------------------------------------------------- bag -> trajectories


def _odometry_trajectory(samples: list[tuple[float, Any]]) -> Trajectory:
    samples.sort(key=lambda s: s[0])
    t = np.array([s[0] for s in samples], dtype=np.float64)
    xyz = np.array([[s[1].position.x, s[1].position.y, s[1].position.z] for s in samples],
                   dtype=np.float64).reshape(-1, 3)
    quat = np.array([[s[1].orientation.x, s[1].orientation.y, s[1].orientation.z,
                      s[1].orientation.w] for s in samples], dtype=np.float64).reshape(-1, 4)
    bad = np.linalg.norm(quat, axis=1) < 1e-9
    quat[bad] = [0.0, 0.0, 0.0, 1.0]
    return Trajectory(t, xyz, quat)


def trajectories_from_bag(path: str | Path, gt_topic: str = GT_TOPIC
                          ) -> tuple[Trajectory, dict[str, Trajectory], dict[str, str]]:
    """(ground truth, estimates by key, key -> topic) from every Odometry topic of a bag.

    Stamps are the messages' header stamps (measurement time); a zero stamp falls back
    to the bag's receive time.
    """
    from mario_tools.bag.reader import BagReader

    with BagReader(path) as r:
        topics = r.topics_of_type(ODOMETRY)
        if gt_topic not in topics:
            msg = (f"{path}: no ground truth: topic {gt_topic} (nav_msgs/msg/Odometry) is not "
                   f"in the bag; Odometry topics: {', '.join(topics) or 'none'}")
            raise EvalError(msg)
        samples: dict[str, list[tuple[float, Any]]] = {t: [] for t in topics}
        for m, msg in r.decoded(topics):
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            samples[m.topic].append((stamp if stamp > 0 else m.t_ns * 1e-9, msg.pose.pose))
    gt = _odometry_trajectory(samples.pop(gt_topic))
    estimates: dict[str, Trajectory] = {}
    names: dict[str, str] = {}
    for topic in sorted(samples, key=lambda t: (t not in KNOWN_ESTIMATES, t)):
        if samples[topic]:
            key = estimate_key(topic)
            estimates[key] = _odometry_trajectory(samples[topic])
            names[key] = topic
    return gt, estimates, names


def gps_fixes_from_bag(path: str | Path, topic: str = "/gps/fix") -> NDArray[np.float64]:
    """(N, 3) t (header stamp), NavSatStatus status, east variance (m²) of a bag's fixes, as
    the drive's monitor keeps them for :func:`mario_tools.gps_metrics.gps_figures`."""
    from mario_tools.bag.reader import BagReader

    rows = []
    with BagReader(path) as r:
        for _, msg in r.decoded([topic]):
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            rows.append([stamp, float(msg.status.status), float(msg.position_covariance[0])])
    return np.array(rows, dtype=np.float64).reshape(-1, 3)


# --------------------------------------------------------------------------- --cases


CASE_CONFIGS: dict[str, str] = {
    "WO+IMU": "wo_imu.yaml",
    "SVO+IMU": "svo_imu.yaml",
    "SVO+WO+IMU": "svo_wo_imu.yaml",
    "SVO_filtered+WO+IMU": "svo_filtered.yaml",
}


def run_cases(path: str | Path, gt: Trajectory, estimates: dict[str, Trajectory]
              ) -> dict[str, Any]:
    """The Table 8.1 configurations: SVO and WO alone, then the fusion configs offline.

    Uses ``mario_fusion.offline.run_filter`` over the bag's sources with the configs in
    mario_fusion/config/; {"error": "fusion not available"} when that package is missing.
    """
    cases: dict[str, Any] = {}
    for label, key in (("SVO", "vo"), ("SVO_corrected", "vo_corrected"), ("WO", "wheel_odom")):
        if key in estimates:
            cases[label] = _safe_score(gt, estimates[key])
    try:
        import mario_fusion
        from mario_fusion.bag_records import records_from_bag
        from mario_fusion.config import load_params_file, parse_params
        from mario_fusion.offline import run_filter
    except ImportError as err:
        cases["error"] = f"fusion not available ({err})"
        return cases
    config_dir = Path(mario_fusion.__file__).resolve().parent / "config"
    for label, name in CASE_CONFIGS.items():
        cfg_path = config_dir / name
        if not cfg_path.exists():
            continue
        try:
            config = parse_params(load_params_file(cfg_path))
            t_s, states, _ = run_filter(config, records_from_bag(path, config))
        except Exception as err:  # a config whose sources the bag lacks, etc.
            cases[label] = {"error": f"{type(err).__name__}: {err}"}
            continue
        if len(t_s) < 2:
            cases[label] = {"error": "the filter produced fewer than 2 estimates"}
            continue
        cases[label] = _safe_score(gt, trajectory_from_states(t_s, states))
    return cases


def trajectory_from_states(t_s: NDArray[np.float64], states: NDArray[np.float64]
                           ) -> Trajectory:
    """A trajectory from EKF states (N,15) [x y z roll pitch yaw ...] at ``t_s`` (N,)."""
    from scipy.spatial.transform import Rotation

    order = np.argsort(t_s, kind="stable")
    t = np.asarray(t_s, dtype=np.float64)[order]
    s = np.asarray(states, dtype=np.float64)[order]
    quat = Rotation.from_euler("xyz", s[:, 3:6]).as_quat()
    return Trajectory(t, s[:, 0:3], quat)


def _safe_score(gt: Trajectory, est: Trajectory) -> dict[str, Any]:
    try:
        return score(gt, est)
    except (EvalError, MetricsError) as err:
        return {"error": str(err)}


# --------------------------------------------------------------------------- CLI


def format_table(result: dict[str, Any], title: str = "estimate") -> str:
    """The Table 8.1 row per estimate, plus ATE / RPE / KITTI, as plain text."""
    head = (f"{title:<22}{'2D RMSE m':>10}{'2D %':>7}{'3D RMSE m':>10}{'3D %':>7}"
            f"{'max m':>8}{'ATE m':>8}{'ATE-SE3':>9}{'RPE m':>8}{'KITTI %':>8}")
    lines = [head, "-" * len(head)]
    for key, r in result.items():
        if not isinstance(r, dict) or not ("rmse_2d_m" in r or "error" in r):
            continue
        if "error" in r:
            lines.append(f"{key:<22}  {r['error']}")
            continue

        def f(name: str, width: int, digits: int = 3, _r: dict[str, Any] = r) -> str:
            v = _r.get(name)
            return f"{'-':>{width}}" if v is None or not math.isfinite(v) else \
                f"{v:>{width}.{digits}f}"
        lines.append(f"{key:<22}{f('rmse_2d_m', 10)}{f('err_2d_pct', 7, 2)}"
                     f"{f('rmse_3d_m', 10)}{f('err_3d_pct', 7, 2)}{f('max_m', 8)}"
                     f"{f('ate_m', 8)}{f('ate_aligned_m', 9)}{f('rpe_trans_m', 8)}"
                     f"{f('kitti_trans_pct', 8, 2)}")
    if "distance_m" in result:
        lines.append(f"ground truth: {result['distance_m']:.2f} m in "
                     f"{result['duration_s']:.1f} s")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """CLI options."""
    parser.add_argument("bag", help="bag with /ground_truth/odom and estimates")
    parser.add_argument("--report", default=None, metavar="DIR",
                        help="write report.md, metrics.json, TUM files and plots into DIR")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--cases", action="store_true",
                        help="also run the Table 8.1 fusion configurations offline")
    parser.add_argument("--gt", default=GT_TOPIC, help=f"ground-truth topic ({GT_TOPIC})")


def run(args: argparse.Namespace) -> int:
    """Entry point of ``mario eval``."""
    from mario_tools.bag._cli import fail
    from mario_tools.bag.errors import BagError
    from mario_tools.output import emit

    try:
        gt, estimates, names = trajectories_from_bag(args.bag, args.gt)
    except (BagError, EvalError, MetricsError) as err:
        return fail(PROG, err)
    if not estimates:
        return fail(PROG, f"{args.bag}: no estimate (nav_msgs/msg/Odometry besides {args.gt})")
    result = evaluate_trajectories(gt, estimates)
    result["topics"] = names
    if args.cases:
        result["cases"] = run_cases(args.bag, gt, estimates)
    if args.report:
        from mario_tools import report

        report.write_report(Path(args.report), gt, estimates, results=result,
                            title=f"Evaluation of {Path(args.bag).name}")

    def human(r: dict[str, Any]) -> str:
        text = format_table(r)
        if "cases" in r:
            text += "\n\nTable 8.1 configurations (offline):\n" + format_table(
                r["cases"], "case")
        if args.report:
            text += f"\nreport: {args.report}/report.md"
        return text

    emit(result, args.json, human)
    return 0


def wheel_odometry_over_bag(path: str | Path, params: BaseParams
                            ) -> Iterator[tuple[float, WheelOdometry, NDArray[np.float64] | None]]:
    """Re-run the base's wheel odometry over a bag's /joint_states, as the node ran it.

    Yields ``(stamp_s, odometry, twist)`` after each reading: the WheelOdometry (its state
    and slip figures, updated in place) and the reading's twist (None for a repeated stamp).
    """
    from mario_base.odometry import WheelOdometry
    from mario_base.ros_conversions import joint_state_from_ros
    from mario_tools.bag.reader import BagReader

    odom = WheelOdometry(params)
    with BagReader(path) as reader:
        for _, msg in reader.decoded(["/joint_states"]):
            reading = joint_state_from_ros(msg)  # the node's own conversion and checks
            twist = odom.update(reading.stamp_s, reading.steer_rad, reading.wheel_angle_rad)
            yield reading.stamp_s, odom, twist
