"""`mario launch` and `mario node` as real commands: signals, exit codes, messages, isolation."""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from mario_tools import cli
from mario_tools.launcher import Launcher, LaunchSpec
from mario_tools.ros_env import graph_env

CHILD = Path(__file__).with_name("launcher_child.py")
_spec = importlib.util.spec_from_file_location("launcher_child", CHILD)
assert _spec is not None and _spec.loader is not None
child = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(child)

_START_TIMEOUT_S = 40.0
MARIO = [sys.executable, "-m", "mario_tools.cli"]


def _graph(tmp_path: Path, nodes: str) -> Path:
    path = tmp_path / "graph.yaml"
    path.write_text(f"graph: t\nnodes:\n{nodes}")
    return path


def _wait_for(predicate, what: str, timeout_s: float = _START_TIMEOUT_S):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    pytest.fail(f"timed out waiting for {what}")


def _log_has(path: Path, start: str) -> bool:
    return path.exists() and any(line.startswith(start)
                                 for line in path.read_text(errors="replace").splitlines())


def _manifest(log_dir: Path) -> dict | None:
    path = log_dir / "launch.json"
    return json.loads(path.read_text()) if path.exists() else None


@contextlib.contextmanager
def _mario(*args: str, err_path: Path, env: dict[str, str] | None = None):
    """``mario ARGS`` as a process whose stderr goes to ``err_path``; killed if left running."""
    with err_path.open("w") as err:
        proc = subprocess.Popen([*MARIO, *args], stdout=subprocess.DEVNULL, stderr=err, env=env)
        try:
            yield proc
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)


def _kill_leftovers(pids: list[int]) -> list[int]:
    """The pids still alive after a moment (killed, so the test leaves nothing behind)."""
    time.sleep(0.2)
    left = [p for p in pids if child.alive(p)]
    for pid in left:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(pid, signal.SIGKILL)
    return left


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_mario_launch_stops_cleanly_on_a_signal_and_exits_0(tmp_path, ros_domain, signum):
    ros = f"  talker: {{script: {CHILD}, args: [ros]}}\n" if signum == signal.SIGINT else ""
    graph = _graph(tmp_path, ros + f"  stub: {{script: {CHILD}, args: [stubborn]}}\n")
    log_dir = tmp_path / "log"
    with _mario("launch", str(graph), "--log-dir", str(log_dir), "--grace-s", "1",
                err_path=tmp_path / "err.txt", env=graph_env(ros_domain)) as proc:
        manifest = _wait_for(lambda: _manifest(log_dir), "launch.json")
        for key in manifest["nodes"]:
            _wait_for(lambda k=key: _log_has(log_dir / f"{k}.log", "ready"), f"{key} ready")
        pids = [node["pid"] for node in manifest["nodes"].values()]
        proc.send_signal(signum)
        rc = proc.wait(timeout=20)
    err = (tmp_path / "err.txt").read_text()
    assert rc == 0, err
    assert "[stub] ready" in err  # node output is echoed with its name
    assert _kill_leftovers(pids) == []
    if signum == signal.SIGINT:
        assert "clean exit" in (log_dir / "talker.log").read_text()


@pytest.mark.slow
def test_a_required_node_ends_mario_launch_with_its_exit_code(tmp_path):
    graph = _graph(tmp_path, f"  route: {{script: {CHILD}, args: [exit, --code, '5'], "
                             "required: true}\n"
                             f"  stub: {{script: {CHILD}, args: [stubborn]}}\n")
    with _mario("launch", str(graph), "--log-dir", str(tmp_path / "log"), "--grace-s", "0.5",
                "--quiet", err_path=tmp_path / "err.txt") as proc:
        rc = proc.wait(timeout=30)
    err = (tmp_path / "err.txt").read_text()
    assert rc == 5, err
    assert "required node 'route' exited with 5" in err
    assert "[stub]" not in err  # --quiet
    pids = [n["pid"] for n in json.loads((tmp_path / "log" / "launch.json").read_text())
            ["nodes"].values()]
    assert _kill_leftovers(pids) == []


def test_mario_node_refuses_an_unknown_name():
    out = subprocess.run([*MARIO, "node", "nope", "--ros-args"], capture_output=True, text=True,
                         timeout=30)
    assert out.returncode == 2
    assert "unknown node 'nope'" in out.stderr
    assert "base" in out.stderr  # lists the known ones
    assert "Traceback" not in out.stderr


def test_mario_node_execs_the_module_with_the_arguments(monkeypatch, capsys):
    seen: list = []
    monkeypatch.setattr("mario_tools.nodes.NODES", {"json_tool": "json.tool"})
    monkeypatch.setattr(os, "execve", lambda exe, argv, env: seen.append((exe, argv, env)))
    cli.main(["node", "--domain-id", "12", "json_tool", "--ros-args", "-p", "a:=1"])
    ((exe, argv, env),) = seen
    assert exe == sys.executable
    assert argv == [sys.executable, "-m", "json.tool", "--ros-args", "-p", "a:=1"]
    assert env["ROS_DOMAIN_ID"] == "12"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


