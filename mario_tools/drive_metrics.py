"""Figures of a drive, from recorded arrays (pure; no ROS): distance, drift, velocity tracking.

Thesis references: eq 6.6 (average drift = RMSE of position), Table 4.1 (velocity
tracking error = mean |measured − commanded| / mean |commanded|).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mario_tools import metrics
from mario_tools.metrics import Trajectory

#: Below this mean |command| an axis was not exercised and its tracking % is not defined.
_MIN_COMMAND = 0.02


@dataclass
class DriveRecord:
    """What a drive produced, as arrays in sim time (s).

    ``cmd`` (N, 4): t, v_x m/s, v_y m/s, ω rad/s as received on /cmd_vel.
    ``gt_twist`` (M, 4): t, body v_x, v_y, ω of the twin's base (ground truth).
    """

    ground_truth: Trajectory
    gt_twist: NDArray[np.float64]
    cmd: NDArray[np.float64]
    estimates: dict[str, Trajectory]
    t_start_s: float
    t_end_s: float


def drive_window(record: DriveRecord) -> Trajectory:
    """Ground truth restricted to the driven window [t_start, t_end]."""
    gt = record.ground_truth
    keep = (gt.t_s >= record.t_start_s) & (gt.t_s <= record.t_end_s)
    return Trajectory(gt.t_s[keep], gt.xyz[keep], gt.quat_xyzw[keep])


def estimate_drift(gt: Trajectory, est: Trajectory, distance_m: float) -> dict[str, float]:
    """Drift of ``est`` against ``gt`` at the estimate's stamps inside gt's range (eq 6.6)."""
    inside = (est.t_s >= gt.t_s[0]) & (est.t_s <= gt.t_s[-1])
    if inside.sum() < 2:
        msg = f"estimate has {int(inside.sum())} samples inside the ground truth's time range"
        raise metrics.MetricsError(msg)
    t = est.t_s[inside]
    gt_at = gt.at(t)
    stats = metrics.drift_stats(est.xyz[inside], gt_at.xyz, distance_m=distance_m)
    return {k: v for k, v in stats.as_dict().items() if k != "distance_m"}


def tracking(record: DriveRecord) -> dict[str, float | None]:
    """Velocity tracking per axis (Table 4.1), measured = the twin's true body velocity."""
    cmd = record.cmd
    keep = (cmd[:, 0] >= record.t_start_s) & (cmd[:, 0] <= record.t_end_s)
    cmd = cmd[keep]
    tw = record.gt_twist
    out: dict[str, float | None] = {}
    for k, key in enumerate(("vx_pct", "vy_pct", "wz_pct"), start=1):
        measured = np.interp(cmd[:, 0], tw[:, 0], tw[:, k])
        if cmd.shape[0] == 0 or np.mean(np.abs(cmd[:, k])) < _MIN_COMMAND:
            out[key] = None
        else:
            out[key] = metrics.tracking_error_pct(cmd[:, k], measured)
    return out


def summarise(record: DriveRecord, wall_s: float) -> dict[str, object]:
    """The drive's JSON figures (keys of the issue: distance_m, duration_s, sim_rtf, ...)."""
    gt = drive_window(record)
    distance = metrics.path_length_m(gt.xyz)
    duration = record.t_end_s - record.t_start_s
    result: dict[str, object] = {
        "distance_m": distance,
        "duration_s": duration,
        "sim_rtf": duration / wall_s if wall_s > 0 else None,
    }
    names = {"/wheel/odom": "wheel_odom", "/vo/odom": "vo", "/vo/odom_corrected": "vo_corrected",
             "/vo/odom_filtered": "vo_corrected_filtered", "/odometry/filtered": "fused"}
    for topic, key in names.items():
        est = record.estimates.get(topic)
        if est is None or len(est) < 2:
            continue
        try:
            result[key] = estimate_drift(gt, est, distance)
        except metrics.MetricsError as err:
            result[key] = {"error": str(err)}
    result["tracking"] = tracking(record)
    return result


