"""Drive MARIO headless on the twin: the sim graph + a route follower, then the figures.

Starts the twin, the base controller and the route follower (and, with a camera,
stereo VO and EKF fusion) as separate processes on a private localhost DDS domain,
listens to the graph from this process, stops everything when the route is done,
and prints distance, drift and velocity tracking (one JSON object with --json).
"""

from __future__ import annotations

import argparse
import math
import re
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
                        help="rectangle:WxH | orchard-loop | crab-square[:S] | mixed | "
                             "icr-sweep[:I]")
    parser.add_argument("--speed", type=float, default=0.5, help="route speed, m/s")
    parser.add_argument("--seed", type=int, default=0, help="world and sensor-noise seed")
    parser.add_argument("--conditions", choices=("ideal", "field", "harsh"), default="ideal",
                        help="twin field conditions: ground, slip, robot imperfections, light "
                             "(docs/sim.md; default ideal)")
    parser.add_argument("--camera", choices=("off", "vga", "hd720"), default="off",
                        help="render the stereo pair and run VO + fusion (default off)")
    parser.add_argument("--camera-rate", type=float, default=10.0, help="stereo rate, Hz")
    parser.add_argument("--msaa", type=int, choices=(0, 2, 4, 8), default=4,
                        help="antialiasing samples of the rendered pairs (0: none, renders "
                             "about 2x faster on software GL; docs/sim.md)")
    parser.add_argument("--rtf", type=float, default=0.0,
                        help="pace the twin at this real-time factor (0: as fast as it can)")
    parser.add_argument("--no-singularity-avoidance", action="store_true",
                        help="drive with the fuzzy ICR avoidance off")
    parser.add_argument("--fusion", default=None,
                        help="fusion config in mario_fusion/config (default: wo_imu, or "
                             "svo_wo_imu with a camera)")
    parser.add_argument("--gps", choices=("perfect", "sky_view"), default="perfect",
                        help="twin GPS model; sky_view also runs navsat and fuses GPS "
                             "(wo_imu_gps / svo_wo_imu_gps) and reports fix quality")
    parser.add_argument("--kill", metavar="NODE@SIM_S", default=None,
                        help="SIGKILL a node mid-drive, e.g. vo@40 (it respawns); the JSON "
                             "gains fault: when it was killed and when its output came back")
    parser.add_argument("--record", metavar="OUT", default=None, help="record a rosbag2 bag")
    parser.add_argument("--report", metavar="DIR", default="reports/drive",
                        help="write plots and JSON to DIR (default reports/drive)")
    parser.add_argument("--no-report", action="store_true", help="write no plots")
    parser.add_argument("--log-dir", default=None, help="keep node logs here")
    parser.add_argument("--timeout", type=float, default=None, help="wall-clock limit, s")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--driver", choices=("twin", "hw-fake"), default="twin",
                        help="twin (default), or hw-fake: the robot graph on emulated "
                             "devices (mario_tools/hw_drive.py, docs/hw.md)")
    from mario_tools.drift_drive import add_drive_arguments

    add_drive_arguments(parser)
    parser.add_argument("--set", dest="sets", action="append", default=[],
                        metavar="NODE.PARAM=VALUE",
                        help="override any node parameter after the drive's own settings "
                             "(VALUE is YAML), e.g. vo.final_huber_px=0.5; checked before "
                             "anything starts")
    parser.add_argument("--repeat", type=int, default=1, metavar="N",
                        help="N drives (seeds SEED, SEED+1, ...): median, min, max of each figure")
    parser.add_argument("--same-seed", action="store_true",
                        help="with --repeat: every drive on SEED (what varies is not the seed)")


def _world_for(route: str, world: str | None) -> str:
    if world:
        return world
    return "orchard" if route.startswith("orchard") else "flat"


