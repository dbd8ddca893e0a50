"""The driver's rules, pure: watchdog, steering clipping, device health and when the wheels
must stop. Time is an argument; nothing here touches a device.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import NamedTuple


def watchdog_expired(now_s: float, last_command_s: float | None, timeout_s: float) -> bool:
    """No command yet, or the last one is older than ``timeout_s``."""
    return last_command_s is None or now_s - last_command_s > timeout_s


def clip_steering(steer_rad: Sequence[float], limit_rad: float) -> tuple[tuple[float, ...],
                                                                         list[int]]:
    """(angles clipped to ±limit, indices that were clipped)."""
    out, clipped = [], []
    for k, a in enumerate(steer_rad):
        c = min(max(a, -limit_rad), limit_rad)
        out.append(c)
        if c != a:
            clipped.append(k)
    return tuple(out), clipped


def clip_wheels(wheel_rad_s: Sequence[float], limit_rad_s: float) -> tuple[tuple[float, ...],
                                                                          list[int]]:
    """(rates clipped to ±limit, indices that were clipped)."""
    return clip_steering(wheel_rad_s, limit_rad_s)


@dataclass
class DeviceHealth:
    """One device's record: consecutive failed cycles, total errors, the last error."""

    name: str
    consecutive: int = 0
    errors: int = 0
    last_error: str = ""
    answered: int = 0

    def failure(self, error: str, stop_after: int) -> str | None:
        """Count a failed cycle; a log line at the first failure and at the stop threshold."""
        self.consecutive += 1
        self.errors += 1
        self.last_error = error
        if self.consecutive == 1:
            return f"{self.name}: {error}"
        if self.consecutive == stop_after:
            return f"{self.name}: {stop_after} consecutive failures, last: {error}"
        return None

    def success(self) -> str | None:
        """Count an answered cycle; a log line when it ends a streak of failures."""
        self.answered += 1
        if self.consecutive:
            n, self.consecutive = self.consecutive, 0
            return f"{self.name}: answers again after {n} failed cycle(s)"
        return None


def failing(devices: Iterable[DeviceHealth], stop_after: int) -> list[str]:
    """Devices with ``stop_after`` or more consecutive failures."""
    return [d.name for d in devices if d.consecutive >= stop_after]


class Targets(NamedTuple):
    """What one cycle sends: steering goals (None: hold, send nothing) and wheel rates."""

    steer_rad: tuple[float, ...] | None
    wheel_rad_s: tuple[float, ...]
    reason: str  # "command", "no command", "watchdog", "faults: ..."


def targets(now_s: float, steer_rad: Sequence[float] | None, wheel_rad_s: Sequence[float],
            last_command_s: float | None, timeout_s: float, failing_devices: Sequence[str],
            ) -> Targets:
    """The watchdog and fault rules: a stale command stops the wheels and holds the steering;
    a failing device stops the wheels (the steering still follows commands)."""
    zero = (0.0,) * len(wheel_rad_s)
    if last_command_s is None or steer_rad is None:
        return Targets(None, zero, "no command")
    if watchdog_expired(now_s, last_command_s, timeout_s):
        return Targets(None, zero, "watchdog")
    if failing_devices:
        return Targets(tuple(steer_rad), zero, "faults: " + ", ".join(failing_devices))
    if not all(math.isfinite(v) for v in (*steer_rad, *wheel_rad_s)):
        return Targets(None, zero, "non-finite command")
    return Targets(tuple(steer_rad), tuple(wheel_rad_s), "command")
