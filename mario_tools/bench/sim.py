"""Real-time factor of the twin: physics + sensor models alone, and inside the ROS graph.

``rtf_physics``: the Twin ticking with no ROS at all (the ceiling).
``rtf_graph``: the twin node running as fast as it can (headless, unpaced) while the base
controller and a route follower run against it over DDS: sim seconds per wall second.
``rtf_graph_lockstep``: the same graph with the twin in lockstep with the controllers, set
up exactly as ``mario drive`` runs it (:func:`mario_tools.drive.lockstep_setup`: 100 Hz
clock, base and route, every stamped answer waited for), without fusion or VO.
``rtf_graph`` keeps the packaged graph's rates (50 Hz clock, base and route at their
config rates) with the twin unpaced.
Each figure is measured for every ``--conditions`` preset (default ideal and field) in one
run, with ``field_over_ideal`` ratios; ``physics_step_us`` gives the physics step cost per
preset measured interleaved (the same load on both).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from mario_tools.output import emit, progress


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``mario bench sim``."""
    parser.add_argument("--world", choices=("flat", "orchard"), default="flat")
    parser.add_argument("--sim-seconds", type=float, default=20.0,
                        help="sim time for the physics-only figure")
    parser.add_argument("--wall-seconds", type=float, default=15.0,
                        help="wall time per graph figure")
    parser.add_argument("--skip-graph", action="store_true", help="physics only")
    parser.add_argument("--conditions", default="ideal,field",
                        help="comma-separated twin conditions presets to compare")
    parser.add_argument("--camera", choices=("off", "vga", "hd720"), default="off",
                        help="also time one stereo pair (render + camera effects) per preset")
    parser.add_argument("--frames", type=int, default=12, help="stereo pairs timed per preset")
    parser.add_argument("--msaa", type=int, choices=(0, 2, 4, 8), default=None,
                        help="antialiasing samples of the timed pairs (default: the twin's)")
    parser.add_argument("--repeats", type=int, default=2,
                        help="graph figures: alternate the presets this many times (median)")
    parser.add_argument("--json", action="store_true")


def physics_rtf(world: str, sim_s: float, conditions: str = "ideal") -> float:
    """Sim seconds per wall second of :class:`mario_sim.twin.Twin` with a driving command."""
    from mario_sim.twin import Twin, TwinParams

    twin = Twin(TwinParams(world=world, conditions=conditions))
    n = int(sim_s / twin.tick_s)
    t0 = time.perf_counter()
    for k in range(n):
        twin.command(np.full(4, 0.2 * np.sin(0.01 * k)), np.full(4, 6.0))
        twin.tick()
    return sim_s / (time.perf_counter() - t0)


def physics_interleaved(world: str, presets: list[str], sim_s: float,
                        chunk_s: float = 0.5) -> tuple[dict[str, float], dict[str, float]]:
    """Physics-only figures per preset, measured in interleaved chunks so that every preset
    sees the same machine load: (rtf of the Twin ticking, best physics step cost in µs).

    The step cost is what the height field and friction map add to ``mj_step``; the rtf also
    counts the sensor models and the tick's bookkeeping.
    """
    from mario_sim.twin import Twin, TwinParams

    twins = {c: Twin(TwinParams(world=world, conditions=c)) for c in presets}
    wall = dict.fromkeys(presets, 0.0)
    best_step = dict.fromkeys(presets, float("inf"))
    k = 0
    n_chunk = max(1, int(chunk_s / 0.01))
    for _ in range(max(1, int(sim_s / chunk_s))):
        for c, twin in twins.items():
            t0 = time.perf_counter()
            for j in range(n_chunk):
                twin.command(np.full(4, 0.2 * np.sin(0.01 * (k + j))), np.full(4, 6.0))
                twin.tick()
            wall[c] += time.perf_counter() - t0
            t0 = time.perf_counter()
            twin.physics.step(5)
            best_step[c] = min(best_step[c], (time.perf_counter() - t0) / 5 * 1e6)
        k += n_chunk
    for twin in twins.values():
        twin.close()
    sim = max(1, int(sim_s / chunk_s)) * n_chunk * 0.01
    return {c: sim / w for c, w in wall.items()}, best_step


