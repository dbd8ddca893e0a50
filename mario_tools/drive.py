"""Drive MARIO headless on the twin: the sim graph + a route follower, then the figures.

Starts the twin, the base controller and the route follower (and, with a camera,
stereo VO and EKF fusion) as separate processes on a private localhost DDS domain,
listens to the graph from this process, stops everything when the route is done,
and prints distance, drift and velocity tracking (one JSON object with --json).
"""

from __future__ import annotations

import argparse
import math
import shutil
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from mario_tools.output import emit, progress

_DEFAULT_ROUTE = "orchard-loop:20x3"  # 49 m: down one alley, headland, back up the next


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``mario drive``."""
    parser.add_argument("--world", choices=("flat", "orchard"), default=None,
                        help="world (default: orchard for orchard-loop, else flat)")
    parser.add_argument("--route", default=_DEFAULT_ROUTE,
                        help="rectangle:WxH | orchard-loop | crab-square[:S] | mixed | icr-sweep")
    parser.add_argument("--speed", type=float, default=0.5, help="route speed, m/s")
    parser.add_argument("--seed", type=int, default=0, help="world and sensor-noise seed")
    parser.add_argument("--conditions", choices=("ideal", "field", "harsh"), default="ideal",
                        help="twin field conditions: ground, slip, robot imperfections, light "
                             "(docs/sim.md; default ideal)")
    parser.add_argument("--camera", choices=("off", "vga", "hd720"), default="off",
                        help="render the stereo pair and run VO + fusion (default off)")
    parser.add_argument("--camera-rate", type=float, default=10.0, help="stereo rate, Hz")
    parser.add_argument("--rtf", type=float, default=0.0,
                        help="pace the twin at this real-time factor (0: as fast as it can)")
    parser.add_argument("--no-singularity-avoidance", action="store_true",
                        help="drive with the fuzzy ICR avoidance off")
    parser.add_argument("--fusion", default=None,
                        help="fusion config in mario_fusion/config (default: wo_imu, or "
                             "svo_wo_imu with a camera)")
    parser.add_argument("--record", metavar="OUT", default=None, help="record a rosbag2 bag")
    parser.add_argument("--report", metavar="DIR", default="reports/drive",
                        help="write plots and JSON to DIR (default reports/drive)")
    parser.add_argument("--no-report", action="store_true", help="write no plots")
    parser.add_argument("--log-dir", default=None, help="keep node logs here")
    parser.add_argument("--timeout", type=float, default=None, help="wall-clock limit, s")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    from mario_tools.drift_drive import add_drive_arguments

    add_drive_arguments(parser)


def _world_for(route: str, world: str | None) -> str:
    if world:
        return world
    return "orchard" if route.startswith("orchard") else "flat"


def _overrides(args: argparse.Namespace, world: str) -> dict[str, Any]:
    o: dict[str, Any] = {
        "twin.world": world,
        "twin.seed": args.seed,
        "twin.conditions": args.conditions,
        "twin.camera": args.camera,
        "twin.camera_rate_hz": args.camera_rate,
        "twin.real_time_factor": args.rtf,
        "twin.wait_for_commands_s": 30.0,
        "twin.wait_for_listeners": 2,  # the route follower and this drive's monitor
        "twin.lockstep": True,
        "twin.clock_rate_hz": 100.0,  # the base runs at 100 Hz in drives
        "twin.lockstep_max_wait_s": 10.0,
        "twin.lockstep_topics": ["/joint_commands:0.01", "/cmd_vel:0.01"],
        "route.route": args.route,
        "route.speed_m_s": args.speed,
        "route.rate_hz": 100.0,
        "route.start_delay_s": 1.0,
        "base.singularity_avoidance": not args.no_singularity_avoidance,
        "base.control_rate_hz": 100.0,
    }
    if args.camera != "off":  # VO keeps up with every frame instead of dropping them
        o["twin.lockstep_topics"] = [*o["twin.lockstep_topics"],
                                     f"/vo/odom:{2.5 / args.camera_rate:.3f}"]
    if world == "orchard":
        o.update(_orchard_for(args.route))
    if args.camera != "off" and args.report and not args.no_report:  # what VO saw, one pair
        Path(args.report).mkdir(parents=True, exist_ok=True)
        o["twin.save_frame_path"] = str(Path(args.report).resolve()
                                        / f"stereo_{args.conditions}.png")
    return o


def _orchard_for(route: str) -> dict[str, Any]:
    """Orchard rows that fit an orchard route (row length and spacing of the loop)."""
    if not route.startswith("orchard-loop"):
        return {}
    from mario_teleop.routes import parse_route

    loop = parse_route(route)
    return {"twin.row_length_m": float(loop.row_length_m),
            "twin.row_spacing_m": float(loop.row_spacing_m)}


def _fusion_params(name: str) -> dict[str, Any]:
    import mario_fusion
    from mario_tools.launcher import read_params_file

    path = Path(mario_fusion.__file__).parent / "config" / f"{name}.yaml"
    if not path.is_file():
        msg = f"no fusion config {name!r} at {path}"
        raise SystemExit(msg)
    return {f"fusion.{k}": v for k, v in read_params_file(path).items()}


def run(args: argparse.Namespace) -> int:
    """Run one drive and report it."""
    from mario_tools import launcher as lch

    world = _world_for(args.route, args.world)
    overrides = _overrides(args, world)
    enable = ["route"]
    camera = args.camera != "off"
    fusion_cfg = args.fusion or ("svo_wo_imu" if camera else "wo_imu")
    if camera:
        enable.append("vo")
    try:
        overrides.update(_fusion_params(fusion_cfg))
        enable.append("fusion")
    except (SystemExit, ImportError) as err:
        progress(f"mario drive: fusion off ({err})")
    from mario_tools.drift_drive import drive_nodes

    drift_overrides, drift_on, drift_off = drive_nodes(args, camera)
    overrides.update(drift_overrides)
    enable += drift_on
    spec = lch.LaunchSpec.from_yaml(lch.resolve_launch_file("sim"), overrides, enable=enable,
                                    disable=drift_off)
    log_dir = Path(args.log_dir) if args.log_dir else Path(tempfile.mkdtemp(prefix="mario-drive-"))
    progress(f"mario drive: route {args.route} at {args.speed} m/s in the {world} world, "
             f"camera {args.camera}; logs in {log_dir}")
    launcher = lch.Launcher(spec, log_dir)
    from mario_tools.ros_env import apply_to_current_process

    apply_to_current_process(launcher.domain_id, spec.discovery)
    from mario_tools.drive_monitor_node import DriveMonitor

    monitor = DriveMonitor(record_path=args.record, icr=args.route == "icr-sweep",
                           avoidance=not args.no_singularity_avoidance)
    wall0 = time.monotonic()
    code = 0
    try:
        launcher.start()
        stop = threading.Event()
        spinner = threading.Thread(target=monitor.spin_until, args=(stop,), daemon=True)
        spinner.start()
        limit = args.timeout or _default_timeout(args)
        deadline = time.monotonic() + limit
        done = None
        while done is None and time.monotonic() < deadline:
            done = launcher.wait_any_required(timeout_s=min(15.0, deadline - time.monotonic()))
            progress(f"mario drive: {monitor.progress_line()}")
        if done is None:
            progress(f"mario drive: route not done after {limit:.0f} s wall; stopping")
            code = 1
        elif done[1] != 0:
            progress(f"mario drive: node {done[0]} exited with code {done[1]}; see {log_dir}")
            code = 1
        wall = time.monotonic() - wall0
        time.sleep(0.3)  # the last estimates in flight
        stop.set()
        spinner.join(timeout=5)
    finally:
        launcher.shutdown()
        monitor.close()
    failed = {k: c for k, c in launcher.poll().items() if c not in (0, None, -2, -15)}
    if failed:
        progress(f"mario drive: nodes ended abnormally {failed}; logs in {log_dir}")
    record = monitor.record()
    if record is None:
        progress("mario drive: no ground truth or commands were received; nothing to report")
        return 1
    from mario_tools.drive_metrics import summarise

    result = summarise(record, monitor.wall_duration_s() or wall)
    extra = monitor.extra_figures(record)
    if args.route != "icr-sweep":
        extra.pop("singularity", None)
    result.update(extra)
    result["route"] = args.route
    result["world"] = world
    result["conditions"] = {"preset": args.conditions, "seed": args.seed}
    if args.report and not args.no_report:
        from mario_tools.drive_report import write_drive_report

        paths = write_drive_report(Path(args.report), record, result, monitor)
        from mario_tools.drive_metrics import drive_window
        from mario_tools.plots.terrain import write_drive_terrain

        paths += write_drive_terrain(Path(args.report), overrides,
                                     drive_window(record).xyz[:, :2])
        progress(f"mario drive: report in {args.report} ({len(paths)} files)")
    emit(result, args.json, _human)
    if not args.log_dir and code == 0:
        shutil.rmtree(log_dir, ignore_errors=True)
    return code


def _default_timeout(args: argparse.Namespace) -> float:
    try:
        from mario_teleop.routes import parse_route

        distance = getattr(parse_route(args.route, args.speed), "distance_m", None)
    except Exception:  # the route node reports a bad route itself
        distance = None
    sim_s = (distance / args.speed * 1.3 + 30) if distance else 180.0
    # a generous guard, not a target: the slowest real-time factors seen on a busy 2-core box
    slowest_rtf = {"off": 0.5, "vga": 0.1, "hd720": 0.03}[args.camera]
    return 60.0 + sim_s / slowest_rtf * (args.camera_rate / 10 if args.camera != "off" else 1)


def _human(result: dict[str, Any]) -> str:
    lines = [f"MARIO drove {result['route']} in the {result['world']} world "
             f"({result.get('conditions', {}).get('preset', 'ideal')} conditions): "
             f"{result['distance_m']:.1f} m in {result['duration_s']:.1f} s sim "
             f"(real-time factor {result.get('sim_rtf') or math.nan:.1f})"]
    for key, label in (("wheel_odom", "wheel odometry"), ("vo", "stereo VO"),
                       ("vo_corrected", "corrected VO"),
                       ("vo_corrected_filtered", "corrected+EKF"), ("fused", "EKF fusion")):
        d = result.get(key)
        if isinstance(d, dict) and "rmse_2d_m" in d:
            lines.append(f"  {label:<15} 2-D drift {d['rmse_2d_m']:.3f} m "
                         f"({d['err_2d_pct']:.2f} % of distance), max {d['max_m']:.3f} m")
    tr = result.get("tracking", {})
    parts = [f"{k[:-4]} {v:.2f} %" for k, v in tr.items() if v is not None]
    if parts:
        lines.append("  velocity tracking error (Table 4.1): " + ", ".join(parts))
    return "\n".join(lines)
