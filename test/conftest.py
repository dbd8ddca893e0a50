"""Shared test fixtures: the real-data folder beside the checkout, isolated DDS domains."""

from __future__ import annotations

import os
import random
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"


def pytest_configure(config: pytest.Config) -> None:
    """Compile VO's numba kernels into their on-disk cache once, before any worker starts.

    On a fresh clone the cache is empty, and every process that runs VO first (each xdist
    worker's in-process VO tests, each drive's VO node) would compile the same kernels at the
    same time: 45 s alone on one core, 150-220 s when several compile at once beside the other
    tests. Here it runs once in a child process (3 s when the cache is already warm); workers
    and drives then load it. Runs only in the controller (xdist workers carry ``workerinput``).
    """
    if hasattr(config, "workerinput") or config.option.collectonly:
        return
    t0 = time.monotonic()
    code = "from mario_vo.kernels import warm_up; warm_up()"
    try:
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              timeout=600, check=False)
    except subprocess.TimeoutExpired:
        print("VO kernel warm-up: still compiling after 600 s; tests will compile on their own")
        return
    took = time.monotonic() - t0
    if done.returncode != 0:
        print(f"VO kernel warm-up failed after {took:.0f} s (tests will compile on their own):\n"
              + done.stderr[-2000:])
    else:
        print(f"VO kernel warm-up (numba cache): {took:.1f} s")


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """../shared/data beside the checkout; tests that need it skip with a reason if absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data folder {SHARED_DATA} is absent (it lives beside the checkout)")
    return SHARED_DATA


@pytest.fixture
def ros_domain(monkeypatch: pytest.MonkeyPatch):
    """A localhost-only DDS domain of this test's own (claimed: no other graph on this
    machine uses it meanwhile), set in this process's environment."""
    from mario_tools.ros_env import free_domain_id, release_domain_id

    domain = free_domain_id(random.Random(os.getpid() ^ id(monkeypatch)))
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    yield domain
    release_domain_id(domain)


@pytest.fixture
def dds_driver(ros_domain: int, request: pytest.FixtureRequest):
    """(node, executor): the test's own rclpy node on ``ros_domain``, in a context of its own,
    for talking to a node under test over real DDS; shut down after the test."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    node = rclpy.create_node("driver_" + re.sub(r"\W", "_", request.node.name)[:50], context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    yield node, executor
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=ctx)