def spread(results: list[dict[str, Any]]) -> dict[str, Any]:
    """Several drives' JSON objects → one: each figure becomes {median, min, max} over the
    runs (``mario drive --repeat``); text keys keep the first run's value; a figure some run
    lacks (None, or missing) is summarised over the runs that have it, None if none has."""
    out: dict[str, Any] = {}
    keys = list(dict.fromkeys(k for r in results for k in r))
    for key in keys:
        values = [r.get(key) for r in results]
        present = [v for v in values if v is not None]
        if not present:
            out[key] = None
        elif all(isinstance(v, dict) for v in present):
            out[key] = spread(present)
        elif all(isinstance(v, int | float) and not isinstance(v, bool) for v in present):
            arr = np.asarray(present, dtype=np.float64)
            out[key] = {"median": float(np.median(arr)), "min": float(arr.min()),
                        "max": float(arr.max())}
        else:
            out[key] = present[0]
    return out


def joint_figures(joints: NDArray[np.float64], kind: str, t_start_s: float,
                  t_end_s: float) -> dict[str, float]:
    """Largest steering rate and smallest wheel speed while driving, from joint samples.

    ``joints`` (N, 9): t, 4 steering angles (rad), 4 wheel rates (rad/s), as the base sent
    them on /joint_commands (``kind`` "sent") or the twin's encoders report them on
    /joint_states ("measured"). Rates are finite differences between samples.
    """
    j = joints[(joints[:, 0] >= t_start_s) & (joints[:, 0] <= t_end_s)]
    out: dict[str, float] = {}
    if j.shape[0] < 2:
        return out
    dt = np.diff(j[:, 0])
    ok = dt > 1e-6
    rates = np.abs(np.diff(j[:, 1:5], axis=0))[ok] / dt[ok, None]
    if rates.size:
        out[f"max_{kind}_steer_rate_rad_s"] = float(rates.max())
    moving = np.abs(j[:, 5:9]).max(axis=1) > 0.5  # while the base is driving
    if moving.any():
        out[f"min_{kind}_wheel_speed_rad_s"] = float(np.abs(j[moving, 5:9]).min())
    return out


#: tracking_split's groups: a command accelerating faster than this (m/s², or rad/s² for θ̇)
#: is a ramp; a servo further than SWING_RAD from its command is a steering swing.
RAMP_ACCEL = 0.02
SWING_RAD = np.radians(2.0)


