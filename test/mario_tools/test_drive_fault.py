"""``mario drive --kill NODE@SIM_S``: the option is checked before anything starts, and the
kill is a real SIGKILL at the planned sim time, with the node's return timed from its output."""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys

import pytest

from mario_tools import drive
from mario_tools.drive_fault import FaultSpecError, NodeKill, parse_kill


def test_parse_kill_accepts_node_at_sim_seconds_and_names_the_forms_otherwise():
    assert parse_kill("vo@40") == ("vo", 40.0)
    assert parse_kill("vo@0.5") == ("vo", 0.5)
    for bad in ("vo", "vo@", "vo@-1", "vo@nan", "vo@soon", "fusion@10", "@10"):
        with pytest.raises(FaultSpecError, match="NODE@SIM_S with NODE one of vo"):
            parse_kill(bad)


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    drive.add_arguments(parser)
    return parser.parse_args(list(argv))


def test_drive_refuses_a_kill_it_cannot_do_before_starting():
    with pytest.raises(drive.DriveOptionError, match="no VO without --camera"):
        drive.check_options(_args("--kill", "vo@40"))
    with pytest.raises(drive.DriveOptionError, match="NODE@SIM_S"):
        drive.check_options(_args("--camera", "vga", "--kill", "base@40"))
    drive.check_options(_args("--camera", "vga", "--kill", "vo@40"))


class _Monitor:
    def __init__(self) -> None:
        self.t: float | None = None
        self.rows: list[float] = []

    def sim_time_s(self) -> float | None:
        return self.t

    def arrivals(self, topic: str) -> int:
        assert topic == "/vo/odom"
        return len(self.rows)

    def stamp_of(self, topic: str, index: int) -> float:
        return self.rows[index]


class _Launcher:
    def __init__(self, pid: int) -> None:
        self.pids = {"vo": pid}


def test_the_kill_is_a_sigkill_at_the_planned_sim_time_and_the_return_is_timed():
    victim = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        monitor, kill = _Monitor(), NodeKill("vo", 40.0)
        launcher = _Launcher(victim.pid)
        assert kill.poll(launcher, monitor) is None          # no sim time yet
        monitor.t, monitor.rows = 39.9, [39.5, 39.8]
        assert kill.poll(launcher, monitor) is None and victim.poll() is None
        monitor.t = 40.02
        assert "killed vo" in (kill.poll(launcher, monitor) or "")
        assert victim.wait(timeout=10) == -signal.SIGKILL
        assert kill.poll(launcher, monitor) is None and not kill.finished  # not back yet
        monitor.rows.append(39.9)  # in flight when the old process died: not a return
        assert kill.poll(launcher, monitor) is None and not kill.finished
        monitor.rows.append(41.52)                            # the respawned node's first pose
        assert "back on /vo/odom after 1.50 s sim" in (kill.poll(launcher, monitor) or "")
        fig = kill.figures()
        assert kill.finished and fig["killed_at_s"] == 40.02
        assert fig["back_after_s"] == pytest.approx(1.5) and fig["back_after_wall_s"] >= 0.0
    finally:
        victim.kill()
        victim.wait()
