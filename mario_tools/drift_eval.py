"""Score drift models on held-out drives (thesis Table 7.3) and the Table 8.1 best case.

  mario eval-drift MODEL BAG...            # raw vs corrected (vs Filtered) average drift
  mario eval-drift MODEL BAG... --cases    # + SVO + WO + IMU vs SVO_corr-Filtered + WO + IMU

Each BAG is a recorded camera drive. The corrected VO is recomputed offline from the bag's
/vo/odom and /vo/quality with the same code the corrector node runs, so one recording
scores any number of models. Average drift is the RMSE of position over all VO samples
(eq 6.6), 3-D and 2-D; reduction % = (raw - corrected) / raw.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from mario_drift.model import DriftModel
from mario_tools.output import emit, progress

PROG = "mario eval-drift"


def _drift(gt: Any, est: Any) -> dict[str, float]:
    from mario_tools.evaluate import score

    s = score(gt, est)
    return {k: s[k] for k in ("rmse_2d_m", "rmse_3d_m", "err_2d_pct", "err_3d_pct", "max_m")}


def reduction_pct(raw: float, corrected: float) -> float:
    """Drift reduction, % of the raw drift (Table 7.3)."""
    return 100.0 * (raw - corrected) / raw if raw > 0 else float("nan")


def evaluate_bag(model: DriftModel, bag: str | Path, filtered: bool = True,
                 cases: bool = False) -> dict[str, Any]:
    """Raw VO, corrected VO, (Filtered), and with ``cases`` the two fusion chains."""
    from mario_tools.drift_data import (
        corrected_trajectory,
        filtered_records,
        fused_trajectory,
        read_drive,
        records_trajectory,
    )

    log = read_drive(str(bag))
    corr = corrected_trajectory(log, model)
    out: dict[str, Any] = {"distance_m": log.gt.path_length_m(), "frames": len(log.vo),
                           "vo": _drift(log.gt, log.vo), "vo_corrected": _drift(log.gt, corr)}
    feats = log.features_at_poses(model.inputs)
    _, outside = model.ratios(feats[~(feats != feats).any(axis=1)])
    out["clipped_frames_pct"] = 100.0 * float(outside.mean()) if len(outside) else 0.0
    filt = None
    if filtered or cases:
        filt = filtered_records(bag, corr)
        out["vo_corrected_filtered"] = _drift(log.gt, records_trajectory(filt))
    for key in ("vo_corrected", "vo_corrected_filtered"):
        if key in out:
            out[key]["reduction_3d_pct"] = reduction_pct(out["vo"]["rmse_3d_m"],
                                                         out[key]["rmse_3d_m"])
            out[key]["reduction_2d_pct"] = reduction_pct(out["vo"]["rmse_2d_m"],
                                                         out[key]["rmse_2d_m"])
    if cases:
        out["SVO+WO+IMU"] = _drift(log.gt, fused_trajectory(bag, None))
        # the Filtered stage's own messages, as the main filter reads /vo/odom_filtered in
        # the graph (until 25 Dec: its poses at VO's stamps with raw VO's rate and covariance)
        assert filt is not None
        out["SVO_corr-Filtered+WO+IMU"] = _drift(log.gt, fused_trajectory(bag, None,
                                                                          vo_records=filt))
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``mario eval-drift``."""
    parser.add_argument("model", help="drift model file ('default': the shipped one)")
    parser.add_argument("bags", nargs="+", metavar="BAG", help="recorded camera drives")
    parser.add_argument("--no-filtered", action="store_true", help="skip the Filtered stage")
    parser.add_argument("--cases", action="store_true",
                        help="also the Table 8.1 chains SVO + WO + IMU (raw vs corrected)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    """Entry point of ``mario eval-drift``."""
    from mario_drift.errors import DriftError
    from mario_drift.model import load_model
    from mario_tools.bag._cli import fail
    from mario_tools.bag.errors import BagError
    from mario_tools.evaluate import EvalError

    try:
        model = load_model(None if args.model == "default" else args.model)
        result: dict[str, Any] = {"model": args.model, "kind": model.kind,
                                  "target": model.target, "drives": {}}
        for b in args.bags:
            progress(f"{PROG}: {b}")
            result["drives"][Path(b).name] = evaluate_bag(model, b, not args.no_filtered,
                                                          args.cases)
    except (BagError, EvalError, DriftError) as err:
        return fail(PROG, err)
    emit(result, args.json, format_table)
    return 0


def format_table(result: dict[str, Any]) -> str:
    """Table 7.3-style rows: raw / corrected / Filtered 3-D average drift and reduction."""
    head = (f"{'drive':<28}{'dist m':>8}{'SVO m':>9}{'corr m':>9}{'red %':>8}"
            f"{'filt m':>9}{'red %':>8}{'clip %':>8}")
    lines = [f"{result['kind']} model, target {result['target']} (3-D average drift, eq 6.6)",
             head, "-" * len(head)]
    for name, r in result["drives"].items():
        c = r["vo_corrected"]
        f = r.get("vo_corrected_filtered", {})
        lines.append(f"{name:<28}{r['distance_m']:>8.1f}{r['vo']['rmse_3d_m']:>9.3f}"
                     f"{c['rmse_3d_m']:>9.3f}{c['reduction_3d_pct']:>8.1f}"
                     f"{f.get('rmse_3d_m', float('nan')):>9.3f}"
                     f"{f.get('reduction_3d_pct', float('nan')):>8.1f}"
                     f"{r['clipped_frames_pct']:>8.1f}")
        for case in ("SVO+WO+IMU", "SVO_corr-Filtered+WO+IMU"):
            if case in r:
                lines.append(f"  {case:<26} 2-D {r[case]['rmse_2d_m']:.3f} m "
                             f"({r[case]['err_2d_pct']:.2f} %), 3-D {r[case]['rmse_3d_m']:.3f} m,"
                             f" max {r[case]['max_m']:.3f} m")
    return "\n".join(lines)