def lockstep_setup() -> dict[str, Any]:
    """How every headless drive (and ``bench sim``'s lockstep figure) runs the graph: a
    100 Hz clock, base and route follower, and the twin waiting for each stamped answer to
    the tick it is on, so two same-seed drives agree (docs/sim.md)."""
    return {
        "twin.lockstep": True,
        "twin.clock_rate_hz": 100.0,  # the base runs at 100 Hz in drives
        "twin.lockstep_max_wait_s": 10.0,
        # a consumer that keeps missing its samples (lost images, a stalled VO) ends the drive
        # with an error after a few 10 s waits instead of crawling (a VO restart is one lapse)
        "twin.lockstep_max_lapses": 3,
        "twin.lockstep_topics": ["/joint_commands:0.01", "/route/cmd_vel_stamped:0.01",
                                 "/wheel/odom:0"],
        "route.rate_hz": 100.0,
        "base.control_rate_hz": 100.0,
        "base.lockstep": True,  # one step per /cmd_vel: the same command for the same tick
    }


def _overrides(args: argparse.Namespace, world: str) -> dict[str, Any]:
    o: dict[str, Any] = {
        "twin.world": world,
        "twin.seed": args.seed,
        "twin.conditions": args.conditions,
        "twin.camera": args.camera,
        "twin.camera_rate_hz": args.camera_rate,
        "twin.render_msaa_samples": args.msaa,
        "twin.real_time_factor": args.rtf,
        # until the base, the route and (camera) VO are up: VO compiles its numba kernels
        # before it subscribes, 30-70 s on a fresh machine under load (cached afterwards),
        # and 147 s in a CI run of 22 Dec beside other tests' drives, when a 120 s gate
        # opened first and the drive began without VO (its first pairs unanswered)
        "twin.wait_for_commands_s": 300.0,
        "twin.wait_for_listeners": 2,  # the route follower and this drive's monitor
        **lockstep_setup(),
        "route.route": args.route,
        "route.speed_m_s": args.speed,
        "route.start_delay_s": 1.0,
        "base.singularity_avoidance": not args.no_singularity_avoidance,
    }
    from mario_teleop.routes import IcrSweepRoute, parse_route

    listeners = 1 + (1 if args.record else 0)  # the node itself, and a recorder
    # the base's /joint_states too (and the monitor's, on icr-sweep): a base whose
    # subscription matched after the first sample answered it with no /wheel/odom, and
    # that same-seed drive's estimate differed from its first sample on
    icr = isinstance(parse_route(args.route, args.speed), IcrSweepRoute)
    o["twin.wait_for_subscribers"] = [f"/imu/data:{listeners}",  # fusion
                                      f"/joint_states:{listeners + int(icr)}"]  # base
    if args.camera != "off":  # VO answers every frame before the twin goes on
        o["twin.lockstep_topics"] = [*o["twin.lockstep_topics"], "/vo/quality:0"]
        o["twin.wait_for_subscribers"] += [f"/stereo/{side}/{kind}:{listeners}"
                                           for side in ("left", "right")
                                           for kind in ("camera_info", "image_rect")]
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


def default_fusion_config(stereo: bool) -> str:
    """The fusion set-up a drive (and a replay) uses unless told: SVO + WO + IMU with a
    stereo pair, WO + IMU without (thesis Table 8.1; mario_fusion/config/NAME.yaml)."""
    return "svo_wo_imu" if stereo else "wo_imu"


def fusion_config_path(name: str) -> Path:
    """mario_fusion/config/NAME.yaml."""
    import mario_fusion

    return Path(mario_fusion.__file__).parent / "config" / f"{name}.yaml"


def _fusion_file(name: str) -> Path:
    """The fusion node's whole parameter file for ``--fusion NAME``. It replaces the launch
    file's own (wo_imu.yaml): merged over it as overrides, wo_imu's ``odom0_differential`` and
    ``imu0_relative`` leaked into every camera drive's svo_wo_imu until 22 Dec."""
    path = fusion_config_path(name)
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in path.parent.glob("*.yaml")))
        msg = f"no fusion config {name!r} in {path.parent}; known: {known}"
        raise DriveOptionError(msg)
    return path


class DriveOptionError(ValueError):
    """An option of ``mario drive`` that cannot work; the message names the accepted forms."""


