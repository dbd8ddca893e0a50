"""Real-time factor of the twin: physics + sensor models alone, and inside the ROS graph.

``rtf_physics``: the Twin ticking with no ROS at all (the ceiling).
``rtf_graph``: the twin node running as fast as it can (headless, unpaced) while the base
controller and a route follower run against it over DDS: sim seconds per wall second.
``rtf_graph_lockstep``: the same graph with the twin in lockstep with the controllers, set
up exactly as ``mario drive`` runs it (:func:`mario_tools.drive.lockstep_setup`: 100 Hz
clock, base and route, every stamped answer waited for), without fusion or VO.
``rtf_graph`` keeps the packaged graph's rates (50 Hz clock, base and route at their
config rates) with the twin unpaced.
"""

from __future__ import annotations

import argparse
import tempfile
import threading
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
    parser.add_argument("--json", action="store_true")


def physics_rtf(world: str, sim_s: float) -> float:
    """Sim seconds per wall second of :class:`mario_sim.twin.Twin` with a driving command."""
    from mario_sim.twin import Twin, TwinParams

    twin = Twin(TwinParams(world=world))
    n = int(sim_s / twin.tick_s)
    t0 = time.perf_counter()
    for k in range(n):
        twin.command(np.full(4, 0.2 * np.sin(0.01 * k)), np.full(4, 6.0))
        twin.tick()
    return sim_s / (time.perf_counter() - t0)


def graph_rtf(world: str, wall_s: float, lockstep: bool) -> float:
    """Sim seconds per wall second of the twin node driving a long route in the graph."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from mario_tools import launcher as lch
    from mario_tools.drive import lockstep_setup
    from mario_tools.ros_env import apply_to_current_process

    overrides: dict[str, Any] = {"twin.world": world, "twin.real_time_factor": 0.0,
                                 "twin.wait_for_commands_s": 30.0,
                                 "route.route": "rectangle:25x15", "route.speed_m_s": 0.5}
    if lockstep:  # exactly the drives' set-up: 100 Hz clock, base, route; stamped answers
        overrides.update(lockstep_setup())
    spec = lch.LaunchSpec.from_yaml(lch.resolve_launch_file("sim"), overrides, enable=["route"])
    log_dir = tempfile.mkdtemp(prefix="mario-bench-sim-")
    launcher = lch.Launcher(spec, log_dir)
    apply_to_current_process(launcher.domain_id, spec.discovery)
    rclpy.init()
    node = rclpy.create_node("bench_sim")
    samples: list[tuple[float, float]] = []
    node.create_subscription(
        Clock, "/clock",
        lambda m: samples.append((time.monotonic(), m.clock.sec + m.clock.nanosec * 1e-9)), 10)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stop = threading.Event()
    try:
        launcher.start()
        # wait until the route has started driving (sim time moves past the first second)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and (not samples or samples[-1][1] < 1.0):
            executor.spin_once(timeout_sec=0.05)
        samples.clear()
        end = time.monotonic() + wall_s
        while time.monotonic() < end and not stop.is_set():
            executor.spin_once(timeout_sec=0.05)
    finally:
        launcher.shutdown()
        node.destroy_node()
        rclpy.shutdown()
    if len(samples) < 2:
        return float("nan")
    (w0, s0), (w1, s1) = samples[0], samples[-1]
    return (s1 - s0) / (w1 - w0)


def run(args: argparse.Namespace) -> int:
    """Measure and print."""
    progress(f"bench sim: physics only, {args.sim_seconds:g} s of sim in the {args.world} world")
    result: dict[str, Any] = {"world": args.world,
                              "rtf_physics": physics_rtf(args.world, args.sim_seconds)}
    if not args.skip_graph:
        progress(f"bench sim: graph (twin + base + route), twin free-running, "
                 f"{args.wall_seconds:g} s")
        result["rtf_graph"] = graph_rtf(args.world, args.wall_seconds, lockstep=False)
        progress(f"bench sim: graph in lockstep, {args.wall_seconds:g} s")
        result["rtf_graph_lockstep"] = graph_rtf(args.world, args.wall_seconds, lockstep=True)
    emit(result, args.json)
    return 0
