"""``mario drive --kill NODE@SIM_S``: SIGKILL one node mid-drive and measure its return.

A fault the drive injects on purpose (issue 13, *Losing a source*): the node is killed with
SIGKILL (no shutdown of its own) once the twin's sim time passes ``SIM_S``; the launcher
respawns it (sim.yaml: ``vo`` has ``respawn: true``), and the drive reports when the node's
output came back, in sim and wall seconds, beside the usual figures (what fusion did
meanwhile is in ``fused``). Only nodes that respawn in the sim graph can be killed.
"""

from __future__ import annotations

import os
import signal
import time
from dataclasses import dataclass
from typing import Any, Protocol

#: nodes a drive may kill, and the topic whose next message says the node is back
KILLABLE = {"vo": "/vo/odom"}


class FaultSpecError(ValueError):
    """A ``--kill`` value that cannot work; the message names the accepted forms."""


def parse_kill(text: str) -> tuple[str, float]:
    """``"vo@40"`` → ("vo", 40.0); FaultSpecError for anything else."""
    node, sep, at = text.partition("@")
    try:
        at_s = float(at) if sep else float("nan")
    except ValueError:
        at_s = float("nan")
    if node not in KILLABLE or not (at_s >= 0.0 and at_s < 1e6):
        msg = (f"--kill {text!r}: expected NODE@SIM_S with NODE one of "
               f"{', '.join(sorted(KILLABLE))} and SIM_S >= 0 sim seconds (e.g. vo@40)")
        raise FaultSpecError(msg)
    return node, at_s


class _Monitor(Protocol):
    def sim_time_s(self) -> float | None: ...
    def arrivals(self, topic: str) -> int: ...
    def stamp_of(self, topic: str, index: int) -> float: ...


class _Launcher(Protocol):
    @property
    def pids(self) -> dict[str, int]: ...


@dataclass
class NodeKill:
    """One planned kill: poll it from the drive's loop until ``finished``."""

    node: str
    at_s: float
    killed_sim_s: float | None = None
    _killed_wall: float | None = None
    _arrivals_at_kill: int = 0
    back_sim_s: float | None = None
    back_wall_s: float | None = None

    @property
    def finished(self) -> bool:
        """Killed and back (nothing more to watch)."""
        return self.back_wall_s is not None

    def poll(self, launcher: _Launcher, monitor: _Monitor) -> str | None:
        """Kill when sim time is due; note the first output after it. A line to print, or None."""
        topic = KILLABLE[self.node]
        if self.killed_sim_s is None:
            now = monitor.sim_time_s()
            pid = launcher.pids.get(self.node)
            if now is None or now < self.at_s or pid is None:
                return None
            self._arrivals_at_kill = monitor.arrivals(topic)
            os.kill(pid, signal.SIGKILL)
            self.killed_sim_s, self._killed_wall = now, time.monotonic()
            return f"killed {self.node} (pid {pid}) at sim t = {now:.1f} s"
        # back: the first output stamped after the kill (what was in flight when the old
        # process died is stamped before it)
        while self.back_wall_s is None and monitor.arrivals(topic) > self._arrivals_at_kill:
            stamp = monitor.stamp_of(topic, self._arrivals_at_kill)
            self._arrivals_at_kill += 1
            if stamp <= self.killed_sim_s:
                continue
            assert self._killed_wall is not None
            self.back_wall_s = time.monotonic() - self._killed_wall
            self.back_sim_s = stamp - self.killed_sim_s
            return (f"{self.node} back on {topic} after {self.back_sim_s:.2f} s sim, "
                    f"{self.back_wall_s:.1f} s wall")
        return None

    def figures(self) -> dict[str, Any]:
        """The drive JSON's ``fault`` object (None where it did not happen)."""
        return {"node": self.node, "planned_at_s": self.at_s, "killed_at_s": self.killed_sim_s,
                "back_after_s": self.back_sim_s, "back_after_wall_s": self.back_wall_s,
                "output_topic": KILLABLE[self.node]}