def check_options(args: argparse.Namespace) -> None:
    """Refuse options no drive can run with, before anything starts (DriveOptionError)."""
    from mario_teleop.errors import RouteSpecError
    from mario_teleop.routes import parse_route

    if not (math.isfinite(args.speed) and 0.0 < args.speed < 10.0):
        msg = f"--speed {args.speed}: expected a route speed in (0, 10) m/s"
        raise DriveOptionError(msg)
    try:
        parse_route(args.route, args.speed)
    except RouteSpecError as err:
        raise DriveOptionError(f"--route: {err}") from None
    if not (math.isfinite(args.camera_rate) and 0.0 < args.camera_rate <= 100.0):
        msg = f"--camera-rate {args.camera_rate}: expected a rate in (0, 100] Hz"
        raise DriveOptionError(msg)
    if not (math.isfinite(args.rtf) and args.rtf >= 0.0):
        msg = f"--rtf {args.rtf}: expected 0 (as fast as it can) or a positive factor"
        raise DriveOptionError(msg)
    if args.timeout is not None and not args.timeout > 0:
        msg = f"--timeout {args.timeout}: expected a positive number of seconds"
        raise DriveOptionError(msg)
    if getattr(args, "kill", None):
        from mario_tools.drive_fault import FaultSpecError, parse_kill

        try:
            node, _ = parse_kill(args.kill)
        except FaultSpecError as err:
            raise DriveOptionError(str(err)) from None
        if node == "vo" and args.camera == "off":
            msg = f"--kill {args.kill}: there is no VO without --camera"
            raise DriveOptionError(msg)


