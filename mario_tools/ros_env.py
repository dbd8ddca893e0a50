"""The DDS environment a graph runs in.

Simulation, replay and tests default to a localhost-only graph on a domain ID of
their own, so concurrent runs never cross-talk and nothing on the network can
publish /cmd_vel into them. The robot's launch file opens the graph explicitly
(``discovery: subnet``) when an operator station must reach it.
"""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from collections.abc import Mapping
from pathlib import Path

#: Domain IDs whose DDS ports stay clear of Linux's ephemeral range (1..101, 215..232).
_DOMAINS = (*range(1, 102), *range(215, 233))
_DISCOVERY_RANGES = ("LOCALHOST", "SUBNET", "OFF", "SYSTEM_DEFAULT")
#: One lock file per domain: graphs started on this machine never pick a domain in use.
_LOCK_DIR = Path(tempfile.gettempdir()) / "mario-ros-domains"
#: Fast DDS profile for large messages (HD720 stereo): an 8 MiB shared-memory segment
LARGE_DATA_PROFILE = Path(__file__).with_name("fastdds_large_data.xml")
_PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
_held: dict[int, int] = {}


class GraphConfigError(ValueError):
    """A domain ID or discovery range that ROS 2 would not accept."""


def free_domain_id(rng: random.Random | None = None) -> int:
    """A domain ID no other MARIO graph on this machine holds, claimed for this process.

    Random IDs alone collided: two concurrent drives on one domain mixed their ground
    truths. The claim is an flock on a per-domain file, released by
    :func:`release_domain_id` or when the process exits (even if it is killed).
    """
    _LOCK_DIR.mkdir(parents=True, exist_ok=True)
    candidates = list(_DOMAINS)
    (rng or random.Random()).shuffle(candidates)
    for domain in candidates:
        if domain in _held:
            continue
        fd = os.open(_LOCK_DIR / f"{domain}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _held[domain] = fd
        return domain
    msg = f"every ROS domain ID in {_DOMAINS[0]}..{_DOMAINS[-1]} is held by another graph"
    raise GraphConfigError(msg)


def release_domain_id(domain: int) -> None:
    """Give back a domain claimed by :func:`free_domain_id` (no-op if not held)."""
    fd = _held.pop(domain, None)
    if fd is not None:
        os.close(fd)


def graph_env(domain_id: int, discovery: str = "LOCALHOST",
              base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment variables for a node process on ``domain_id`` with ``discovery`` range."""
    if not 0 <= domain_id <= 232:
        msg = f"ROS_DOMAIN_ID must be in 0..232, got {domain_id}"
        raise GraphConfigError(msg)
    discovery = discovery.upper()
    if discovery not in _DISCOVERY_RANGES:
        msg = f"discovery range must be one of {_DISCOVERY_RANGES}, got {discovery!r}"
        raise GraphConfigError(msg)
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp" and not any(v in env for v in
                                                                  _PROFILE_VARS):
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(LARGE_DATA_PROFILE)  # the user's wins
    env.setdefault("MUJOCO_GL", "egl")
    env["PYTHONUNBUFFERED"] = "1"
    # a node that crashes in C (GL, DDS) or is sent SIGABRT writes every thread's Python
    # stack to its log first: how a node that will not stop shows where it is stuck
    env.setdefault("PYTHONFAULTHANDLER", "1")
    return env


def apply_to_current_process(domain_id: int, discovery: str = "LOCALHOST") -> None:
    """Set the graph variables in this process (before rclpy.init)."""
    os.environ.update(graph_env(domain_id, discovery))  # what the user set stays
