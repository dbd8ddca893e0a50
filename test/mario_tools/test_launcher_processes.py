"""The launcher against real processes: parameters, shutdown escalation, respawn, required nodes.

The nodes are test/mario_tools/launcher_child.py (an rclpy node, or plain Python that ignores
signals); the real MARIO node modules are tested by their own packages.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mario_tools.launcher import Launcher, LaunchSpec, NodeUnavailableError

CHILD = Path(__file__).with_name("launcher_child.py")
_spec = importlib.util.spec_from_file_location("launcher_child", CHILD)
assert _spec is not None and _spec.loader is not None
child = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(child)

pytestmark = pytest.mark.slow
_START_TIMEOUT_S = 40.0  # rclpy start-up on a loaded two-core machine


def _spec_for(tmp_path: Path, nodes: dict, **top) -> LaunchSpec:
    for entry in nodes.values():
        entry.setdefault("script", str(CHILD))
    return LaunchSpec.from_dict({"nodes": nodes, **top}, tmp_path / "test.yaml")


def wait_for_line(path: Path, needle: str, timeout_s: float = _START_TIMEOUT_S) -> str:
    """The first line of log ``path`` that starts with ``needle`` (fails after ``timeout_s``)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists():
            for line in path.read_text(errors="replace").splitlines():
                if line.startswith(needle):
                    return line
        time.sleep(0.05)
    text = path.read_text(errors="replace") if path.exists() else "(no log)"
    pytest.fail(f"{needle!r} never appeared in {path}:\n{text}")


def assert_all_gone(pids: list[int], timeout_s: float = 3.0) -> None:
    """Every process and process group in ``pids`` has ended."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        left = [p for p in pids if child.alive(p) or child.group_members(p)]
        if not left:
            return
        time.sleep(0.05)
    report = [(p, child.proc_stat(p)) for p in left]
    for pid in left:  # clean up before failing
        for member in {pid, *child.group_members(pid)}:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(member, signal.SIGKILL)
    pytest.fail(f"processes left behind: {report}")


def test_parameters_reach_an_rclpy_node_and_sigint_stops_it_cleanly(tmp_path, ros_domain):
    params = tmp_path / "child.yaml"
    params.write_text("/**:\n  ros__parameters: {greeting: from-file, nested: {count: 1}}\n")
    spec = LaunchSpec.from_dict(
        {"use_sim_time": True, "nodes": {"talker": {
            "script": str(CHILD), "args": ["ros"], "name": "renamed_child",
            "params_file": str(params),
            "params": {"greeting": "from-entry", "gains": [1, 2.5]}}}},
        tmp_path / "test.yaml", {"talker.nested.count": 7})
    launcher = Launcher(spec, tmp_path / "log", domain_id=ros_domain)
    launcher.start()
    try:
        line = wait_for_line(launcher.log_path("talker"), "name=")
        # Ctrl-C once the node spins: a SIGINT while it was still making its publisher
        # (between the two lines) exited 1 once in a loaded CI run; that is start-up, not
        # the clean stop this test is about
        wait_for_line(launcher.log_path("talker"), "ready")
        time.sleep(0.2)
        pid = launcher.pids["talker"]
        assert child.proc_stat(pid)[2] == pid  # leads its own process group
    finally:
        codes = launcher.shutdown(grace_s=10.0)
    assert line == ("name=renamed_child greeting=from-entry count=7 gains=[1.0, 2.5] "
                    "use_sim_time=True")
    assert codes == {"talker": 0}
    assert "clean exit" in launcher.log_path("talker").read_text()
    assert_all_gone([pid])


def test_children_ignoring_sigint_are_terminated_then_aborted_within_grace(tmp_path):
    """SIGINT, then SIGTERM, then SIGABRT: a node deaf to both first signals is aborted, and
    Python's fault handler leaves its stack in its log (where a stuck node was stuck)."""
    spec = _spec_for(tmp_path, {
        "no_int": {"args": ["stubborn", "--grandchild"]},
        "no_int_no_term": {"args": ["stubborn", "--ignore-term"]},
    })
    launcher = Launcher(spec, tmp_path / "log", domain_id=7)
    launcher.start()
    try:
        grandchild = int(wait_for_line(launcher.log_path("no_int"), "grandchild ").split()[1])
        wait_for_line(launcher.log_path("no_int_no_term"), "ready")
        pids = list(launcher.pids.values())
    finally:
        began = time.monotonic()
        codes = launcher.shutdown(grace_s=0.5, term_grace_s=0.5)
        took_s = time.monotonic() - began
    assert codes == {"no_int": -signal.SIGTERM, "no_int_no_term": -signal.SIGABRT}
    assert 1.0 <= took_s < 4.0  # both grace periods ran out, then SIGABRT was immediate
    log = launcher.log_path("no_int_no_term").read_text()
    assert "Fatal Python error: Aborted" in log and "launcher_child.py" in log, log[-2000:]
    assert_all_gone([*pids, grandchild])