def run(args: argparse.Namespace) -> int:
    """Run one drive and report it (``--repeat N``: N drives, their spread)."""
    if getattr(args, "driver", "twin") == "hw-fake":
        from mario_tools.hw_drive import run_hw_fake

        return run_hw_fake(args)
    if getattr(args, "repeat", 1) != 1:
        return run_repeated(args)
    from mario_tools import launcher as lch
    from mario_tools.preflight import parameter_problems

    world = _world_for(args.route, args.world)
    enable = ["route"]
    camera = args.camera != "off"
    fusion_cfg = args.fusion or default_fusion_config(camera)
    try:
        check_options(args)
        overrides = _overrides(args, world)
        if args.gps != "perfect":
            from mario_tools.gps_metrics import gps_drive_setup

            fusion_cfg = gps_drive_setup(args, camera, overrides, enable)
        if camera:
            enable.append("vo")
        params_files: dict[str, Path] = {}
        try:
            params_files["fusion"] = _fusion_file(fusion_cfg)
            # in lockstep: a filter cycle on every other tick, answered before the twin goes
            # on (at 30 Hz its cycles fell on ticks that depended on how far it lagged)
            overrides["fusion.frequency"] = 50.0
            overrides["twin.lockstep_topics"] = [*overrides["twin.lockstep_topics"],
                                                 "/odometry/filtered:0.02"]
            enable.append("fusion")
        except ImportError as err:
            progress(f"mario drive: fusion off ({err})")
        from mario_tools.drift_drive import drive_nodes

        drift_overrides, drift_on, drift_off = drive_nodes(args, camera)
        overrides.update(drift_overrides)
        enable += drift_on
        if drift_on:  # the corrector answers every frame before /clock: the smoothed
            # chain (vo_smoother) then fuses each frame on the same tick in every run
            overrides["twin.lockstep_topics"] = [*overrides["twin.lockstep_topics"],
                                                 "/vo/drift_status:0"]
        overrides.update(lch.parse_set(item) for item in args.sets)  # the user's word last
        spec = lch.LaunchSpec.from_yaml(lch.resolve_launch_file("sim"), overrides,
                                        enable=enable, disable=drift_off,
                                        params_files=params_files)
        problems = spec.problems() + parameter_problems(spec)
        if problems:
            raise DriveOptionError("; ".join(problems))
    except (DriveOptionError, lch.LaunchError) as err:
        progress(f"mario drive: {err}; nothing started")
        return 2
    log_dir = Path(args.log_dir) if args.log_dir else Path(tempfile.mkdtemp(prefix="mario-drive-"))
    progress(f"mario drive: route {args.route} at {args.speed} m/s in the {world} world, "
             f"camera {args.camera}; logs in {log_dir}")
    launcher = lch.Launcher(spec, log_dir)
    from mario_tools.ros_env import apply_to_current_process

    apply_to_current_process(launcher.domain_id, spec.discovery)
    from mario_teleop.routes import IcrSweepRoute, parse_route
    from mario_tools.drive_monitor_node import DriveMonitor

    icr_sweep = isinstance(parse_route(args.route, args.speed), IcrSweepRoute)
    monitor = DriveMonitor(record_path=args.record, icr=icr_sweep,
                           avoidance=not args.no_singularity_avoidance,
                           wait_for_vo_s=overrides["twin.wait_for_commands_s"] if camera
                           else None)
    fault = None
    if getattr(args, "kill", None):
        from mario_tools.drive_fault import NodeKill, parse_kill

        fault = NodeKill(*parse_kill(args.kill))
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
        said = time.monotonic()
        while done is None and time.monotonic() < deadline:
            step = 15.0 if fault is None or fault.finished else 0.1  # a kill is due by sim time
            done = launcher.wait_any_required(timeout_s=min(step, deadline - time.monotonic()))
            if done is None:  # any node that failed for good (no respawn) ends it now too:
                # a twin that died at start-up once left a drive waiting out its whole limit
                done = next(((k, c) for k, c in launcher.poll().items() if c not in (0, None)),
                            None)
            if fault is not None and (line := fault.poll(launcher, monitor)):
                progress(f"mario drive: {line}")
            if done is not None or time.monotonic() - said >= 15.0:
                said = time.monotonic()
                progress(f"mario drive: {monitor.progress_line()}")
        if done is None:
            progress(f"mario drive: route not done after {limit:.0f} s wall; stopping")
            code = 1
        elif done[1] != 0:
            progress(f"mario drive: node {done[0]} exited with code {done[1]}; see {log_dir}")
            code = 1
        for key, c in launcher.poll().items():  # a node that died mid-drive: say why, here
            if c not in (0, None, -2, -15):
                progress(log_tail(launcher.log_path(key), key))
        wall = time.monotonic() - wall0
        # (a killed VO never answers the pair it was working on: nothing to wait for)
        if code == 0 and fault is None and not monitor.wait_vo_drained(timeout_s=5.0):
            progress("mario drive: VO had not answered every rendered pair 5 s after the "
                     "route ended")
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
    if not icr_sweep:
        extra.pop("singularity", None)
    result.update(extra)
    result["route"] = args.route
    result["world"] = world
    result["conditions"] = {"preset": args.conditions, "seed": args.seed}
    if fault is not None:
        result["fault"] = fault.figures()
    # a lapse puts wall-clock timing back in the loop: say so, and keep the twin's log
    lapses = result["lockstep_lapses"] = lockstep_lapses(launcher.log_path("twin"))
    result["stereo_resends"] = stereo_resends(launcher.log_path("twin"))
    if lapses:
        progress(f"mario drive: lockstep lapsed {lapses} (the twin waited "
                 f"{overrides['twin.lockstep_max_wait_s']:g} s wall for them): this drive's "
                 f"figures may not repeat for its seed; logs kept in {log_dir}")
    if args.gps != "perfect":
        from mario_tools.gps_metrics import drive_gps_figures

        result.update(drive_gps_figures(args, record, monitor, world, Path(args.report)
                                        if args.report and not args.no_report else None))
    if args.report and not args.no_report:
        from mario_tools.drive_report import write_drive_report

        paths = write_drive_report(Path(args.report), record, result, monitor)
        from mario_tools.drive_metrics import drive_window
        from mario_tools.plots.terrain import write_drive_terrain

        paths += write_drive_terrain(Path(args.report), overrides,
                                     drive_window(record).xyz[:, :2])
        progress(f"mario drive: report in {args.report} ({len(paths)} files)")
    sink = getattr(args, "result_sink", None)
    if sink is not None:  # one run of --repeat: the caller reports the spread
        sink.append(result)
    else:
        emit(result, args.json, _human)
    if not args.log_dir and code == 0 and not lapses:
        shutil.rmtree(log_dir, ignore_errors=True)
    return code


_LAPSE_LINE = re.compile(r"lockstep: (\S+) silent for [0-9.]+ s wall")


