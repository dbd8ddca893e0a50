"""Train the VO drift corrector (ANFIS or RBF, thesis ch. 7) on recorded drives.

  mario train-drift out/drive1 out/drive2 --out model.json
  mario train-drift out/d* --val out/d3 --model rbf --target increment --report reports/drift

Each BAG is a drive recorded with ``mario drive --camera ... --record``: /vo/odom,
/vo/quality and /ground_truth/odom. Samples pair each VO frame's quality (inputs, normalised
to [0, 1]) with its drift ratio (target ``thesis``: eq 7.6 on XY and Z; ``increment``:
‖Δ ground truth‖ / ‖Δ VO‖ per frame). Validation data are whole drives (``--val``, else the
last quarter of the BAGs by name); never shuffled frames of one drive. Training is numpy
(least squares + analytic gradient), no torch. ``--report DIR``: Figs 7.6-7.8 (initial and
tuned MFs, training curves, input-output surface) and a Table 7.2-style RMSE table.
"""

from __future__ import annotations

import argparse
import datetime
import sys
import time
from pathlib import Path
from typing import Any

from mario_drift.dataset import TARGETS, THESIS_INPUTS, Samples, split_by_drive, targets
from mario_drift.errors import DriftError
from mario_drift.training import TrainOptions, train_model
from mario_tools.output import emit, progress