def tracking_split(cmd: NDArray[np.float64], body_twist: NDArray[np.float64],
                   joint_states: NDArray[np.float64], joint_commands: NDArray[np.float64],
                   wheel_twist: Callable[[NDArray[np.float64], NDArray[np.float64]],
                                         NDArray[np.float64]]
                   ) -> dict[str, dict[str, dict[str, float]]]:
    """Table 4.1's tracking error split in two (docs/base.md, *Where the v_y error is*).

    ``cmd`` (N, 4) t, v_x, v_y, θ̇ as commanded; ``body_twist`` (M, 4) the body's true
    twist; ``joint_states`` / ``joint_commands`` (K, 9) t, 4 steering angles (rad), 4 wheel
    rates (rad/s), measured and sent; ``wheel_twist(steer, rates)`` the base's forward
    kinematics (``mario_base.odometry.twist_from_wheels`` with its parameters).
    Per axis (``vx``, ``vy``, ``wz``), the body against the command (Table 4.1's figure),
    the wheels against the command (the twist the measured joints give) and the body
    against its wheels, each in points of the command's mean |value| (the unit of
    :func:`metrics.tracking_error_pct`), summed over
    every command and over three groups that add up to it: ``ramps`` (the command
    accelerating), ``swings`` (a servo more than 2° from its command) and ``steady``.
    An axis the command did not exercise is left out.
    """
    arrays = {"cmd": cmd, "body_twist": body_twist, "joint_states": joint_states,
              "joint_commands": joint_commands}
    for name, a in arrays.items():
        need = 4 if name in ("cmd", "body_twist") else 9
        if a.ndim != 2 or a.shape[1] != need or a.shape[0] < 2 or not np.isfinite(a).all():
            msg = f"tracking_split: {name} must be finite (N >= 2, {need}), got {a.shape}"
            raise metrics.MetricsError(msg)
    t = cmd[:, 0]

    def at(a: NDArray[np.float64], k: int) -> NDArray[np.float64]:
        return np.interp(t, a[:, 0], a[:, k])

    body = np.stack([at(body_twist, k) for k in (1, 2, 3)], axis=1)
    steer = np.stack([at(joint_states, k) for k in range(1, 5)], axis=1)
    rates = np.stack([at(joint_states, k) for k in range(5, 9)], axis=1)
    wheels = np.array([wheel_twist(s, r) for s, r in zip(steer, rates, strict=True)])
    sent = np.stack([at(joint_commands, k) for k in range(1, 5)], axis=1)
    accel = np.abs(np.gradient(cmd[:, 1:], t, axis=0))
    swing = np.abs(steer - sent).max(axis=1) > SWING_RAD
    groups = {"all": np.ones(t.size, dtype=bool), "swings": swing}
    out: dict[str, dict[str, dict[str, float]]] = {}
    for k, axis in enumerate(("vx", "vy", "wz")):
        c = cmd[:, 1 + k]
        scale = float(np.mean(np.abs(c)))
        if scale < _MIN_COMMAND:
            continue
        ramp = (accel[:, k] > RAMP_ACCEL) & ~swing
        parts = {**groups, "ramps": ramp, "steady": ~swing & ~ramp}
        w_err = np.abs(wheels[:, k] - c)
        b_err = np.abs(body[:, k] - wheels[:, k])
        c_err = np.abs(body[:, k] - c)
        out[axis] = {name: {"share_of_commands": float(g.mean()),
                            "body_vs_command": float(c_err[g].sum() / t.size / scale * 100),
                            "wheels_vs_command": float(w_err[g].sum() / t.size / scale * 100),
                            "body_vs_wheels": float(b_err[g].sum() / t.size / scale * 100)}
                     for name, g in parts.items()}
    return out


