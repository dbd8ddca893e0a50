"""Every device of the robot, emulated on ptys, as one process: ``mario launch robot
--fake-devices`` starts it beside the hardware graph.

  python -m mario_hw.fake_devices --dir fake-devices [--servo-backend dynamixel]
         [--fault servos:no_reply:20] [--state-period-s 0.5]

Creates DIR/servos (HerkuleX DRS-0101 ids 1-4, or Dynamixel X ids 1-4), DIR/motors
(RoboClaw controllers 0x80 and 0x81), DIR/imu (Razor AHRS at 50 Hz) and DIR/js0 (a PS3
pad at rest), and writes DIR/state.json (what each device was told and where it is) every
``--state-period-s``. Ctrl-C / SIGTERM unplugs everything. ``--ros-args …`` (the launcher
adds them) is ignored.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from mario_hw.emulators import (
    DynamixelEmulator,
    Fault,
    HerkulexEmulator,
    JoystickEmulator,
    PtyDevice,
    RazorEmulator,
    RoboclawEmulator,
)


def make_devices(folder: Path, servo_backend: str = "herkulex",
                 servo_baud: int = 115200) -> dict[str, PtyDevice]:
    """The robot's devices, not started; keys are the names under ``folder``."""
    servos: PtyDevice = (HerkulexEmulator(folder / "servos", baud=servo_baud)
                         if servo_backend == "herkulex"
                         else DynamixelEmulator(folder / "servos", baud=servo_baud))
    return {"servos": servos, "motors": RoboclawEmulator(folder / "motors"),
            "imu": RazorEmulator(folder / "imu"), "js0": JoystickEmulator(folder / "js0")}


def snapshot(devices: dict[str, PtyDevice]) -> dict[str, Any]:
    """What every device has been told and where it is now (JSON-ready)."""
    out: dict[str, Any] = {"t_monotonic_s": time.monotonic()}  # CLOCK_MONOTONIC: system-wide
    for name, dev in devices.items():
        with dev.lock:
            entry: dict[str, Any] = {"plugged": dev.plugged, "requests": dict(dev.stats.requests),
                                     "replies": dev.stats.replies, "faults": dict(dev.stats.faults),
                                     "bad_requests": dev.stats.bad_requests}
            if isinstance(dev, HerkulexEmulator):
                entry["servos"] = {str(i): {"goal_ticks": s.last_goal_ticks,
                                            "position_ticks": round(s.position_ticks, 2),
                                            "torque": s.torque, "jogs": s.jogs}
                                   for i, s in dev.servos.items()}
            elif isinstance(dev, DynamixelEmulator):
                entry["servos"] = {str(i): {"goal_ticks": s.goal_ticks,
                                            "position_ticks": round(s.position_ticks, 2),
                                            "torque": s.torque, "writes": s.writes}
                                   for i, s in dev.servos.items()}
            elif isinstance(dev, RoboclawEmulator):
                entry["controllers"] = {f"{a:#x}": {
                    "command_counts_s": list(c.command_counts_s),
                    "speed_counts_s": [round(v, 1) for v in c.speed_counts_s],
                    "encoder_counts": [round(v) for v in c.encoder_counts],
                    "speed_commands": c.speed_commands, "timeout_s": c.timeout_s,
                    "timed_out": c.timed_out} for a, c in dev.controllers.items()}
            elif isinstance(dev, RazorEmulator):
                entry["lines"] = dev.lines
        out[name] = entry
    return out


def parse_fault(spec: str) -> tuple[str, Fault, int | None]:
    """``servos:no_reply:20`` → ("servos", Fault.NO_REPLY, 20); no count = until stopped."""
    parts = spec.split(":")
    if len(parts) not in (2, 3):
        msg = f"--fault expects DEVICE:KIND[:COUNT], got {spec!r}"
        raise argparse.ArgumentTypeError(msg)
    try:
        kind = Fault(parts[1])
    except ValueError:
        msg = f"--fault kind must be one of {[f.value for f in Fault]}, got {parts[1]!r}"
        raise argparse.ArgumentTypeError(msg) from None
    return parts[0], kind, int(parts[2]) if len(parts) == 3 else None


def main(argv: list[str] | None = None) -> int:
    """Run the emulated devices until SIGINT / SIGTERM."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--ros-args" in argv:
        argv = argv[:argv.index("--ros-args")]
    parser = argparse.ArgumentParser(prog="mario_hw.fake_devices", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dir", type=Path, default=Path("fake-devices"))
    parser.add_argument("--servo-backend", choices=("herkulex", "dynamixel"), default="herkulex")
    parser.add_argument("--servo-baud", type=int, default=None)
    parser.add_argument("--fault", type=parse_fault, action="append", default=[])
    parser.add_argument("--state-period-s", type=float, default=0.5)
    parser.add_argument("--linger-s", type=float, default=1.5,
                        help="stay plugged this long after SIGINT/SIGTERM")
    args = parser.parse_args(argv)
    baud = args.servo_baud or (115200 if args.servo_backend == "herkulex" else 1_000_000)
    devices = make_devices(args.dir, args.servo_backend, baud)
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    for dev in devices.values():
        dev.start()
    for name, kind, count in args.fault:
        if name not in devices:
            print(f"fake_devices: no device {name!r} ({sorted(devices)})", file=sys.stderr)
            return 2
        devices[name].inject(kind, count=count)
    print(f"fake devices up in {args.dir.resolve()}: " + ", ".join(
        f"{n} -> {d.link.resolve()}" for n, d in devices.items()), flush=True)
    state = args.dir / "state.json"
    def write_state() -> None:
        tmp = state.with_suffix(".tmp")
        tmp.write_text(json.dumps(snapshot(devices), indent=1))
        tmp.replace(state)

    try:
        while not stop.wait(args.state_period_s):
            write_state()
        # a launch stops every node at once: stay plugged a moment so the driver can stop
        # the wheels and switch the torque off, as it would on the robot
        time.sleep(args.linger_s)
        write_state()
    finally:
        for dev in devices.values():
            dev.stop()
    print("fake devices unplugged", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
