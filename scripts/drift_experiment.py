"""Thesis Table 7.2 / 7.3 on our drives: train ANFIS and RBF for both targets, score held-out.

    uv run python scripts/drift_experiment.py --train out/train_* --val out/val_* \\
        --test out/test_* --out reports/drift_experiment [--cases]

Writes one model file per (kind, target) into --out, ``table.md`` (Table 7.2 training RMSE,
Table 7.3 raw vs corrected vs Filtered average drift and reduction %, per held-out drive)
and ``results.json``. Training and test drives must be different routes and seeds.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mario_drift.dataset import THESIS_INPUTS
from mario_drift.model import load_model
from mario_drift.training import TrainOptions, train_model
from mario_tools.drift_eval import evaluate_bag
from mario_tools.output import _clean, progress
from mario_tools.train_drift import load_samples, rmse_table

KINDS = ("anfis", "rbf")
TARGETS = ("thesis", "increment")


def main() -> int:
    """Train, evaluate, write the tables."""
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--train", nargs="+", required=True)
    p.add_argument("--val", nargs="*", default=[])
    p.add_argument("--test", nargs="+", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--cases", action="store_true", help="also the Table 8.1 fusion chains")
    p.add_argument("--inputs", default=",".join(THESIS_INPUTS))
    p.add_argument("--models", default=None, metavar="DIR",
                   help="score the models an earlier run wrote into DIR instead of training")
    a = p.parse_args()
    overlap = {Path(b).name for b in a.train} & {Path(b).name for b in a.test}
    if overlap:
        print(f"training and test drives overlap: {sorted(overlap)}", file=sys.stderr)
        return 2
    inputs = tuple(n for n in a.inputs.split(",") if n)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict = {"train": a.train, "val": a.val, "test": a.test, "inputs": list(inputs),
                     "models": {}}
    md = ["# Drift corrector: training fit (Table 7.2) and held-out drives (Table 7.3)", "",
          f"Training drives: {', '.join(Path(b).name for b in a.train)}; validation: "
          f"{', '.join(Path(b).name for b in a.val) or 'none'}; inputs: {', '.join(inputs)}.",
          ""]
    for target in TARGETS:
        if a.models:
            train, val = {}, {}
        else:
            train, _ = load_samples(a.train, target, inputs)
            val, _ = load_samples(a.val, target, inputs) if a.val else ({}, {})
        for kind in KINDS:
            name = f"{kind}_{target}"
            if a.models:
                model = load_model(Path(a.models) / f"{name}.json")
                rmse = model.provenance.get("rmse", {})
            else:
                progress(f"training {name}")
                res = train_model(kind, target, inputs, train, val, TrainOptions(), {
                    "command": "scripts/drift_experiment.py " + " ".join(sys.argv[1:]),
                    "samples": int(sum(len(v) for v in train.values()))})
                res.model.save(out / f"{name}.json")
                model, rmse = res.model, res.rmse
            entry = {"rmse": rmse, "drives": {}}
            md += [f"## {name}", "", "```", rmse_table(rmse, kind), "```", ""]
            for b in a.test:
                progress(f"  {name} on {b}")
                entry["drives"][Path(b).name] = evaluate_bag(model, b, True, a.cases)
            results["models"][name] = entry
    md += table_7_3(results, a.cases)
    (out / "table.md").write_text("\n".join(md) + "\n", encoding="utf8")
    (out / "results.json").write_text(json.dumps(_clean(results), indent=1), encoding="utf8")
    print("\n".join(md))
    return 0


def table_7_3(results: dict, cases: bool) -> list[str]:
    """Markdown rows: per test drive, raw SVO and each model's corrected / Filtered drift."""
    names = list(results["models"])
    lines = ["## Held-out drives (Table 7.3): 3-D average drift, m (reduction %)", "",
             "| drive | dist m | SVO | " + " | ".join(names) + " |",
             "| --- | ---: | ---: | " + " | ".join("---:" for _ in names) + " |"]
    drives = list(next(iter(results["models"].values()))["drives"])
    for d in drives:
        first = results["models"][names[0]]["drives"][d]
        row = f"| {d} | {first['distance_m']:.1f} | {first['vo']['rmse_3d_m']:.3f} |"
        for n in names:
            c = results["models"][n]["drives"][d]["vo_corrected"]
            row += f" {c['rmse_3d_m']:.3f} ({c['reduction_3d_pct']:+.1f} %) |"
        lines.append(row)
        row = f"| {d}, Filtered | | |"
        for n in names:
            c = results["models"][n]["drives"][d]["vo_corrected_filtered"]
            row += f" {c['rmse_3d_m']:.3f} ({c['reduction_3d_pct']:+.1f} %) |"
        lines.append(row)
    lines += ["", "2-D average drift, m (reduction %):", "",
              "| drive | SVO | " + " | ".join(names) + " |",
              "| --- | ---: | " + " | ".join("---:" for _ in names) + " |"]
    for d in drives:
        first = results["models"][names[0]]["drives"][d]
        row = f"| {d} | {first['vo']['rmse_2d_m']:.3f} |"
        for n in names:
            c = results["models"][n]["drives"][d]["vo_corrected"]
            row += f" {c['rmse_2d_m']:.3f} ({c['reduction_2d_pct']:+.1f} %) |"
        lines.append(row)
    if cases:
        lines += ["", "## Table 8.1 chains (2-D / 3-D average drift, max)", ""]
        for n in names:
            for d in drives:
                r = results["models"][n]["drives"][d]
                for case in ("SVO+WO+IMU", "SVO_corr-Filtered+WO+IMU"):
                    c = r[case]
                    lines.append(f"- {n}, {d}, {case}: 2-D {c['rmse_2d_m']:.3f} m "
                                 f"({c['err_2d_pct']:.2f} %), 3-D {c['rmse_3d_m']:.3f} m "
                                 f"({c['err_3d_pct']:.2f} %), max {c['max_m']:.3f} m")
    return lines


if __name__ == "__main__":
    sys.exit(main())