def _yaw_unwrapped(traj: Trajectory) -> NDArray[np.float64]:
    x, y, z, w = traj.quat_xyzw.T
    return np.unwrap(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def heading_segments(gt: Trajectory, estimates: dict[str, Trajectory],
                     min_rate_rad_s: float = 0.05, merge_s: float = 0.5,
                     min_turn_s: float = 1.0, pad_s: float = 0.5) -> list[dict[str, Any]]:
    """Each estimate's heading error gained turn by turn and straight by straight
    (docs/fusion.md, *Turn by turn*).

    A turn is where the ground truth's yaw rate exceeds ``min_rate_rad_s`` for at least
    ``min_turn_s`` (runs closer than ``merge_s`` joined), widened by ``pad_s`` at both ends
    (an estimate that lags the truth in a turn, as the twin's wheels do in spot turns,
    gets its turn back only after the truth has stopped turning); the straights are what
    lies between. Per segment: its kind, start and end (s), the true heading change (rad),
    the distance driven (m) and, per estimate, the heading error it gained over the
    segment (mrad: its own heading change minus the true one, over the part of the
    segment the estimate covers).
    """
    if len(gt) < 3:
        msg = f"heading_segments needs >= 3 ground-truth samples, got {len(gt)}"
        raise metrics.MetricsError(msg)
    t = gt.t_s
    yaw = _yaw_unwrapped(gt)
    rate = np.abs(np.gradient(yaw, t))
    turning = rate > min_rate_rad_s
    runs: list[list[float]] = []
    for start, end in _runs(turning):
        if runs and t[start] - runs[-1][1] < merge_s:
            runs[-1][1] = float(t[end])
        else:
            runs.append([float(t[start]), float(t[end])])
    turns = [(a, b) for a, b in runs if b - a >= min_turn_s]
    edges = [float(t[0])]
    for i, (a, b) in enumerate(turns):  # widened, never past the middle of a straight
        before = 0.5 * (a + turns[i - 1][1]) if i else float(t[0])
        after = 0.5 * (b + turns[i + 1][0]) if i + 1 < len(turns) else float(t[-1])
        edges += [max(a - pad_s, before), min(b + pad_s, after)]
    edges.append(float(t[-1]))
    dist = metrics.cumulative_distance_m(gt.xyz)
    est_yaw = {name: (e.t_s, _yaw_unwrapped(e)) for name, e in estimates.items() if len(e) >= 2}
    out: list[dict[str, Any]] = []
    for k in range(len(edges) - 1):
        a, b = edges[k], edges[k + 1]
        if b <= a:
            continue
        true = float(np.interp(b, t, yaw) - np.interp(a, t, yaw))
        errors = {}
        for name, (te, ye) in est_yaw.items():
            lo, hi = max(a, float(te[0])), min(b, float(te[-1]))
            if hi > lo:
                change = np.interp(hi, te, ye) - np.interp(lo, te, ye)
                truth = np.interp(hi, t, yaw) - np.interp(lo, t, yaw)
                errors[name] = float((change - truth) * 1000.0)
        out.append({"kind": "turn" if k % 2 == 1 else "straight", "t0_s": a, "t1_s": b,
                    "turn_rad": true,
                    "distance_m": float(np.interp(b, t, dist) - np.interp(a, t, dist)),
                    "error_mrad": errors})
    return out



def heading_growth(gt: Trajectory, est: Trajectory, stated_rate_var: NDArray[np.float64],
                   horizons_s: tuple[float, ...] = (10.0, 30.0, 100.0)
                   ) -> list[dict[str, float]]:
    """How fast an estimate's heading error grows, against what its samples state
    (docs/fusion.md, *VO's yaw rate has no bias*).

    ``stated_rate_var`` (N,): each of ``est``'s samples' stated yaw-rate variance ((rad/s)²,
    the twist covariance's yaw entry; a negative or non-finite one counts as 0) over the
    span since the sample before. Per horizon h, over every window [t, t + h] of the
    estimate's stamps inside the ground truth: the RMS change of the heading error
    (``actual_rad``) and the square root of the mean summed stated variance × dt²
    (``stated_rad``): equal for an unbiased source whose per-sample errors are independent
    and as large as stated. A horizon longer than the drive is left out.
    """
    t = est.t_s
    inside = (t >= gt.t_s[0]) & (t <= gt.t_s[-1])
    var = np.asarray(stated_rate_var, dtype=np.float64)
    if var.shape != t.shape:
        msg = f"stated_rate_var has shape {var.shape}, the estimate {t.shape}"
        raise metrics.MetricsError(msg)
    dt = np.diff(t, prepend=t[0])
    stated = np.cumsum(np.where(np.isfinite(var) & (var > 0.0), var, 0.0) * dt * dt)[inside]
    t = t[inside]
    if t.size < 2:
        return []
    true_yaw = np.interp(t, gt.t_s, _yaw_unwrapped(gt))
    error = _yaw_unwrapped(est)[inside] - true_yaw
    out = []
    for h in horizons_s:
        end = np.searchsorted(t, t + h)
        ok = end < t.size
        if not ok.any():
            continue
        change = error[end[ok]] - error[ok]
        out.append({"horizon_s": float(h),
                    "actual_rad": float(np.sqrt(np.mean(change ** 2))),
                    "stated_rad": float(np.sqrt(np.mean(stated[end[ok]] - stated[ok]))),
                    "windows": int(ok.sum())})
    return out

def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(first, last) indices of each run of True."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.r_[idx[0], idx[breaks + 1]]
    ends = np.r_[idx[breaks], idx[-1]]
    return list(zip(starts.tolist(), ends.tolist(), strict=True))
