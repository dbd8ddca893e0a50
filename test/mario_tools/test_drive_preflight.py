"""`mario drive` / `mario launch`: bad options fail before anything starts, naming what is
accepted; a node that dies during a drive has the end of its log printed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from mario_tools.launcher import LaunchSpec, resolve_launch_file
from mario_tools.preflight import parameter_problems


def _mario(*argv: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "mario_tools.cli", *argv], capture_output=True,
                          text=True, timeout=timeout, check=False)


@pytest.mark.parametrize(("argv", "named"), [
    (["--route", "rectangle:abc"], "rectangle:WxH"),
    (["--route", "orchard-loop:20"], "orchard-loop[:LxS]"),
    (["--speed", "-1"], "(0, 10) m/s"),
    (["--camera-rate", "0"], "(0, 100] Hz"),
    (["--fusion", "nope"], "svo_wo_imu"),
    (["--world", "moon"], "'flat', 'orchard'"),
    (["--camera", "4k"], "'off', 'vga', 'hd720'"),
    (["--camera", "vga", "--set", "vo.final_huber_px=-1"], "final_huber_px must be"),
    (["--camera", "vga", "--set", "vo.no_such_parameter=1"], "unknown VO parameters"),
    (["--set", "final_huber_px=0.5"], "NODE.PARAM=VALUE"),
    (["--camera", "vga", "--set", "twin.camera_latency_s=fast"],
     "camera_latency_s must be a float"),
    (["--camera", "vga", "--set", "twin.camera_latency_s=0.1"], "below one frame period"),
])
def test_bad_drive_option_fails_at_once_naming_the_accepted_forms(argv, named, tmp_path):
    t0 = time.monotonic()
    proc = _mario("drive", *argv, "--log-dir", str(tmp_path / "logs"), "--no-report")
    assert proc.returncode == 2, proc.stderr
    assert named in proc.stderr
    assert time.monotonic() - t0 < 20  # no graph came up (a drive's start alone takes longer)
    assert not (tmp_path / "logs").exists(), "a node was started"


def test_launch_refuses_a_bad_twin_world_or_route_before_starting(tmp_path):
    proc = _mario("launch", "sim", "--set", "twin.world=moon", "--enable", "route",
                  "--set", "route.route=square", "--log-dir", str(tmp_path), "--quiet")
    assert proc.returncode == 2
    assert "world must be 'flat' or 'orchard'" in proc.stderr
    assert "crab-square[:S], mixed or icr-sweep" in proc.stderr
    assert not list(tmp_path.glob("*.log")), "a node was started"


def test_preflight_passes_the_packaged_graph_and_catches_unknown_twin_parameters():
    path = resolve_launch_file("sim")
    assert parameter_problems(LaunchSpec.from_yaml(path, {"route.route": "mixed"},
                                                   enable=["route"])) == []
    problems = parameter_problems(LaunchSpec.from_yaml(path, {"twin.camera_rate": 5.0}))
    assert len(problems) == 1 and "camera_rate_hz" in problems[0]  # the known names listed


def test_preflight_runs_vo_own_parameter_validation():
    path = resolve_launch_file("sim")
    assert parameter_problems(LaunchSpec.from_yaml(path, {"vo.final_huber_px": 0.5},
                                                   enable=["vo"])) == []
    problems = parameter_problems(LaunchSpec.from_yaml(path, {"vo.inlier_threshold_px": 0.0},
                                                       enable=["vo"]))
    assert len(problems) == 1 and problems[0].startswith("node 'vo'")
    assert "inlier_threshold_px" in problems[0]


def _kill_during_drive(logs: Path, node: str, ready: Callable[[], bool], timeout_s: str
                       ) -> tuple[int, str, float]:
    """Start a drive, SIGKILL ``node`` (our own child) once ``ready()``; the drive's exit
    code, its stderr, and the wall seconds from the kill to its end."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "mario_tools.cli", "drive", "--route", "rectangle:6x4",
         "--log-dir", str(logs), "--no-report", "--json", "--timeout", timeout_s],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and not ready():
            time.sleep(0.2)
        assert ready(), f"{node} never got ready to be killed"
        pid = json.loads((logs / "launch.json").read_text())["nodes"][node]["pid"]
        os.kill(pid, signal.SIGKILL)
        killed = time.monotonic()
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, err, time.monotonic() - killed


@pytest.mark.slow
def test_a_node_that_dies_mid_drive_has_its_log_tail_printed(tmp_path):
    logs = tmp_path / "logs"
    route_log = logs / "route.log"
    code, err, _ = _kill_during_drive(
        logs, "route", lambda: "driving" in (route_log.read_text() if route_log.exists()
                                             else ""), "120")
    assert code == 1
    assert f"last lines of {Path(logs) / 'route.log'}" in err
    assert "[route] " in err and "driving" in err  # the route's own log lines, quoted


@pytest.mark.slow
def test_a_twin_that_dies_ends_the_drive_at_once_not_at_its_limit(tmp_path):
    """Only the route follower is a required node; a twin that died before the route began
    once left a camera drive waiting out its whole wall-clock limit."""
    logs = tmp_path / "logs"
    code, err, after_s = _kill_during_drive(logs, "twin", (logs / "launch.json").exists, "300")
    assert code == 1
    assert after_s < 60, "the drive waited for its limit"
    assert "node twin exited with code -9" in err
