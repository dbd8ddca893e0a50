"""The `mario` command: one entry point, subcommands imported only when run.

Each subcommand lives in its own module exposing ``add_arguments(parser)`` and
``run(args) -> int``. The tables below are the whole registry; `mario --help`
reads them without importing any module (so no rclpy or MuJoCo import just to
print help). Commands that print figures take ``--json`` and then print exactly
one JSON object on stdout (see :mod:`mario_tools.output`).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "drive": ("mario_tools.drive", "run a headless drive on the twin and report metrics"),
    "launch": ("mario_tools.launch", "start a node graph (sim or robot) from a launch YAML"),
    "node": ("mario_tools.node", "start one node by name (mario node base --ros-args ...)"),
    "record": ("mario_tools.bag.record", "record topics into a rosbag2 bag (MCAP by default)"),
    "replay": ("mario_tools.bag.replay", "publish a bag with its original timing and /clock"),
    "eval": ("mario_tools.evaluate", "evaluate every estimate in a bag against ground truth"),
    "vo-eval": ("mario_tools.vo_eval", "run stereo VO on a KITTI-layout folder and score it"),
    "train-drift": ("mario_tools.train_drift", "train the VO drift corrector (ANFIS / RBF)"),
    "eval-drift": ("mario_tools.drift_eval", "score a drift model on drives (Table 7.3)"),
}

# group -> {name -> (module, one-line help)}
GROUPS: dict[str, dict[str, tuple[str, str]]] = {
    "bench": {
        "sim": ("mario_tools.bench.sim", "real-time factor of the twin (physics, with the graph)"),
        "base": ("mario_tools.bench.base", "microseconds per kinematics call"),
        "vo": ("mario_tools.bench.vo", "milliseconds per stereo VO frame at VGA and HD720"),
        "fusion": ("mario_tools.bench.fusion", "microseconds per EKF predict + update"),
        "replay": ("mario_tools.bench.replay", "messages per second through bag replay"),
        "teleop": ("mario_teleop.closed_loop", "route follower closed loop: cross-track, µs/step"),
        "hw": ("mario_hw.bench", "serial round trip, loop rate, stop time on emulated devices"),
        "drift": ("mario_tools.bench.drift", "microseconds per drift-corrected VO frame"),
        "latency": ("mario_tools.bench.latency",
                    "wall ms from a /cmd_vel to the wheel commands and the wheels"),
    },
    "plot": {
        "singularity": ("mario_tools.plots.singularity", "thesis Figs 5.4, 5.6, 5.7"),
    },
    "bag": {
        "info": ("mario_tools.bag.info", "topics, types, counts, duration and size of a bag"),
        "export-stereo": ("mario_tools.bag.export_stereo", "write a drive's stereo pairs as KITTI"),
    },
}


def _usage() -> str:
    lines = ["usage: mario COMMAND [options]   (mario COMMAND --help for its options)", ""]
    for name, (_, text) in COMMANDS.items():
        lines.append(f"  {name:<22}{text}")
    for group, members in GROUPS.items():
        for name, (_, text) in members.items():
            lines.append(f"  {group + ' ' + name:<22}{text}")
    return "\n".join(lines)


#: the ROS 2 Python packages the graph imports (top-level names of the ros-* wheels)
_ROS_PACKAGES = frozenset({"rclpy", "rcl_interfaces", "builtin_interfaces", "rosgraph_msgs",
                           "type_description_interfaces", "service_msgs", "rcutils", "rpyutils"})


def is_ros_module(name: str | None) -> bool:
    """Whether a missing module is one of the ROS 2 wheels' packages (rclpy, *_msgs, rosidl...)."""
    top = (name or "").split(".")[0]
    return top in _ROS_PACKAGES or top.endswith("_msgs") or top.startswith(("rosidl", "rmw"))


def ros_missing_message(name: str) -> str:
    """What to do when a ROS 2 package vanished from the environment (README, *Two commands*)."""
    return (f"mario: the ROS 2 Python package {name!r} is missing from this environment.\n"
            "If `uv sync` ran here, it removed it: the ROS wheels carry nested package "
            "metadata (rclpy-7.1.5-py3.11.egg-info inside ros-rclpy, and so on) that an exact sync "
            "takes for extraneous packages, and uninstalling those deletes files the ROS "
            "wheels own (uv issue #15238).\n"
            "Repair: uv sync --inexact --reinstall   (then use `uv run ...`, or "
            "`uv sync --inexact`)")


def _said_ros_missing(err: ModuleNotFoundError) -> bool:
    """Print the repair when the missing module is a ROS 2 package; False for any other."""
    if not is_ros_module(err.name):
        return False
    print(ros_missing_message(str(err.name)), file=sys.stderr)
    return True


def _load(module_name: str, prog: str, argv: Sequence[str]) -> int:
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        if err.name and module_name.startswith(err.name):
            print(f"mario: '{prog}' is not available in this build ({module_name} missing)",
                  file=sys.stderr)
            return 2
        if _said_ros_missing(err):
            return 2
        raise
    parser = argparse.ArgumentParser(prog=f"mario {prog}", description=module.__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    module.add_arguments(parser)
    args = parser.parse_args(list(argv))
    try:
        return int(module.run(args) or 0)
    except ModuleNotFoundError as err:  # commands import rclpy lazily, inside run()
        if _said_ros_missing(err):
            return 2
        raise


def main(argv: Sequence[str] | None = None) -> int:
    """Dispatch ``mario COMMAND ...`` to the module that implements it."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0 if argv else 2
    head, rest = argv[0], argv[1:]
    if head in COMMANDS:
        return _load(COMMANDS[head][0], head, rest)
    if head in GROUPS:
        members = GROUPS[head]
        if not rest or rest[0] not in members:
            names = ", ".join(members)
            print(f"usage: mario {head} {{{names}}} [options]", file=sys.stderr)
            return 0 if rest and rest[0] in ("-h", "--help") else 2
        return _load(members[rest[0]][0], f"{head} {rest[0]}", rest[1:])
    print(f"mario: unknown command {head!r}\n\n{_usage()}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
