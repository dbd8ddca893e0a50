"""``mario bench hw``: the driver's figures against the emulated devices (in a process of
their own, as real devices are), at the real baud rates' wire timing.

- round trip: one HerkuleX RAM read (9 + 17 bytes) and one RoboClaw encoder read (2 + 10
  bytes) at 115200 baud, median and 95th percentile over ``--samples``;
- sustained loop: back-to-back control cycles with 4 servos + 2 controllers (S_JOG, 4 servo
  reads; per controller a speed write and 3 reads), cycles per second;
- paced at 50 Hz: the rate held and the share of cycles over their 20 ms;
- stop time: from the last good command to the controllers' zero speed command and to the
  emulated wheels at rest (the 0.5 s watchdog + deceleration).
"""

from __future__ import annotations

import argparse
import json
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from mario_hw.driver import HwDriver
from mario_hw.params import HwParams

STEER = (0.3, -0.3, 0.5, -0.5)
WHEEL = (3.0, 3.0, -3.0, -3.0)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``mario bench hw``."""
    parser.add_argument("--samples", type=int, default=300, help="round trips per device")
    parser.add_argument("--seconds", type=float, default=5.0, help="length of each loop run")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _start_devices(folder: Path) -> subprocess.Popen[bytes]:
    proc = subprocess.Popen([sys.executable, "-m", "mario_hw.fake_devices", "--dir",
                             str(folder), "--state-period-s", "0.01", "--linger-s", "0"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 30.0
    while not (folder / "state.json").exists():
        if time.monotonic() > deadline or proc.poll() is not None:
            msg = "the emulated devices did not start"
            raise SystemExit(msg)
        time.sleep(0.05)
    return proc


def _pct(values: list[float], q: float) -> float:
    values = sorted(values)
    return values[min(len(values) - 1, round(q * (len(values) - 1)))]


def _ms(values: list[float]) -> dict[str, float]:
    return {"median_ms": round(statistics.median(values) * 1e3, 3),
            "p95_ms": round(_pct(values, 0.95) * 1e3, 3), "n": len(values)}


def _state(folder: Path) -> dict[str, Any]:
    for _ in range(20):
        try:
            return json.loads((folder / "state.json").read_text())
        except (json.JSONDecodeError, FileNotFoundError):
            time.sleep(0.002)
    return {}


def measure(folder: Path, samples: int, seconds: float) -> dict[str, Any]:
    """Every figure, against devices already serving under ``folder``."""
    params = HwParams(servo_port=str(folder / "servos"), motor_port=str(folder / "motors"),
                      imu_port=str(folder / "imu"))
    driver = HwDriver(params)
    driver.start()  # the IMU reader runs too, as on the robot
    out: dict[str, Any] = {"baud": params.servo_baud}
    try:
        for _ in range(5):
            driver.command(STEER, WHEEL)
            driver.cycle()
        servo, motor = [], []
        for k in range(samples):
            t0 = time.perf_counter()
            driver.servos.read(k % 4)
            servo.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            driver.motors.read_encoders(0x80)  # the shortest full reply
            motor.append(time.perf_counter() - t0)
        wire = lambda n: n * 10 / params.servo_baud * 1e3  # noqa: E731
        out["round_trip"] = {"herkulex_ram_read": {**_ms(servo), "wire_ms": round(wire(26), 3)},
                             "roboclaw_read_encoders": {**_ms(motor),
                                                        "wire_ms": round(wire(12), 3)}}
        cycles: list[float] = []
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            driver.command(STEER, WHEEL)
            t0 = time.perf_counter()
            driver.cycle()
            cycles.append(time.perf_counter() - t0)
        out["sustained_loop"] = {"rate_hz": round(len(cycles) / sum(cycles), 1),
                                 "cycle": _ms(cycles), "servos": 4, "controllers": 2,
                                 "failures": sum(h.errors for h in driver.servo_health)
                                 + sum(h.errors for h in driver.motor_health.values())}
        period, n, late = 1 / params.loop_rate_hz, 0, 0
        t_start = next_t = time.monotonic()
        while time.monotonic() - t_start < seconds:
            driver.command(STEER, WHEEL)
            t0 = time.monotonic()
            driver.cycle()
            n += 1
            late += time.monotonic() - t0 > period
            next_t += period
            time.sleep(max(0.0, next_t - time.monotonic()))
        out["paced_50hz"] = {"rate_hz": round(n / (time.monotonic() - t_start), 1),
                             "cycles_over_period_pct": round(100 * late / n, 1)}
        driver.command(STEER, WHEEL)
        driver.cycle()
        last_command = driver.last_command_s or time.monotonic()
        zero_sent = at_rest = None
        while time.monotonic() - last_command < 2.0 and at_rest is None:
            driver.cycle()
            now = time.monotonic()
            if zero_sent is None and driver.last_targets.reason == "watchdog":
                zero_sent = now - last_command
            st = _state(folder).get("motors", {}).get("controllers", {})
            if zero_sent is not None and st and all(
                    not any(c["speed_counts_s"]) for c in st.values()):
                at_rest = _state(folder)["t_monotonic_s"] - last_command
            time.sleep(0.01)
        out["stop"] = {"watchdog_s": params.command_timeout_s,
                       "last_command_to_zero_speed_sent_s": round(zero_sent or -1, 3),
                       "last_command_to_wheels_at_rest_s": round(at_rest or -1, 3)}
    finally:
        driver.shutdown()
    return out


def run(args: argparse.Namespace) -> int:
    """Start the devices, measure, report."""
    import os

    folder = Path(tempfile.mkdtemp(prefix="mario-bench-hw-"))
    proc = _start_devices(folder)
    try:
        result = measure(folder, args.samples, args.seconds)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10)
        shutil.rmtree(folder, ignore_errors=True)
    result["load_average_1min"] = round(os.getloadavg()[0], 2)
    result["cpus"] = os.cpu_count()
    if args.json:
        print(json.dumps(result))
    else:
        rt = result["round_trip"]
        print(f"round trip at {result['baud']} baud: HerkuleX RAM read "
              f"{rt['herkulex_ram_read']['median_ms']} ms median "
              f"(wire {rt['herkulex_ram_read']['wire_ms']} ms), RoboClaw encoder read "
              f"{rt['roboclaw_read_encoders']['median_ms']} ms")
        print(f"sustained loop, 4 servos + 2 controllers: {result['sustained_loop']['rate_hz']} "
              f"Hz; paced 50 Hz: {result['paced_50hz']['rate_hz']} Hz")
        stop = result["stop"]["last_command_to_wheels_at_rest_s"]
        print(f"last command -> wheels at rest: {stop} s (load {result['load_average_1min']})")
    return 0
