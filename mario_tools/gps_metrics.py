"""GPS figures of a drive (thesis 8.4): fix quality, error where each alley is left, outages.

Pure (numpy; the plot uses matplotlib). Inputs are the drive's arrays: ``fixes`` (K, 3) of
/gps/fix as [t s, NavSatStatus status, horizontal variance m²], ground truth and the fused
estimate as :class:`mario_tools.metrics.Trajectory`. Quality: NO_FIX → ``none``; GBAS
(differential) with σ ≤ 5 cm → ``rtk``; other GBAS → ``float``; FIX/SBAS → ``single``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mario_tools.metrics import Trajectory

_RTK_MAX_STD_M = 0.05
QUALITY_CODES = {"none": 0, "single": 1, "float": 2, "rtk": 3}


def fix_quality(status: NDArray[np.float64], h_var_m2: NDArray[np.float64]) -> NDArray[np.int_]:
    """(K,) quality code per fix (QUALITY_CODES) from status and horizontal variance."""
    q = np.where(status < 0, 0, 1)
    gbas = status >= 2
    q = np.where(gbas & (h_var_m2 <= _RTK_MAX_STD_M ** 2), 3, np.where(gbas, 2, q))
    return q.astype(int)


def _error_2d(gt: Trajectory, fused: Trajectory, t_s: NDArray[np.float64]) -> NDArray[np.float64]:
    g = gt.at(t_s).xyz
    f = fused.at(t_s).xyz
    return np.hypot(f[:, 0] - g[:, 0], f[:, 1] - g[:, 1])


def _inside(traj: Trajectory, t0: float, t1: float) -> NDArray[np.float64]:
    t = traj.t_s
    return t[(t >= max(t0, traj.t_s[0])) & (t <= min(t1, traj.t_s[-1]))]


def row_end_times(gt: Trajectory, row_length_m: float) -> list[float]:
    """Times the robot leaves an alley (rows span x ∈ [0, L]): x crosses L going +x or 0
    going −x, after having been inside for at least 2 m."""
    x = gt.xyz[:, 0]
    out = []
    inside_since = None
    for k in range(1, len(x)):
        if 1.0 < x[k] < row_length_m - 1.0 and inside_since is None:
            inside_since = k
        if inside_since is not None and ((x[k - 1] <= row_length_m < x[k])
                                         or (x[k - 1] >= 0.0 > x[k])):
            out.append(float(gt.t_s[k]))
            inside_since = None
    return out


def _headland_rtk(f: NDArray[np.float64], q: NDArray[np.int_], t_end_s: float, gt: Trajectory,
                  fused: Trajectory) -> dict[str, float | None]:
    """After the robot leaves an alley at ``t_end_s``: seconds to the first RTK fix
    (``rtk_after_s``) and the fused error at the last fix of that unbroken RTK run
    (``rtk_error_m``: the estimate the headland's RTK hands to the next alley); None
    without RTK before the drive ends."""
    after = np.flatnonzero((f[:, 0] > t_end_s) & (q == QUALITY_CODES["rtk"]))
    if len(after) == 0:
        return {"rtk_after_s": None, "rtk_error_m": None}
    first = last = int(after[0])
    while last + 1 < len(q) and q[last + 1] == QUALITY_CODES["rtk"]:
        last += 1
    ts = np.array([min(max(float(f[last, 0]), fused.t_s[0]), fused.t_s[-1])])
    return {"rtk_after_s": float(f[first, 0] - t_end_s),
            "rtk_error_m": float(_error_2d(gt, fused, ts)[0])}


def gps_figures(fixes: NDArray[np.float64], gt: Trajectory, fused: Trajectory | None,
                t_start_s: float, t_end_s: float,
                row_length_m: float | None = None) -> dict[str, Any]:
    """``gps``, ``outages`` and (orchard routes) ``row_ends`` figures of the drive JSON."""
    out: dict[str, Any] = {}
    f = fixes[(fixes[:, 0] >= t_start_s) & (fixes[:, 0] <= t_end_s)] if len(fixes) else fixes
    if len(f) == 0:
        out["gps"] = {"fixes": 0, "fix_fraction": None, "rtk_fraction": None}
        return out
    q = fix_quality(f[:, 1], f[:, 2])
    counts = {name: int(np.sum(q == code)) for name, code in QUALITY_CODES.items()}
    out["gps"] = {"fixes": len(f), "fix_fraction": float(np.mean(q > 0)),
                  "rtk_fraction": float(np.mean(q == 3)), "counts": counts}
    # Outages: spans between usable fixes (no fix at all), from the fix stream.
    good_t = f[q > 0, 0]
    edges = np.concatenate([[t_start_s], good_t, [t_end_s]])
    gaps = np.diff(edges)
    k = int(np.argmax(gaps))
    longest = float(gaps[k])
    worst = math.nan
    if fused is not None and len(fused) > 1:
        worst_all = 0.0
        for j in np.flatnonzero(gaps > 1.0):
            ts = _inside(fused, float(edges[j]), float(edges[j + 1]))
            if len(ts):
                worst_all = max(worst_all, float(_error_2d(gt, fused, ts).max()))
        worst = worst_all
    out["outages"] = {"longest_s": longest, "worst_error_m": worst,
                      "count": int(np.sum(gaps > 1.0))}
    if row_length_m is not None and fused is not None and len(fused) > 1:
        ends = [t for t in row_end_times(gt, row_length_m) if t_start_s <= t <= t_end_s]
        per = []
        for t in ends:
            ts = np.array([min(max(t, fused.t_s[0]), fused.t_s[-1])])
            row: dict[str, Any] = {"t_s": t - t_start_s,
                                   "error_m": float(_error_2d(gt, fused, ts)[0])}
            row.update(_headland_rtk(f, q, t, gt, fused))
            per.append(row)
        rtk_errors = [p["rtk_error_m"] for p in per if p["rtk_error_m"] is not None]
        out["row_ends"] = {"max_error_m": max((p["error_m"] for p in per), default=None),
                           "max_rtk_error_m": max(rtk_errors, default=None),
                           "per_row_end": per}
    if fused is not None and len(fused) > 1:
        ts = _inside(fused, t_start_s, t_end_s)
        e = _error_2d(gt, fused, ts)
        steps = np.hypot(*np.diff(fused.at(ts).xyz[:, :2] - gt.at(ts).xyz[:, :2], axis=0).T)
        out["gps"]["fused_max_error_m"] = float(e.max()) if len(e) else None
        out["gps"]["largest_step_jump_m"] = float(steps.max()) if len(steps) else None
    return out


def plot_fix_quality(path: Path, fixes: NDArray[np.float64], gt: Trajectory,
                     fused: Trajectory | None, t_start_s: float, t_end_s: float) -> Path:
    """The route coloured by fix quality, and the fused 2-D error along it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = fixes[(fixes[:, 0] >= t_start_s) & (fixes[:, 0] <= t_end_s)]
    q = fix_quality(f[:, 1], f[:, 2]) if len(f) else np.zeros(0, dtype=int)
    pos = gt.at(np.clip(f[:, 0], gt.t_s[0], gt.t_s[-1])).xyz if len(f) else np.zeros((0, 3))
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(9, 8), height_ratios=(2, 1))
    colours = {0: "tab:red", 1: "tab:orange", 2: "gold", 3: "tab:green"}
    for name, code in QUALITY_CODES.items():
        sel = q == code
        ax.scatter(pos[sel, 0], pos[sel, 1], s=8, c=colours[code], label=f"{name} ({sel.sum()})")
    if fused is not None and len(fused):
        keep = (fused.t_s >= t_start_s) & (fused.t_s <= t_end_s)
        ax.plot(fused.xyz[keep, 0], fused.xyz[keep, 1], "b-", lw=0.8, label="fused")
        ts = fused.t_s[keep]
        ts = ts[(ts >= gt.t_s[0]) & (ts <= gt.t_s[-1])]
        ax2.plot(ts - t_start_s, _error_2d(gt, fused, ts), "b-", lw=1)
    for t, code in zip(f[:, 0], q, strict=True):
        ax2.axvspan(t - t_start_s, t - t_start_s + 0.2, color=colours[int(code)], alpha=0.15, lw=0)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=8, loc="best")
    ax.set_title("GPS fix quality along the route (sky view)")
    ax2.set_xlabel("time since start (s)")
    ax2.set_ylabel("fused 2-D error (m)")
    ax2.grid(True, alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def navsat_overrides(twin_params: dict[str, Any]) -> dict[str, Any]:
    """navsat parameters for a drive: the datum at the twin's spawn (lat, lon, spawn yaw), so
    navsat's world frame is the drive's odom frame (ground truth's frame)."""
    from mario_sim.gps_model import WgsDatum
    from mario_sim.sensor_models import GeodeticDatum

    d = GeodeticDatum()
    lat0 = float(twin_params.get("datum_latitude_deg", d.latitude_deg))
    lon0 = float(twin_params.get("datum_longitude_deg", d.longitude_deg))
    alt0 = float(twin_params.get("datum_altitude_m", d.altitude_m))
    x, y = float(twin_params.get("spawn_x_m", 0.0)), float(twin_params.get("spawn_y_m", 0.0))
    lat, lon, _ = WgsDatum(lat0, lon0, alt0).to_geodetic(np.array([x, y, 0.0]))
    return {"navsat.datum": [lat, lon, float(twin_params.get("spawn_yaw_rad", 0.0))],
            "navsat.wait_for_datum": True}


def gps_drive_setup(args: Any, camera: bool, overrides: dict[str, Any],
                    enable: list[str]) -> str:
    """``mario drive --gps sky_view``: the twin's sky-view GPS, navsat with the spawn as its
    datum, and the fusion config with GPS (unless --fusion names one). Returns that config."""
    overrides["twin.gps_model"] = args.gps
    spawn = {k[len("twin."):]: v for k, v in overrides.items() if k.startswith("twin.")}
    overrides.update(navsat_overrides(spawn))
    # lockstep: navsat answers every fix before the twin's /clock, so the filter's cycle on
    # that tick has the fix in every run (else same-seed drives differed by 5 cm at fixes)
    overrides["navsat.lockstep"] = True
    overrides["twin.lockstep_topics"] = [*overrides["twin.lockstep_topics"], "/navsat/status:0"]
    listeners = 2 + (1 if args.record else 0)  # navsat, the drive's monitor, a recorder
    overrides["twin.wait_for_subscribers"] = [*overrides["twin.wait_for_subscribers"],
                                              f"/gps/fix:{listeners}"]
    enable.append("navsat")
    return args.fusion or ("svo_wo_imu_gps" if camera else "wo_imu_gps")


def drive_gps_figures(args: Any, record: Any, monitor: Any, world: str,
                      report_dir: Path | None) -> dict[str, Any]:
    """The drive JSON's gps / outages / row_ends, and gps_quality.png in ``report_dir``."""
    from mario_tools.drive_metrics import drive_window

    fixes = np.array(getattr(monitor, "gps_fixes", []), dtype=np.float64).reshape(-1, 3)
    gt = drive_window(record)
    fused = record.estimates.get("/odometry/filtered")
    if fused is not None and len(fused) < 2:
        fused = None
    row_length = None
    if world == "orchard" and args.route.startswith("orchard-loop"):
        from mario_teleop.routes import parse_route

        row_length = float(parse_route(args.route).row_length_m)
    out = gps_figures(fixes, gt, fused, record.t_start_s, record.t_end_s, row_length)
    if report_dir is not None and len(fixes):
        plot_fix_quality(report_dir / "gps_quality.png", fixes, gt, fused, record.t_start_s,
                         record.t_end_s)
    return out