def test_mario_launch_robot_dry_run_is_complete(tmp_path):
    out = subprocess.run([*MARIO, "launch", "robot", "--dry-run", "--log-dir", str(tmp_path)],
                         capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    assert "-m mario_hw.hw_node" in out.stdout
    assert "Traceback" not in out.stderr


def test_dry_run_writes_the_parameter_files_with_set_overrides(tmp_path, capsys):
    graph = _graph(tmp_path, f"  talker: {{script: {CHILD}, args: [ros], params: {{a: 1}}}}\n")
    rc = cli.main(["launch", str(graph), "--dry-run", "--log-dir", str(tmp_path / "log"),
                   "--domain-id", "44", "--set", "talker.greeting=42", "--set", "talker.a=x"])
    assert rc == 0
    out = capsys.readouterr().out
    written = yaml.safe_load((tmp_path / "log" / "params" / "talker.yaml").read_text())
    assert written == {"/**": {"ros__parameters": {"use_sim_time": False, "a": "x",
                                                   "greeting": 42}}}
    assert f"{CHILD} ros --ros-args --params-file" in out
    assert "ROS_DOMAIN_ID=44" in out
    assert not (tmp_path / "log" / "launch.json").exists()  # nothing was started


def test_bad_set_and_bad_domain_are_usage_errors(tmp_path, capsys):
    graph = _graph(tmp_path, f"  talker: {{script: {CHILD}, args: [ros]}}\n")
    assert cli.main(["launch", str(graph), "--dry-run", "--set", "oops"]) == 2
    assert "NODE.PARAM=VALUE" in capsys.readouterr().err
    assert cli.main(["launch", str(graph), "--dry-run", "--domain-id", "999"]) == 2
    assert "got 999" in capsys.readouterr().err
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert cli.main(["launch", str(graph), "--log-dir", str(blocker / "log")]) == 2
    assert "cannot write the log folder" in capsys.readouterr().err


@pytest.mark.slow
def test_graphs_on_different_domains_do_not_see_each_other(tmp_path, ros_domain):
    def spec(nodes: dict) -> LaunchSpec:
        return LaunchSpec.from_dict({"nodes": nodes}, tmp_path / "iso.yaml")

    here = {"talker": {"script": str(CHILD), "args": ["ros"], "params": {"greeting": "A"}},
            "ear": {"script": str(CHILD), "args": ["ros", "--listen"], "name": "ear"}}
    there = {"ear": {"script": str(CHILD), "args": ["ros", "--listen"], "name": "ear"}}
    other = ros_domain % 100 + 101  # outside conftest's 1..100, so never this test's domain
    with Launcher(spec(here), tmp_path / "a", domain_id=ros_domain) as a, \
            Launcher(spec(there), tmp_path / "b", domain_id=other) as b:
        _wait_for(lambda: _log_has(b.log_path("ear"), "ready"), "the other domain's listener")
        _wait_for(lambda: _log_has(a.log_path("ear"), "heard A"), "the same-domain listener")
        time.sleep(2.0)  # discovery on localhost takes well under this
        assert not _log_has(b.log_path("ear"), "heard")


def _started_launch(tmp_path: Path, grace_s: str):
    graph = _graph(tmp_path, f"  stub: {{script: {CHILD}, args: [stubborn]}}\n")
    log_dir = tmp_path / "log"
    launch = _mario("launch", str(graph), "--log-dir", str(log_dir), "--grace-s", grace_s,
                    "--quiet", err_path=tmp_path / "err.txt")
    return launch, log_dir


@pytest.mark.slow
def test_a_second_ctrl_c_a_moment_later_skips_the_grace_period(tmp_path):
    launch, log_dir = _started_launch(tmp_path, "30")
    with launch as proc:
        _wait_for(lambda: _log_has(log_dir / "stub.log", "ready"), "stub ready")
        proc.send_signal(signal.SIGINT)
        time.sleep(1.5)
        proc.send_signal(signal.SIGINT)
        began = time.monotonic()
        rc = proc.wait(timeout=20)
    assert rc == 0
    assert time.monotonic() - began < 5.0  # not the 30 s grace


@pytest.mark.slow
def test_a_doubled_ctrl_c_at_once_still_honours_the_grace_period(tmp_path):
    # a terminal Ctrl-C under `uv run` reaches the launcher twice at the same moment
    launch, log_dir = _started_launch(tmp_path, "2")
    with launch as proc:
        _wait_for(lambda: _log_has(log_dir / "stub.log", "ready"), "stub ready")
        began = time.monotonic()
        proc.send_signal(signal.SIGINT)
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=20)
    assert rc == 0
    assert time.monotonic() - began >= 1.9  # the stub ignores SIGINT: SIGTERM came at 2 s
    assert "stub still running: sending SIGTERM" in (tmp_path / "err.txt").read_text()
