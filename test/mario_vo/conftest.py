"""The VO node in its own process on this test's DDS domain, stopped however the test ends."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from mario_tools.ros_env import graph_env

REPO = Path(__file__).resolve().parents[2]


class VoNodeProcesses:
    """Starts ``mario_vo.vo_node`` with the shipped vo.yaml; ``stop`` returns its log."""

    def __init__(self, domain: int) -> None:
        self.domain = domain
        self._procs: list[subprocess.Popen[bytes]] = []

    def start(self, extra_env: dict[str, str] | None = None) -> subprocess.Popen[bytes]:
        proc = subprocess.Popen(
            [sys.executable, "-m", "mario_vo.vo_node", "--ros-args", "--params-file",
             str(REPO / "mario_vo" / "config" / "vo.yaml")],
            env={**graph_env(self.domain), **(extra_env or {})}, cwd=REPO,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        self._procs.append(proc)
        return proc

    def stop(self, proc: subprocess.Popen[bytes]) -> str:
        """SIGTERM, SIGKILL after 10 s; the node's output (empty if read before)."""
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if proc.stdout is None or proc.stdout.closed:
            return ""
        log = proc.stdout.read().decode(errors="replace")
        proc.stdout.close()
        return log


@pytest.fixture
def vo_nodes(ros_domain: int) -> Iterator[VoNodeProcesses]:
    """Start VO nodes with ``vo_nodes.start()``; every one is stopped at teardown."""
    nodes = VoNodeProcesses(ros_domain)
    yield nodes
    for proc in nodes._procs:
        nodes.stop(proc)
