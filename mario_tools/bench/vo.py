"""Milliseconds per stereo VO frame at VGA (672x376) and HD720 (1280x720), on one core.

Frames, in order of preference: --frames DIR (a KITTI-layout folder, centre-cropped to the
target aspect and resized), else rendered twin frames (mario_sim.stereo_scenes
.render_stereo_sequence), else KITTI sequence_1 from the shared data, else the synthetic
corridor of mario_vo.synthetic. The output says which. OpenCV runs single-threaded; wall and
CPU (process) time are both reported because the machine is shared. Peak memory is the
tracemalloc peak of the VO calls (numpy buffers included) plus the process's peak RSS.
"""

from __future__ import annotations

import argparse
import importlib
import os
import resource
import time
import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np

from mario_tools.output import emit, progress

_SIZES = {"vga": (672, 376), "hd720": (1280, 720)}
_KITTI = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "kitti" / \
    "KITTI_sequence_1"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """CLI options of ``mario bench vo``."""
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--frames", type=Path, default=None, metavar="DIR",
                        help="KITTI-layout folder to take the frames from")
    parser.add_argument("--source", choices=("auto", "twin", "kitti", "synthetic"),
                        default="auto", help="frame source when --frames is not given")
    parser.add_argument("-n", "--n-frames", type=int, default=30, help="frames per size")
    parser.add_argument("--threads", type=int, default=1, help="OpenCV threads (default 1)")
    parser.add_argument("--kitti", type=Path, default=_KITTI, metavar="DIR",
                        help="KITTI folder timed at its own size (key kitti_seq1; default "
                             "../shared/data/kitti/KITTI_sequence_1, skipped when absent)")
    parser.add_argument("--window", type=int, default=None, metavar="N",
                        help="windowed refinement over N poses (0 = off; default VoParams)")
    parser.add_argument("--profile", action="store_true",
                        help="also run cProfile (process CPU time) and report the per-stage "
                             "split (key stages) and the top functions (key profile_top)")


def _crop_resize(seq_root: Path, size: tuple[int, int], n: int) -> tuple[list, Any]:
    import cv2

    from mario_vo.camera import StereoCamera
    from mario_vo.kitti import load_sequence

    seq = load_sequence(seq_root)
    w, h = size
    cam = seq.camera
    crop_w = min(cam.width, round(cam.height * w / h))
    crop_h = min(cam.height, round(crop_w * h / w))
    x0, y0 = (cam.width - crop_w) // 2, (cam.height - crop_h) // 2
    s = w / crop_w
    out_cam = StereoCamera(cam.f_px * s, (cam.cu_px - x0) * s, (cam.cv_px - y0) * s,
                           cam.baseline_m, w, h)
    frames = []
    for k, (left, right) in enumerate(seq.pairs()):
        if k >= n:
            break
        frames.append(tuple(cv2.resize(img[y0:y0 + crop_h, x0:x0 + crop_w], size,
                                       interpolation=cv2.INTER_AREA if s < 1 else
                                       cv2.INTER_LINEAR) for img in (left, right)))
    return frames, out_cam


def _twin_frames(preset: str, n: int) -> tuple[list, Any] | None:
    try:
        mod = importlib.import_module("mario_sim.stereo_scenes")
        fn = mod.render_stereo_sequence
    except (ImportError, AttributeError):
        return None
    from mario_vo.camera import StereoCamera

    frames = [(left, right) for left, right, _ in fn(preset, n, 0)]
    cam = StereoCamera.zed_vga() if preset == "vga" else StereoCamera.zed_hd720()
    return frames, cam


def _synthetic(size: tuple[int, int], n: int) -> tuple[list, Any]:
    from mario_vo.camera import StereoCamera
    from mario_vo.synthetic import render_sequence

    cam = StereoCamera.zed_vga() if size == _SIZES["vga"] else StereoCamera.zed_hd720()
    return [(lft, rgt) for lft, rgt, _ in render_sequence(cam, n, (0.0, 0.0, 0.1))], cam


def load_frames(name: str, args: argparse.Namespace) -> tuple[list, Any, str]:
    """Frames of one size and where they came from."""
    size = _SIZES[name]
    n = args.n_frames
    if args.frames is not None:
        frames, cam = _crop_resize(args.frames, size, n)
        return frames, cam, f"KITTI folder {args.frames}, cropped and resized"
    if args.source in ("auto", "twin"):
        got = _twin_frames(name, n)
        if got is not None:
            return got[0], got[1], "twin (mario_sim.stereo_scenes, orchard)"
        if args.source == "twin":
            msg = "mario_sim.stereo_scenes.render_stereo_sequence is not available"
            raise RuntimeError(msg)
    if args.source in ("auto", "kitti") and _KITTI.is_dir():
        frames, cam = _crop_resize(_KITTI, size, n)
        note = " (twin frames unavailable)" if args.source == "auto" else ""
        return frames, cam, f"KITTI sequence_1, cropped and resized{note}"
    frames, cam = _synthetic(size, n)
    return frames, cam, "synthetic corridor (mario_vo.synthetic)"


def _params(window: int | None) -> Any:
    from mario_vo.params import VoParams

    return VoParams() if window is None else VoParams(window_size=window)


