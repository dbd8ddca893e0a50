"""Recorded drives as drift-corrector data: VO poses + quality + ground truth from a bag.

The bag side of :mod:`mario_drift.dataset` (which stays free of bag and ROS code), and the
offline evaluation of a model on a drive (raw VO, corrected VO, the Filtered stage and the
thesis's fusion cases), with the same arithmetic the corrector node runs.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mario_drift.corrector import correct_trajectory
from mario_drift.dataset import THESIS_INPUTS, DriveFrames, align_drive
from mario_drift.model import DriftModel
from mario_tools.metrics import Trajectory

VO = "/vo/odom"
QUALITY = "/vo/quality"
GT = "/ground_truth/odom"
#: Quality values that are numbers (the model's possible inputs).
NUMERIC_QUALITY = ("inlier_pct", "reprojection_error_px", "matches", "inliers", "ms",
                   "features_left")


@dataclass(frozen=True)
class DriveLog:
    """What a bag holds for drift work: VO track, per-frame quality, ground truth."""

    name: str
    vo: Trajectory
    q_t_s: NDArray[np.float64]
    q_values: dict[str, NDArray[np.float64]]
    q_failed: NDArray[np.bool_]
    gt: Trajectory

    def frames(self, names: tuple[str, ...] = THESIS_INPUTS) -> DriveFrames:
        """The aligned frames (:func:`mario_drift.dataset.align_drive`)."""
        return align_drive(self.name, self.vo.t_s, self.vo.xyz, self.q_t_s, self.q_values,
                           self.q_failed, self.gt.t_s, self.gt.xyz, names)

    def features_at_poses(self, names: tuple[str, ...]) -> NDArray[np.float64]:
        """(N_vo, F) quality of each VO pose's frame (NaN rows: no or failed quality)."""
        out = np.full((len(self.vo), len(names)), np.nan)
        if not len(self.q_t_s):
            return out
        order = np.argsort(self.q_t_s)
        qt = self.q_t_s[order]
        j = np.clip(np.searchsorted(qt, self.vo.t_s), 0, len(qt) - 1)
        j_prev = np.clip(j - 1, 0, len(qt) - 1)
        pick = np.where(np.abs(qt[j_prev] - self.vo.t_s) < np.abs(qt[j] - self.vo.t_s),
                        j_prev, j)
        ok = (np.abs(qt[pick] - self.vo.t_s) < 1e-6) & ~self.q_failed[order][pick]
        for f, n in enumerate(names):
            vals = self.q_values[n][order][pick]
            out[ok, f] = vals[ok]
        return out


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


@functools.lru_cache(maxsize=16)
def read_drive(path: str | Path) -> DriveLog:
    """Read a recorded drive (raises BagError / EvalError with the bag's name); cached."""
    from mario_tools.bag.reader import BagReader
    from mario_tools.evaluate import EvalError, trajectories_from_bag

    gt, estimates, _ = trajectories_from_bag(path)
    if "vo" not in estimates:
        msg = f"{path}: no {VO} poses (record a drive with --camera)"
        raise EvalError(msg)
    q_t: list[float] = []
    q_failed: list[bool] = []
    q_vals: dict[str, list[float]] = {n: [] for n in NUMERIC_QUALITY}
    with BagReader(path) as r:
        if QUALITY not in r.topics:
            msg = f"{path}: no {QUALITY} (the VO quality the corrector learns from)"
            raise EvalError(msg)
        for _, msg in r.decoded([QUALITY]):
            kv = {k.key: k.value for k in msg.values}
            if "stamp_ns" not in kv:
                continue
            q_t.append(int(kv["stamp_ns"]) * 1e-9)
            q_failed.append(kv.get("failed", "false").lower() in ("true", "1"))
            for n in NUMERIC_QUALITY:
                q_vals[n].append(_float(kv.get(n, "nan")))
    return DriveLog(Path(path).name, estimates["vo"], np.array(q_t),
                    {k: np.array(v) for k, v in q_vals.items()}, np.array(q_failed, dtype=bool),
                    gt)


def corrected_trajectory(log: DriveLog, model: DriftModel) -> Trajectory:
    """The VO track corrected offline frame by frame (same code as the node)."""
    feats = log.features_at_poses(model.inputs)
    xyz = correct_trajectory(model, log.vo.xyz, feats)
    return Trajectory(log.vo.t_s, xyz, log.vo.quat_xyzw)


# --------------------------------------------------------------------------- fusion stages


def _fusion_config(name: str) -> Any:
    import mario_fusion
    from mario_fusion.config import load_params_file, parse_params

    path = Path(mario_fusion.__file__).resolve().parent / "config" / f"{name}.yaml"
    return parse_params(load_params_file(path))