def lockstep_lapses(twin_log: Path) -> dict[str, int]:
    """How often each lockstep stream lapsed, from the twin's log ("lockstep: TOPIC silent
    for ... s wall"): after a lapse the twin no longer waits for that stream until it is
    heard again, so the drive's timing, and perhaps its figures, depended on the machine's
    load (docs/sim.md). Empty when the log is missing or none lapsed."""
    try:
        text = twin_log.read_text(errors="replace")
    except OSError:
        return {}
    lapses: dict[str, int] = {}
    for topic in _LAPSE_LINE.findall(text):
        lapses[topic] = lapses.get(topic, 0) + 1
    return lapses


def stereo_resends(twin_log: Path) -> int:
    """How many stereo pairs the twin sent again because VO had not answered them (a
    best-effort image lost to a reader that had not matched yet; the figures do not change,
    VO takes the pair from the repeat). 0 when the log is missing."""
    try:
        return twin_log.read_text(errors="replace").count("lockstep: resent the stereo pair")
    except OSError:
        return 0


def run_repeated(args: argparse.Namespace) -> int:
    """``--repeat N``: N drives one after the other, a progress line each, then one object
    with ``runs``, ``seeds``, every figure as {median, min, max} and ``each`` (the runs)."""
    from mario_tools.drive_metrics import spread

    if args.repeat < 1:
        progress(f"mario drive: --repeat {args.repeat}: expected a number of drives >= 1")
        return 2
    seeds = [args.seed if args.same_seed else args.seed + k for k in range(args.repeat)]
    results: list[dict[str, Any]] = []
    code = 0
    for k, seed in enumerate(seeds, start=1):
        one = argparse.Namespace(**{**vars(args), "repeat": 1, "seed": seed,
                                    "result_sink": results})
        if args.report and not args.no_report:
            one.report = str(Path(args.report) / f"run{k}")
        if args.log_dir:
            one.log_dir = str(Path(args.log_dir) / f"run{k}")
        if args.record:
            one.record = f"{args.record}_run{k}"
        t0 = time.monotonic()
        status = run(one)
        if status == 2:  # options refused: the same for every run
            return 2
        code = code or status
        line = _human(results[-1]).splitlines() if len(results) == k else ["failed"]
        progress(f"mario drive: run {k}/{args.repeat} (seed {seed}) in "
                 f"{time.monotonic() - t0:.0f} s wall: " + "; ".join(
                     part.strip() for part in line[1:] or line))
    if not results:
        return code or 1
    summary = {"runs": len(results), "seeds": seeds[: len(results)], **spread(results),
               "each": results}
    emit(summary, args.json, _human_spread)
    return code


def _human_spread(summary: dict[str, Any]) -> str:
    lines = [f"MARIO drove {summary['route']} {summary['runs']} times in the "
             f"{summary['world']} world (seeds {summary['seeds']}): median [min, max]"]
    for key, label in (("wheel_odom", "wheel odometry"), ("vo", "stereo VO"),
                       ("vo_corrected", "corrected VO"), ("fused", "EKF fusion")):
        d = summary.get(key)
        if isinstance(d, dict) and isinstance(d.get("err_2d_pct"), dict):
            p = d["err_2d_pct"]
            lines.append(f"  {label:<15} 2-D drift {p['median']:.2f} % "
                         f"[{p['min']:.2f}, {p['max']:.2f}] of distance")
    for key, p in (summary.get("tracking") or {}).items():
        if isinstance(p, dict):
            lines.append(f"  tracking {key[:-4]:<6} {p['median']:.2f} % "
                         f"[{p['min']:.2f}, {p['max']:.2f}]")
    return "\n".join(lines)


def log_tail(path: Path, key: str, lines: int = 12) -> str:
    """The last ``lines`` lines of a node's log, headed by where the whole log is."""
    try:
        text = path.read_text(errors="replace").splitlines()[-lines:]
    except OSError as err:
        return f"mario drive: node {key} died; its log {path} cannot be read ({err})"
    body = "\n".join(f"  [{key}] {line}" for line in text)
    return f"mario drive: node {key} died; last lines of {path}:\n{body}"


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