PROG = "mario train-drift"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``mario train-drift``."""
    parser.add_argument("bags", nargs="+", metavar="BAG", help="recorded camera drives")
    parser.add_argument("--out", required=True, metavar="MODEL", help="model file to write")
    parser.add_argument("--model", choices=("anfis", "rbf"), default="anfis")
    parser.add_argument("--target", choices=TARGETS, default="thesis",
                        help="thesis: eq 7.6 ratios (XY, Z); increment: per-frame ratio")
    parser.add_argument("--val", nargs="*", default=None, metavar="BAG",
                        help="validation drives (default: the last quarter of BAGs by name)")
    parser.add_argument("--inputs", default=",".join(THESIS_INPUTS),
                        help="comma-separated /vo/quality values (default: the thesis's two)")
    parser.add_argument("--epochs", type=int, default=TrainOptions.epochs)
    parser.add_argument("--report", metavar="DIR", default=None, help="write figures here")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


class _Bar:
    """A one-line progress bar on stderr (a plain line per 10 % when not a terminal)."""

    def __init__(self, label: str, total: int) -> None:
        self.label, self.total, self._last = label, max(1, total), -1
        self.tty = sys.stderr.isatty()

    def update(self, i: int, text: str) -> None:
        frac = min(1.0, (i + 1) / self.total)
        tenth = int(frac * 10)
        if self.tty:
            bar = "#" * int(frac * 30)
            sys.stderr.write(f"\r{self.label} [{bar:<30}] {i + 1}/{self.total} {text}   ")
            sys.stderr.flush()
        elif tenth != self._last:
            progress(f"{self.label} {i + 1}/{self.total} {text}")
        self._last = tenth

    def close(self) -> None:
        if self.tty:
            sys.stderr.write("\n")


def load_samples(bags: list[str], target: str, inputs: tuple[str, ...]
                 ) -> tuple[dict[str, Samples], dict[str, Any]]:
    """Samples of every bag (by output), and per-bag counts for the provenance."""
    from mario_tools.drift_data import read_drive

    per: dict[str, list[Samples]] = {}
    info: dict[str, Any] = {}
    for b in bags:
        t0 = time.monotonic()
        log = read_drive(b)
        frames = log.frames(inputs)
        s = targets(frames, target)
        for k, v in s.items():
            per.setdefault(k, []).append(v)
        info[Path(b).name] = {"frames": len(frames), **{k: len(v) for k, v in s.items()}}
        progress(f"{PROG}: {b}: {len(frames)} frames, "
                 + ", ".join(f"{len(v)} {k} samples" for k, v in s.items())
                 + f" ({time.monotonic() - t0:.1f} s)")
    return {k: Samples.concat(v) for k, v in per.items()}, info


def run(args: argparse.Namespace) -> int:
    """Entry point of ``mario train-drift``."""
    from mario_tools.bag._cli import fail
    from mario_tools.bag.errors import BagError
    from mario_tools.evaluate import EvalError

    inputs = tuple(n.strip() for n in args.inputs.split(",") if n.strip())
    bags = list(dict.fromkeys(args.bags))
    if args.val is None:
        train_names, val_names = split_by_drive([Path(b).name for b in bags])
        val_bags = [b for b in bags if Path(b).name in val_names]
        train_bags = [b for b in bags if Path(b).name in train_names]
    else:
        val_bags = list(args.val)
        train_bags = [b for b in bags if b not in val_bags]
    if not train_bags:
        return fail(PROG, "no training drives left after taking the validation drives out")
    try:
        train, info = load_samples(train_bags, args.target, inputs)
        val, vinfo = load_samples(val_bags, args.target, inputs) if val_bags else ({}, {})
    except (BagError, EvalError, DriftError) as err:
        return fail(PROG, err)
    opts = TrainOptions(epochs=args.epochs)
    bars: dict[str, _Bar] = {}

    def on_progress(key: str, i: int, err: float, val_err: float | None) -> None:
        total = opts.epochs if args.model == "anfis" else opts.rbf_max_neurons + 1
        bar = bars.setdefault(key, _Bar(f"{args.model} {key}", total))
        bar.update(i, f"train RMSE {err:.5f}" + (f" val {val_err:.5f}" if val_err else ""))

    prov = {
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "command": "mario train-drift " + " ".join(sys.argv[2:] if len(sys.argv) > 2 else []),
        "train_bags": info, "val_bags": vinfo, "trainer": "numpy (mario_drift.training)",
        "samples": int(sum(len(v) for v in train.values())),
    }
    try:
        res = train_model(args.model, args.target, inputs, train, val, opts, prov, on_progress)
    except DriftError as err:
        for b in bars.values():
            b.close()
        return fail(PROG, err)
    for b in bars.values():
        b.close()
    path = res.model.save(args.out)
    result: dict[str, Any] = {"model": str(path), "kind": args.model, "target": args.target,
                              "inputs": list(inputs), "train_bags": train_bags,
                              "val_bags": val_bags, "rmse": res.rmse,
                              "epochs": {k: len(h.train_rmse) for k, h in res.histories.items()},
                              "best_epoch": {k: h.best_epoch for k, h in res.histories.items()}}
    if args.report:
        from mario_tools.drift_report import write_training_report

        files = write_training_report(Path(args.report), res, train, val)
        result["report"] = [str(f) for f in files]
    emit(result, args.json, _human)
    return 0


def _human(r: dict[str, Any]) -> str:
    lines = [f"wrote {r['model']} ({r['kind']}, target {r['target']}, inputs {r['inputs']})",
             rmse_table(r["rmse"], r["kind"])]
    if "report" in r:
        lines.append(f"report: {len(r['report'])} files in {Path(r['report'][0]).parent}")
    return "\n".join(lines)


def rmse_table(rmse: dict[str, dict[str, float]], kind: str) -> str:
    """Table 7.2-style: RMSE of the trained model on its training samples (m/m), per output."""
    head = f"{'output':<14}{'train RMSE':>12}{'samples':>9}{'val RMSE':>11}{'const RMSE':>12}"
    lines = [head, "-" * len(head)]
    for k, row in rmse.items():
        val = row.get("val_rmse")
        lines.append(f"{kind.upper() + '_' + k.upper():<14}{row['train_rmse']:>12.4e}"
                     f"{int(row['train_samples']):>9}"
                     f"{(f'{val:.4e}' if val is not None else '-'):>11}"
                     f"{row['constant_rmse']:>12.4e}")
    return "\n".join(lines)
