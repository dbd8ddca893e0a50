"""Run stereo VO on a KITTI-layout folder and score it against its poses.

DIR holds image_0/ + image_1/ (or image_l/ + image_r/), calib.txt (P0, P1) and poses.txt (or
poses/NN.txt). Prints the KITTI metric (translational %, rotational deg/m over 100-800 m
segments, or 5-50 m segments when the path is shorter), ATE (position RMSE raw and after an
SE(3) Umeyama alignment) and milliseconds per frame.

``--seeds N`` runs VO N times on the same images with RANSAC seeds 0..N-1 and reports each
figure as {median, min, max} (the shape of ``mario drive --repeat``): on the twin's few
matches per frame a drive's VO drift moves by a factor of 2-3 with the seed alone, so a
change is judged on the spread, not on one run. ``--set NAME=VALUE`` overrides any VO
parameter (the node's names, docs/vo.md), e.g. ``--set inlier_threshold_px=1.0``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from mario_tools.output import emit, progress


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """CLI options of ``mario vo-eval``."""
    parser.add_argument("dir", type=Path, help="KITTI odometry layout folder")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", type=Path, default=None, metavar="OUT.png",
                        help="write a top-view plot of the estimate and the ground truth")
    parser.add_argument("--max-frames", type=int, default=None, help="use the first N pairs")
    parser.add_argument("--step", type=int, default=None,
                        help="segment start spacing in frames (default 10, or 1 below 500 frames)")
    parser.add_argument("--half-resolution", choices=("on", "off"), default=None,
                        help="override the VoParams default")
    parser.add_argument("--window", type=int, default=None, metavar="N",
                        help="windowed refinement over the last N poses (0 = off; default: "
                             "VoParams.window_size)")
    parser.add_argument("--threads", type=int, default=1,
                        help="OpenCV threads (default 1: the one-core figure)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        dest="settings", help="override a VO parameter (repeatable)")
    parser.add_argument("--seeds", type=int, default=None, metavar="N",
                        help="run N times with RANSAC seeds 0..N-1; figures become "
                             "{median, min, max}")


def parse_settings(items: list[str]) -> dict[str, Any]:
    """``NAME=VALUE`` strings → a VO parameter mapping (values read as YAML scalars, as a
    parameter file would give them); raises ValueError naming a malformed item."""
    from mario_tools.ros_yaml import load_yaml

    out: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name.strip() or not text.strip():
            msg = f"--set expects NAME=VALUE, got {item!r}"
            raise ValueError(msg)
        value = load_yaml(text)
        if not isinstance(value, bool | int | float):
            msg = f"--set {name.strip()}: {text!r} is not a number or true/false"
            raise ValueError(msg)
        out[name.strip()] = value
    return out


def evaluate_sequence(root: Path, max_frames: int | None = None, step: int | None = None,
                      overrides: dict[str, Any] | None = None) -> tuple[dict[str, Any], np.ndarray,
                                                                       np.ndarray | None]:
    """Run VO over the folder; returns (result dict, estimated poses (N, 4, 4), gt or None)."""
    from mario_vo.errors import EvaluationError
    from mario_vo.evaluation import (
        absolute_trajectory_error,
        frame_offset,
        kitti_segment_errors,
        lengths_for,
        straight_heading_drift,
    )
    from mario_vo.kitti import load_sequence
    from mario_vo.odometry import StereoOdometry
    from mario_vo.params import VoParams

    seq = load_sequence(root)
    n = len(seq) if max_frames is None else min(len(seq), max_frames)
    vo = StereoOdometry(seq.camera, VoParams.from_mapping(overrides or {}))
    poses, ms, inl, eps, fails = [], [], [], [], []
    t0 = time.perf_counter()
    for k, (left, right) in enumerate(seq.pairs()):
        if k >= n:
            break
        res = vo.process(left, right)
        poses.append(res.pose)
        if k > 0:
            ms.append(res.ms)
            if res.failed:
                fails.append(f"{k}: {res.reason}")
            else:
                inl.append(res.inlier_pct)
                eps.append(res.reprojection_error_px)
    est = np.array(poses)
    result: dict[str, Any] = {
        "dir": str(root), "frames": n, "window_size": vo.params.window_size,
        "seed": vo.params.seed,
        "image_size": [seq.camera.width, seq.camera.height],
        "failed_frames": len(fails), "failures": fails[:10],
        "ms_median": float(np.median(ms)) if ms else None,
        "ms_p95": float(np.percentile(ms, 95)) if ms else None,
        "wall_s": time.perf_counter() - t0,
        "inlier_pct_mean": float(np.mean(inl)) if inl else None,
        "reprojection_error_px_mean": float(np.mean(eps)) if eps else None,
    }
    gt = None
    if seq.poses is not None:
        gt = seq.poses[:n]
        ate = absolute_trajectory_error(est, gt)
        lengths = lengths_for(ate.path_length_m)
        step = step if step is not None else (10 if n >= 500 else 1)
        result["path_length_m"] = ate.path_length_m
        result["ate_rmse_m"] = ate.rmse_m
        result["ate_rmse_aligned_m"] = ate.rmse_aligned_m
        result["final_error_m"] = ate.final_error_m
        if lengths:
            seg = kitti_segment_errors(est, gt, lengths, step)
            result["kitti"] = {
                "t_err_pct": seg.t_err_pct, "r_err_deg_per_m": seg.r_err_deg_per_m,
                "segments": seg.segments, "lengths_m": list(lengths), "step_frames": step,
                "per_length": {f"{L:g}": {"t_err_pct": t, "r_err_deg_per_m": r}
                               for L, (t, r) in seg.per_length.items()},
            }
            try:
                off = frame_offset(est, gt, lengths, step)
                result["frame_offset"] = {"pitch_mrad": off.pitch_mrad,
                                          "yaw_mrad": off.yaw_mrad, "scale": off.scale,
                                          "t_err_pct_without": off.t_err_pct_without}
            except EvaluationError:
                result["frame_offset"] = None   # no steps to fit (every frame failed)
        try:
            drift = straight_heading_drift(est, gt)
            result["straight_heading_drift"] = {
                "mrad_per_m": drift.mrad_per_m, "straight_m": drift.straight_m,
                "turns_mrad": drift.turns_mrad}
        except EvaluationError:
            result["straight_heading_drift"] = None   # the path never goes straight
    return result, est, gt


def _plot(path: Path, est: np.ndarray, gt: np.ndarray | None) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 6))
    # camera frame: x right, z forward; a top view is (x, z)
    if gt is not None:
        ax.plot(gt[:, 0, 3], gt[:, 2, 3], "k-", label="ground truth")
    ax.plot(est[:, 0, 3], est[:, 2, 3], "r-", label="stereo VO")
    ax.set_xlabel("x (m, right)")
    ax.set_ylabel("z (m, forward)")
    ax.axis("equal")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _human(r: dict[str, Any]) -> str:
    lines = [f"{r['dir']}: {r['frames']} frames {r['image_size'][0]}x{r['image_size'][1]}, "
             f"{r['failed_frames']} failed"]
    if r.get("ms_median") is not None:
        lines.append(f"  time: median {r['ms_median']:.1f} ms, p95 {r['ms_p95']:.1f} ms per frame")
    if r.get("inlier_pct_mean") is not None:
        lines.append(f"  inliers {r['inlier_pct_mean']:.1f} %, reprojection error "
                     f"{r['reprojection_error_px_mean']:.3f} px (means)")
    if "kitti" in r:
        k = r["kitti"]
        lines.append(f"  KITTI metric ({k['segments']} segments of {k['lengths_m']} m): "
                     f"t_err {k['t_err_pct']:.2f} %, r_err {k['r_err_deg_per_m']:.4f} deg/m")
    if r.get("frame_offset"):
        o = r["frame_offset"]
        lines.append(f"  a constant offset of VO's steps from the ground truth's (diagnostic): "
                     f"pitch {o['pitch_mrad']:+.2f} mrad, yaw {o['yaw_mrad']:+.2f} mrad, scale "
                     f"{o['scale']:.4f}; t_err without it {o['t_err_pct_without']:.2f} %")
    if r.get("straight_heading_drift"):
        d = r["straight_heading_drift"]
        lines.append(f"  heading gained on the straights (diagnostic): {d['mrad_per_m']:+.3f} "
                     f"mrad/m over {d['straight_m']:.1f} m (+: left); in the turns "
                     f"{d['turns_mrad']:+.2f} mrad")
    if "ate_rmse_m" in r:
        lines.append(f"  ATE over {r['path_length_m']:.1f} m: {r['ate_rmse_m']:.3f} m raw, "
                     f"{r['ate_rmse_aligned_m']:.3f} m aligned, final {r['final_error_m']:.3f} m")
    for f in r["failures"]:
        lines.append(f"  failed frame {f}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``mario vo-eval``."""
    import cv2

    from mario_vo.errors import DatasetError, EvaluationError, VoParamsError

    previous = cv2.getNumThreads()
    cv2.setNumThreads(max(1, args.threads))
    try:
        overrides: dict[str, Any] = parse_settings(args.settings)
    except ValueError as err:
        progress(f"vo-eval: {err}")
        return 2
    if args.seeds is not None and (args.seeds < 1 or "seed" in overrides):
        progress("vo-eval: --seeds N needs N >= 1 and sets the seed itself (drop --set seed=)")
        return 2
    if args.half_resolution is not None:
        overrides["half_resolution"] = args.half_resolution == "on"
    if args.window is not None:
        overrides["window_size"] = args.window
    seeds = [None] if args.seeds is None else list(range(args.seeds))
    results = []
    try:
        for seed in seeds:
            run_overrides = overrides if seed is None else {**overrides, "seed": seed}
            progress(f"vo-eval: running stereo VO on {args.dir}"
                     + ("" if seed is None else f" (RANSAC seed {seed})"))
            result, est, gt = evaluate_sequence(args.dir, args.max_frames, args.step,
                                                run_overrides)
            results.append(result)
            if args.plot is not None and len(results) == 1:
                _plot(args.plot, est, gt)
                result["plot"] = str(args.plot)
    except VoParamsError as err:
        progress(f"vo-eval: {err}")
        return 2
    except (DatasetError, EvaluationError) as err:
        progress(f"vo-eval: {err}")
        return 1
    finally:
        cv2.setNumThreads(previous)
    if args.seeds is None:
        emit(results[0], args.json, _human)
        return 0
    from mario_tools.drive_metrics import spread

    summary = {"runs": len(results), "seeds": seeds, "overrides": overrides,
               **spread(results), "each": results}
    emit(summary, args.json, _human_spread)
    return 0


