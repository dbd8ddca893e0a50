"""Microseconds per drift-corrected VO frame: the corrector node's inference path.

Times :meth:`mario_drift.corrector.DriftCorrector.step` (normalise + clip the frame's
quality, the model's ratios, scale and chain the translation) with the shipped default
model (or ``--model``) on synthetic frames whose quality spans and exceeds the training
range. ``us_per_frame`` is the mean CPU time (``time.process_time``; the machine is
shared, ``wall_us_per_frame`` beside it) of one frame, the fastest of ``--repeats``
runs. Floor: under 100 µs (a VO frame takes ~15-40 ms, so the corrector is noise).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from mario_tools.output import emit, progress


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``mario bench drift``."""
    parser.add_argument("--model", default=None, help="model file (default: the shipped one)")
    parser.add_argument("--frames", type=int, default=5000, help="frames to time (5000)")
    parser.add_argument("--repeats", type=int, default=3, help="keep the fastest of N (3)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def bench(model_path: str | None, frames: int, repeats: int) -> dict[str, Any]:
    """The timing figures."""
    from mario_drift.corrector import DriftCorrector
    from mario_drift.model import DEFAULT_MODEL_PATH, load_model

    model = load_model(model_path)
    rng = np.random.default_rng(0)
    lo, hi = model.ranges.lo, model.ranges.hi
    feats = lo + (hi - lo) * rng.uniform(-0.2, 1.2, size=(frames, len(lo)))
    xyz = np.cumsum(rng.normal(0.0, 0.05, size=(frames, 3)), axis=0)
    best_cpu = best_wall = float("inf")
    for _ in range(repeats):
        c = DriftCorrector(model)
        w0, c0 = time.perf_counter(), time.process_time()
        for k in range(frames):
            c.step(xyz[k], feats[k])
        best_cpu = min(best_cpu, (time.process_time() - c0) / frames * 1e6)
        best_wall = min(best_wall, (time.perf_counter() - w0) / frames * 1e6)
    return {"us_per_frame": best_cpu, "wall_us_per_frame": best_wall, "floor_us": 100.0,
            "frames": frames, "repeats": repeats, "model": str(model_path or DEFAULT_MODEL_PATH),
            "kind": model.kind, "target": model.target, "clipped_frames": c.clipped_frames}


def run(args: argparse.Namespace) -> int:
    """Entry point of ``mario bench drift``."""
    from mario_drift.errors import ModelFileError

    try:
        result = bench(args.model, args.frames, args.repeats)
    except ModelFileError as err:
        progress(f"mario bench drift: {err}")
        return 2
    emit(result, args.json, lambda r: (
        f"drift corrector: {r['us_per_frame']:.1f} µs per frame CPU "
        f"({r['wall_us_per_frame']:.1f} µs wall; floor {r['floor_us']:.0f} µs), "
        f"{r['kind']} model, target {r['target']}"))
    return 0