def test_respawn_restarts_a_crashed_node(tmp_path):
    spec = _spec_for(tmp_path, {"crashy": {
        "args": ["exit", "--after-s", "0.2", "--code", "3"], "respawn": True,
        "respawn_delay_s": 0.3}})
    launcher = Launcher(spec, tmp_path / "log", domain_id=8)
    launcher.start()
    seen = {launcher.pids["crashy"]}
    try:
        deadline = time.monotonic() + 20.0
        while launcher.restarts["crashy"] < 2 and time.monotonic() < deadline:
            assert launcher.poll() == {"crashy": None}  # a respawning node counts as running
            seen.add(launcher.pids["crashy"])
            time.sleep(0.02)
    finally:
        launcher.shutdown(grace_s=1.0)
    assert launcher.restarts["crashy"] >= 2
    assert len(seen) >= 3  # a new process each time
    log = launcher.log_path("crashy").read_text()
    assert log.count("exiting with 3") >= 2


def test_a_required_node_exiting_ends_the_launch(tmp_path):
    spec = _spec_for(tmp_path, {
        "worker": {"args": ["exit", "--after-s", "60"]},
        "route": {"args": ["exit", "--after-s", "0.5", "--code", "0"], "required": True},
    })
    with Launcher(spec, tmp_path / "log", domain_id=9) as launcher:
        assert launcher.wait("worker", timeout_s=0.2) is None  # still running: timeout
        assert launcher.wait_any_required(timeout_s=20.0) == ("route", 0)
        assert launcher.poll()["worker"] is None
        worker = launcher.pids["worker"]
    assert not child.alive(worker)  # the context manager shut the rest down


def test_no_child_survives_a_killed_launcher(tmp_path):
    graph = tmp_path / "g.yaml"
    graph.write_text(f"nodes:\n  stub: {{script: {CHILD}, args: [stubborn, --ignore-term]}}\n")
    code = ("import sys, time; from mario_tools.launcher import Launcher, LaunchSpec; "
            f"l = Launcher(LaunchSpec.from_yaml({str(graph)!r}), {str(tmp_path / 'log')!r}, 11); "
            "l.start(); print(l.pids['stub'], flush=True); time.sleep(60)")
    boss = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        pid = int(boss.stdout.readline())
        wait_for_line(tmp_path / "log" / "stub.log", "ready")
        boss.kill()  # SIGKILL: the launcher gets no chance to clean up
        boss.wait(timeout=5)
    finally:
        if boss.poll() is None:
            boss.kill()
    assert_all_gone([pid])


def test_a_node_that_cannot_be_spawned_stops_the_ones_already_started(tmp_path, monkeypatch):
    spec = _spec_for(tmp_path, {"first": {"args": ["stubborn"]}, "second": {"args": ["exit"]}})
    launcher = Launcher(spec, tmp_path / "log", domain_id=10)
    real_popen = subprocess.Popen
    started: list[int] = []

    def popen(argv, **kwargs):
        if started:
            raise OSError(8, "Exec format error")
        proc = real_popen(argv, **kwargs)
        started.append(proc.pid)
        return proc

    monkeypatch.setattr(subprocess, "Popen", popen)
    with pytest.raises(NodeUnavailableError, match="could not start node 'second'"):
        launcher.start()
    assert_all_gone(started)


def test_a_real_node_by_name_gets_the_merged_parameters(tmp_path, ros_domain):
    if importlib.util.find_spec("mario_base.base_node") is None:
        pytest.skip("mario_base.base_node is not in this build")
    import rclpy
    from rcl_interfaces.srv import GetParameters
    from rclpy.executors import SingleThreadedExecutor

    spec = LaunchSpec.from_dict(
        {"use_sim_time": True,
         "nodes": {"base": {"node": "base", "params_file": "mario_base/config/base.yaml"}}},
        tmp_path / "real.yaml", {"base.control_rate_hz": 25.0})
    context = rclpy.Context()
    rclpy.init(context=context)
    client_node = rclpy.create_node("launcher_test_client", context=context)
    try:
        with Launcher(spec, tmp_path / "log", domain_id=ros_domain) as launcher:
            client = client_node.create_client(GetParameters, "/base_controller/get_parameters")
            assert client.wait_for_service(timeout_sec=_START_TIMEOUT_S), \
                launcher.log_path("base").read_text()
            future = client.call_async(GetParameters.Request(
                names=["control_rate_hz", "wheel_radius_m", "use_sim_time"]))
            executor = SingleThreadedExecutor(context=context)
            rclpy.spin_until_future_complete(client_node, future, executor=executor,
                                             timeout_sec=10.0)
            executor.shutdown()
            values = future.result().values
    finally:
        client_node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert [v.double_value for v in values[:2]] == [25.0, 0.0825]  # --set, base.yaml
    assert values[2].bool_value is True  # the launch-wide sim time