def _human_spread(s: dict[str, Any]) -> str:
    """Median [min, max] over the seeds of the headline figures."""
    lines = [f"{s['dir']}: {s['runs']} runs (RANSAC seeds {s['seeds'][0]}-{s['seeds'][-1]}), "
             "median [min, max]"]
    figures = [("ms_median", "ms per frame", "{:.1f}"),
               ("ate_rmse_m", "ATE raw, m", "{:.3f}"),
               ("ate_rmse_aligned_m", "ATE aligned, m", "{:.3f}"),
               ("final_error_m", "final error, m", "{:.3f}")]
    for key, label, fmt in figures:
        if isinstance(s.get(key), dict):
            d = s[key]
            lines.append(f"  {label:<16} {fmt.format(d['median'])} "
                         f"[{fmt.format(d['min'])}, {fmt.format(d['max'])}]")
    t = (s.get("kitti") or {}).get("t_err_pct")
    if isinstance(t, dict):
        lines.append(f"  {'KITTI t_err, %':<16} {t['median']:.3f} [{t['min']:.3f}, {t['max']:.3f}]")
    w = (s.get("frame_offset") or {}).get("t_err_pct_without")
    if isinstance(w, dict):
        lines.append(f"  {'t_err, % without a constant offset (diagnostic)':<16} {w['median']:.3f} "
                     f"[{w['min']:.3f}, {w['max']:.3f}]")
    h = (s.get("straight_heading_drift") or {}).get("mrad_per_m")
    if isinstance(h, dict):
        lines.append(f"  {'heading on straights, mrad/m (diagnostic)':<16} {h['median']:+.3f} "
                     f"[{h['min']:+.3f}, {h['max']:+.3f}]")
    return "\n".join(lines)
