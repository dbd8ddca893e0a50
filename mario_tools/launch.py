"""Start a node graph from a launch YAML and supervise it until Ctrl-C.

``mario launch sim`` runs the packaged mario_tools/launch_files/sim.yaml; any other GRAPH is
a path to a launch file (schema in docs/launch.md). Each node logs into LOG_DIR/<node>.log
(echoed here with a [node] prefix unless --quiet); LOG_DIR/launch.json records the domain and
the process ids. Ctrl-C or SIGTERM stops every node (SIGINT, then SIGTERM, SIGABRT and SIGKILL)
and exits 0; a second Ctrl-C (a second or more later) skips the grace period. When a `required`
node exits, the launch ends with that node's exit code.

exit codes: 0 stopped by a signal, or the required node exited 0; the required node's code
when it failed (1 if a signal ended it); 1 every node exited and one failed; 2 the launch
file or the graph is not usable (nothing left running).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
from pathlib import Path
from types import FrameType

from mario_tools.launcher import (
    Launcher,
    LaunchError,
    LaunchSpec,
    parameter_text,
    parse_set,
    resolve_launch_file,
)

_DEFAULT_LOG_ROOT = "~/.mario/log"
_HURRY_AFTER_S = 1.0  # a second signal later than this skips the grace periods


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``mario launch``."""
    parser.add_argument("graph", help="a packaged graph (sim, robot) or a launch YAML path")
    parser.add_argument("--viz", action="store_true",
                        help="live view: apply the file's viz: section (params, nodes on)")
    parser.add_argument("--set", dest="sets", action="append", default=[],
                        metavar="NODE.PARAM=VALUE",
                        help="override a node parameter (VALUE is YAML: 3, 0.5, true, text)")
    parser.add_argument("--enable", action="append", default=[], metavar="NODE",
                        help="start a node the file has enabled: false")
    parser.add_argument("--disable", action="append", default=[], metavar="NODE",
                        help="leave a node out")
    parser.add_argument("--log-dir", type=Path, default=None,
                        help=f"where logs and parameter files go (default "
                             f"$MARIO_LOG_DIR or {_DEFAULT_LOG_ROOT}/GRAPH-TIME)")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID (default: the file's; auto = a free one)")
    parser.add_argument("--grace-s", type=float, default=5.0,
                        help="seconds between SIGINT and SIGTERM on shutdown")
    parser.add_argument("--quiet", action="store_true",
                        help="do not echo node output here (the log files still get it)")
    parser.add_argument("--fake-devices", action="store_true",
                        help="robot only: run it against emulated servos, motor controllers, "
                             "IMU and pad on ptys (launch_files/robot_fake.yaml, docs/hw.md)")
    parser.add_argument("--dry-run", action="store_true",
                        help="check the graph, write the parameter files, print the commands")


def default_log_dir(graph: str) -> Path:
    """$MARIO_LOG_DIR (or ~/.mario/log)/GRAPH-YYYYmmdd-HHMMSS-PID."""
    root = Path(os.environ.get("MARIO_LOG_DIR", _DEFAULT_LOG_ROOT)).expanduser()
    return root / f"{graph}-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"


def run(args: argparse.Namespace) -> int:
    """Launch, supervise, shut down; the exit code says how it ended."""
    stop = threading.Event()
    holder: dict[str, Launcher] = {}

    first: list[float] = []

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        # A terminal Ctrl-C under `uv run` arrives twice at once (the group's and uv's copy):
        # only a second signal a moment after the first means "hurry".
        now = time.monotonic()
        if first and now - first[0] > _HURRY_AFTER_S and "launcher" in holder:
            holder["launcher"].hurry()
        if not first:
            first.append(now)
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _run(args, stop, holder)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _run(args: argparse.Namespace, stop: threading.Event, holder: dict[str, Launcher]) -> int:
    if getattr(args, "fake_devices", False) and args.graph != "robot":
        print("mario launch: --fake-devices is for the robot graph only", file=sys.stderr)
        return 2
    try:
        path = resolve_launch_file("robot_fake" if getattr(args, "fake_devices", False)
                                   else args.graph)
        overrides = dict(parse_set(item) for item in args.sets)
        spec = LaunchSpec.from_yaml(path, overrides, enable=args.enable, disable=args.disable,
                                    viz=args.viz)
        log_dir = args.log_dir or default_log_dir(spec.graph)
        launcher = Launcher(spec, log_dir, domain_id=args.domain_id, echo=not args.quiet)
    except LaunchError as err:
        print(f"mario launch: {err}", file=sys.stderr)
        return 2
    holder["launcher"] = launcher
    if args.dry_run:
        return _dry_run(launcher)
    try:
        launcher.start()
    except LaunchError as err:
        print(f"mario launch: {err}", file=sys.stderr)
        launcher.shutdown(grace_s=args.grace_s)
        return 2
    except OSError as err:
        print(f"mario launch: cannot write the log folder {launcher.log_dir}: {err}",
              file=sys.stderr)
        launcher.shutdown(grace_s=args.grace_s)
        return 2
    print(f"mario launch: graph {spec.graph!r} on ROS_DOMAIN_ID={launcher.domain_id} "
          f"({spec.discovery}), logs in {launcher.log_dir}", file=sys.stderr, flush=True)
    code = 0
    while not stop.is_set():
        done = launcher.required_exit()
        if done is not None:
            key, code = done
            print(f"mario launch: required node {key!r} exited with {code}; stopping the graph",
                  file=sys.stderr, flush=True)
            break
        states = launcher.poll()
        if all(c is not None for c in states.values()):
            failed = {k: c for k, c in states.items() if c != 0}
            print(f"mario launch: every node has exited ({states})", file=sys.stderr)
            code = 1 if failed else 0
            break
        stop.wait(0.1)
    launcher.shutdown(grace_s=args.grace_s)
    print("mario launch: stopped", file=sys.stderr, flush=True)
    return code if 0 <= code < 256 else 1


def _dry_run(launcher: Launcher) -> int:
    from mario_tools.preflight import parameter_problems

    problems = launcher.spec.problems() + parameter_problems(launcher.spec)
    for problem in problems:
        print(f"mario launch: {problem}", file=sys.stderr)
    launcher.log_dir.joinpath("params").mkdir(parents=True, exist_ok=True)
    for spec in launcher.spec.nodes:
        try:
            content = spec.parameter_yaml()
        except LaunchError as err:
            print(f"mario launch: {err}", file=sys.stderr)
            problems.append(str(err))
            continue
        launcher.params_path(spec.key).write_text(parameter_text(content))
        print(" ".join(launcher.command(spec.key)))
    print(f"# ROS_DOMAIN_ID={launcher.domain_id} "
          f"ROS_AUTOMATIC_DISCOVERY_RANGE={launcher.spec.discovery}")
    return 2 if problems else 0