def bench(frames: list, cam: Any, window: int | None = None) -> dict[str, Any]:
    """Time StereoOdometry over the frames (the first pair only initialises)."""
    from mario_vo.odometry import StereoOdometry

    vo = StereoOdometry(cam, _params(window))
    wall, cpu, fails = [], [], 0
    vo.process(*frames[0])
    for left, right in frames[1:]:
        t0, c0 = time.perf_counter(), time.process_time()
        res = vo.process(left, right)
        wall.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.process_time() - c0) * 1e3)
        fails += res.failed
    vo2 = StereoOdometry(cam, _params(window))
    tracemalloc.start()
    for left, right in frames[: min(6, len(frames))]:
        vo2.process(left, right)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    med = float(np.median(wall))
    return {"median_ms": med, "p95_ms": float(np.percentile(wall, 95)), "fps": 1e3 / med,
            "cpu_median_ms": float(np.median(cpu)), "peak_mb": peak / 2**20,
            "frames": len(wall), "failed": int(fails), "window_size": vo.params.window_size}


#: Pipeline stages as profiled functions: (stage, module file suffix, function name).
_STAGES = (
    ("features", "mario_vo/features.py", "detect"),
    ("matching (circular)", "mario_vo/matching.py", "circular_match"),
    ("outlier check + bucketing", "mario_vo/matching.py", "neighbour_consistent"),
    ("outlier check + bucketing", "mario_vo/matching.py", "bucket"),
    ("refinement", "mario_vo/odometry.py", "_refine"),
    ("RANSAC hypotheses", "mario_vo/kernels.py", "ransac_hypotheses"),
    ("RANSAC hypotheses", "mario_vo/motion.py", "gauss_newton"),
    ("motion (all: RANSAC + final fit)", "mario_vo/motion.py", "estimate_motion"),
    ("windowed refinement", "mario_vo/window.py", "refine_window"),
    ("total (process)", "mario_vo/odometry.py", "process"),
)


def profile(frames: list, cam: Any, top: int = 15, window: int | None = None
            ) -> dict[str, Any]:
    """cProfile over the frames with process CPU time: ms per frame per stage, and the top
    functions by own time (the excerpt quoted in docs/vo.md)."""
    import cProfile
    import io
    import pstats

    from mario_vo.odometry import StereoOdometry

    vo = StereoOdometry(cam, _params(window))
    vo.process(*frames[0])
    prof = cProfile.Profile(time.process_time)
    prof.enable()
    for left, right in frames[1:]:
        vo.process(left, right)
    prof.disable()
    n = max(len(frames) - 1, 1)
    stats = pstats.Stats(prof)
    table: dict[str, float] = {}
    for (file, _line, name), (_cc, _nc, _tt, ct, _callers) in stats.stats.items():
        for stage, suffix, fn in _STAGES:
            if name == fn and file.endswith(suffix):
                table[stage] = table.get(stage, 0.0) + ct * 1e3 / n
    if "motion (all: RANSAC + final fit)" in table:
        table["final fit + covariance"] = (table["motion (all: RANSAC + final fit)"]
                                           - table.get("RANSAC hypotheses", 0.0))
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(top)
    lines = [ln for ln in buf.getvalue().splitlines() if ln.strip()]
    return {"stages_ms_per_frame": table, "profile_top": lines[-(top + 1):]}


def kitti_native(root: Path, n: int | None = None) -> tuple[list, Any]:
    """All (or the first n) pairs of a KITTI folder at their own size."""
    from mario_vo.kitti import load_sequence

    seq = load_sequence(root)
    frames = []
    for k, pair in enumerate(seq.pairs()):
        if n is not None and k >= n:
            break
        frames.append(pair)
    return frames, seq.camera


def run(args: argparse.Namespace) -> int:
    """Entry point of ``mario bench vo``."""
    import cv2

    previous = cv2.getNumThreads()
    cv2.setNumThreads(max(1, args.threads))
    try:
        result: dict[str, Any] = {}
        for name in _SIZES:
            progress(f"bench vo: preparing {name} frames")
            frames, cam, source = load_frames(name, args)
            if len(frames) < 3:
                progress(f"bench vo: only {len(frames)} frames for {name}")
                return 1
            progress(f"bench vo: timing {len(frames)} {name} frames from {source}")
            result[name] = bench(frames, cam, args.window) | {"source": source}
            if args.profile:
                result[name] |= profile(frames, cam, window=args.window)
        if args.kitti is not None and args.kitti.is_dir():
            progress(f"bench vo: timing {args.kitti} at its own size")
            frames, cam = kitti_native(args.kitti)
            result["kitti_seq1"] = bench(frames, cam, args.window) | {
                "source": str(args.kitti), "size": [cam.width, cam.height]}
            if args.profile:
                result["kitti_seq1"] |= profile(frames, cam, window=args.window)
        else:
            result["kitti_seq1"] = {"skipped": f"no KITTI folder at {args.kitti}"}
        result["rss_peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        result["opencv_threads"] = cv2.getNumThreads()
        result["load_average"] = list(os.getloadavg())
    finally:
        cv2.setNumThreads(previous)
    emit(result, args.json)
    return 0