def stereo_pair_ms(world: str, presets: list[str], camera: str, frames: int,
                   msaa: int | None = None) -> dict[str, dict[str, float]]:
    """Wall ms per stereo pair as the twin makes it (render, and in field conditions the
    depth read-back, shade, exposure, blur and noise), presets interleaved frame by frame:
    median and best."""
    from mario_sim.twin import Twin, TwinParams

    extra = {} if msaa is None else {"render_msaa_samples": msaa}
    twins = {c: Twin(TwinParams(world=world, conditions=c, camera=camera, **extra))
             for c in presets}
    times: dict[str, list[float]] = {c: [] for c in presets}
    for twin in twins.values():  # settle and drive off, so blur and shade have work to do
        twin.command(np.full(4, 0.1), np.full(4, 6.0))
        for _ in range(100):
            twin.physics.step(5)
        twin._stereo_pair(twin.physics.capture_stereo())
    for _ in range(frames):
        for c, twin in twins.items():
            twin.physics.step(20)
            t0 = time.perf_counter()  # capture (the scene update) and render, as a tick does
            twin._stereo_pair(twin.physics.capture_stereo())
            times[c].append((time.perf_counter() - t0) * 1e3)
    for twin in twins.values():
        twin.close()
    return {c: {"median": float(np.median(v)), "best": float(np.min(v))}
            for c, v in times.items()}


def graph_rtf(world: str, wall_s: float, lockstep: bool, conditions: str = "ideal") -> float:
    """Sim seconds per wall second of the twin node driving a long route in the graph."""
    from rosgraph_msgs.msg import Clock

    from mario_tools.bench.graph import sim_graph
    from mario_tools.drive import lockstep_setup

    overrides: dict[str, Any] = {"twin.world": world, "twin.conditions": conditions,
                                 "twin.real_time_factor": 0.0,
                                 "twin.wait_for_commands_s": 30.0,
                                 "route.route": "rectangle:25x15", "route.speed_m_s": 0.5}
    if lockstep:  # exactly the drives' set-up: 100 Hz clock, base, route; stamped answers
        overrides.update(lockstep_setup())
    samples: list[tuple[float, float]] = []
    with sim_graph("bench-sim", overrides, enable=["route"]) as (launcher, node, executor):
        node.create_subscription(
            Clock, "/clock",
            lambda m: samples.append((time.monotonic(), m.clock.sec + m.clock.nanosec * 1e-9)),
            10)
        launcher.start()
        # wait until the route has started driving (sim time moves past the first second)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and (not samples or samples[-1][1] < 1.0):
            executor.spin_once(timeout_sec=0.05)
        samples.clear()
        end = time.monotonic() + wall_s
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    if len(samples) < 2:
        return float("nan")
    (w0, s0), (w1, s1) = samples[0], samples[-1]
    return (s1 - s0) / (w1 - w0)


def run(args: argparse.Namespace) -> int:
    """Measure and print."""
    presets = [c.strip() for c in args.conditions.split(",") if c.strip()]
    from mario_sim.conditions import PRESETS

    bad = [c for c in presets if c not in PRESETS]
    if bad or not presets:
        msg = f"bench sim: unknown conditions {bad}; choose from {list(PRESETS)}"
        raise SystemExit(msg)
    result: dict[str, Any] = {"world": args.world, "conditions": presets}
    progress(f"bench sim: physics only, {args.sim_seconds:g} s of sim per preset {presets} "
             f"in the {args.world} world, interleaved")
    rtf, step_us = physics_interleaved(args.world, presets, args.sim_seconds)
    result["physics_step_us"] = step_us
    figures: dict[str, dict[str, float]] = {c: {"rtf_physics": rtf[c]} for c in presets}
    if args.camera != "off":
        progress(f"bench sim: {args.frames} {args.camera} stereo pairs per preset, interleaved")
        pair = stereo_pair_ms(args.world, presets, args.camera, args.frames, args.msaa)
        result["stereo_pair_ms"] = pair
        for c in presets:
            figures[c]["stereo_pair_ms"] = pair[c]["median"]
    if not args.skip_graph:
        runs: dict[str, dict[str, list[float]]] = {c: {"rtf_graph": [], "rtf_graph_lockstep": []}
                                                   for c in presets}
        for k in range(max(1, args.repeats)):  # alternate: the load drifts over minutes
            for c in presets:
                for key, lockstep in (("rtf_graph", False), ("rtf_graph_lockstep", True)):
                    progress(f"bench sim [{c}, {k + 1}/{args.repeats}]: graph (twin + base + "
                             f"route){' in lockstep' if lockstep else ''}, "
                             f"{args.wall_seconds:g} s")
                    runs[c][key].append(graph_rtf(args.world, args.wall_seconds, lockstep, c))
        for c in presets:
            figures[c].update({key: float(np.nanmedian(v)) for key, v in runs[c].items()})
    first = figures[presets[0]]
    result.update({k: v for k, v in first.items() if k.startswith("rtf_")})  # old names
    result["by_conditions"] = figures
    if "ideal" in figures and "field" in figures:
        result["field_over_ideal"] = {k: figures["field"][k] / figures["ideal"][k]
                                      for k in figures["ideal"]
                                      if figures["ideal"][k] > 0 and k in figures["field"]}
    emit(result, args.json)
    return 0
