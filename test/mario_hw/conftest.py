"""Fixtures for mario_hw: emulated devices on real ptys, a driver against them, and the
teleop tests' node-process and probe fixtures (reused, not copied)."""

from __future__ import annotations

import importlib.util
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from mario_hw.emulators import HerkulexEmulator, RazorEmulator, RoboclawEmulator

_TELEOP_CONFTEST = Path(__file__).resolve().parents[1] / "mario_teleop" / "conftest.py"
_spec = importlib.util.spec_from_file_location("_mario_teleop_fixtures", _TELEOP_CONFTEST)
assert _spec is not None and _spec.loader is not None
_teleop = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_teleop)
start_node = _teleop.start_node
probe = _teleop.probe


@dataclass
class Rig:
    """The robot's serial devices, emulated, with their paths."""

    folder: Path
    servos: HerkulexEmulator
    motors: RoboclawEmulator
    imu: RazorEmulator
    logs: list[tuple[str, str]] = field(default_factory=list)

    def ports(self) -> dict[str, str]:
        """Driver parameters pointing at the emulators."""
        return {"servo_port": str(self.folder / "servos"),
                "motor_port": str(self.folder / "motors"),
                "imu_port": str(self.folder / "imu")}

    def log(self, level: str, text: str) -> None:
        """A driver log callback that keeps the lines."""
        self.logs.append((level, text))

    def wait(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Poll ``predicate`` until it holds."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            time.sleep(0.01)
        return predicate()


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Rig]:
    """HerkuleX servos 1-4, RoboClaw 0x80 + 0x81 and a Razor IMU on ptys under tmp_path."""
    devices = (HerkulexEmulator(tmp_path / "servos"), RoboclawEmulator(tmp_path / "motors"),
               RazorEmulator(tmp_path / "imu"))
    for d in devices:
        d.start()
    yield Rig(tmp_path, *devices)
    for d in devices:
        d.stop()