def _vo_replaced(records: list[Any], sensor: str, track: Trajectory) -> list[Any]:
    """``records`` with ``sensor``'s odometry replaced by ``track`` (see _track_records).

    A track sample at a record's own stamp takes that record's place, so a tie in arrival
    time with another source's record of the same tick stays on the side it was and the
    chain sees the drive's own order (docs/drift.md, *Fourth field experiment*). Track
    samples at other stamps follow, for the caller's sort by arrival."""
    new = _track_records(track, sensor, records)
    at_stamp = {r.stamp_s: r for r in new}
    out: list[Any] = []
    used: set[float] = set()
    for r in records:
        if getattr(r, "sensor", None) != sensor:
            out.append(r)
        elif r.stamp_s in at_stamp and r.stamp_s not in used:
            out.append(at_stamp[r.stamp_s])
            used.add(r.stamp_s)
    return out + [r for r in new if r.stamp_s not in used]


def _track_records(track: Trajectory, sensor: str, template: list[Any]) -> list[Any]:
    """Odometry records of ``track``: each copies the latest ``sensor`` record at or before
    its stamp (covariance, twist, arrival lag) with the track's pose and stamp."""
    tpl = sorted((r for r in template if getattr(r, "sensor", None) == sensor),
                 key=lambda r: r.stamp_s)
    if not tpl:
        return []
    st = np.array([r.stamp_s for r in tpl])
    j = np.clip(np.searchsorted(st, track.t_s + 1e-9, side="right") - 1, 0, len(tpl) - 1)
    recs = []
    for k in range(len(track)):
        src = tpl[int(j[k])]
        t = float(track.t_s[k])
        lag = (src.received_s - src.stamp_s) if src.received_s is not None else 0.0
        received = src.received_s if t == src.stamp_s else t + lag  # exact: no reordering
        recs.append(replace(src, stamp_s=t, received_s=received,
                            position_m=track.xyz[k].copy(),
                            orientation_xyzw=track.quat_xyzw[k].copy()))
    return recs


@functools.lru_cache(maxsize=16)
def _bag_records(path: str | Path, config: str) -> tuple[Any, ...]:
    from mario_fusion.bag_records import records_from_bag

    return tuple(records_from_bag(path, _fusion_config(config)))


def _sorted(records: list[Any]) -> list[Any]:
    return sorted(records, key=lambda r: r.received_s if r.received_s is not None else r.stamp_s)


def filtered_records(log_path: str | Path, corrected: Trajectory,
                     sensor: str = "odom0") -> list[Any]:
    """SVO_ANFIS-Filtered as the vo_smoother node publishes it on /vo/odom_filtered: the
    svo_filtered.yaml EKF over the corrected VO, one odometry record per sample with the
    state's pose, twist and covariances (:func:`mario_fusion.offline.output_records`), as
    ``sensor``'s, arriving at the tick that published it (the VO frame's arrival, rounded
    up to the smoother's timer)."""
    from mario_fusion.offline import output_records, run_filter

    cfg = _fusion_config("svo_filtered")
    # svo_wo_imu reads /vo/odom as odom0: the raw VO records are the template
    tpl = [r for r in _bag_records(str(log_path), "svo_wo_imu") if r.sensor == "odom0"]
    recs = _sorted(_track_records(corrected, "odom0", tpl))
    ticks: list[float] = []
    t_s, states, covs = run_filter(cfg, recs, tick_times_s=ticks)
    return output_records(cfg, sensor, t_s, states, covs, ticks)


def records_trajectory(records: list[Any]) -> Trajectory:
    """The poses of odometry records as a trajectory, in stamp order."""
    order = sorted(range(len(records)), key=lambda k: records[k].stamp_s)
    return Trajectory(np.array([records[k].stamp_s for k in order]),
                      np.array([records[k].position_m for k in order]),
                      np.array([records[k].orientation_xyzw for k in order]))


def fused_trajectory(log_path: str | Path, vo_track: Trajectory | None,
                     config: str = "svo_wo_imu", vo_records: list[Any] | None = None
                     ) -> Trajectory:
    """The SVO + WO + IMU EKF (Table 8.1 case D) with odom0 taken from ``vo_track`` (its
    poses with the raw VO records' twist and covariance), or from ``vo_records`` as they
    are (e.g. :func:`filtered_records`), or with both None from the bag's own /vo/odom."""
    from mario_fusion.offline import run_filter
    from mario_tools.evaluate import trajectory_from_states

    if vo_track is not None and vo_records is not None:
        raise ValueError("fused_trajectory: give vo_track or vo_records, not both")
    cfg = _fusion_config(config)
    recs = list(_bag_records(str(log_path), config))
    if vo_track is not None:
        recs = _sorted(_vo_replaced(recs, "odom0", vo_track))
    elif vo_records is not None:
        recs = _sorted([r for r in recs if r.sensor != "odom0"] + list(vo_records))
    t_s, states, _ = run_filter(cfg, recs)
    return trajectory_from_states(t_s, states)
