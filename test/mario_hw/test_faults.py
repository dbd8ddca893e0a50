"""The driver against emulated devices on ptys, one test per fault class: it logs the fault,
retries within its budget, stops the wheels after N failed cycles, and recovers."""

from __future__ import annotations

import math
import time

import pytest

from mario_hw import herkulex as hx
from mario_hw.driver import HwDriver
from mario_hw.emulators import Fault
from mario_hw.params import HwParams
from mario_hw.razor import RazorStream

STEER = (0.3, -0.3, 0.5, -0.5)
WHEEL = (3.0, 3.0, -3.0, -3.0)
N = 3
TIMEOUT_S = 0.03  # generous: emulators and driver share this process (and a busy machine)


def make_driver(rig, **extra) -> HwDriver:
    params = HwParams(**rig.ports(), imu_enabled=False, reply_timeout_s=TIMEOUT_S, retries=2,
                      stop_after_failures=N, **extra)
    return HwDriver(params, log=rig.log)


def drive(driver: HwDriver, cycles: int) -> list[float]:
    """``cycles`` control cycles with a fresh command each; their durations."""
    durations = []
    for _ in range(cycles):
        driver.command(STEER, WHEEL)
        t0 = time.monotonic()
        driver.cycle()
        durations.append(time.monotonic() - t0)
    return durations


def wheel_commands(rig) -> list[int]:
    return [v for c in rig.motors.controllers.values() for v in c.command_counts_s]


def test_commands_reach_the_devices_and_come_back(rig):
    driver = make_driver(rig)
    try:
        drive(driver, 5)
        enc = driver.params.wheel_encoders()[0]
        assert rig.wait(lambda: wheel_commands(rig) == [enc.counts_s(w) for w in WHEEL], 1.0)
        cal = driver.params.servo_calibrations()
        want = [cal[k].rad_to_ticks(STEER[k])[0] for k in range(4)]
        assert rig.wait(lambda: [rig.servos.servos[i].last_goal_ticks for i in (1, 2, 3, 4)]
                        == want, 1.0)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 0.3:  # 0.5 rad at ≤ 6.3 rad/s: there by then
            drive(driver, 1)
            time.sleep(0.01)
        driver.command(STEER, WHEEL)
        sample = driver.cycle()
        for k in range(4):
            assert sample.steer_rad[k] == pytest.approx(STEER[k], abs=hx.TICK_RAD)
            assert sample.wheel_rate_rad_s[k] == pytest.approx(WHEEL[k], rel=0.01)
        assert sample.fresh
    finally:
        driver.shutdown()
    assert rig.wait(lambda: wheel_commands(rig) == [0, 0, 0, 0], 1.0)
    assert rig.wait(lambda: all(s.torque == hx.Torque.FREE
                                for s in rig.servos.servos.values()), 1.0)


@pytest.mark.parametrize(("device", "fault"), [
    ("servos", Fault.NO_REPLY), ("motors", Fault.LATE_REPLY), ("servos", Fault.BAD_CHECKSUM),
    ("motors", Fault.TRUNCATED), ("servos", Fault.GARBAGE), ("motors", Fault.BAD_CHECKSUM),
    ("motors", Fault.UNPLUGGED), ("servos", Fault.UNPLUGGED),
])
def test_fault_is_logged_retried_stops_the_wheels_and_recovers(rig, device, fault):
    driver = make_driver(rig)
    emu = rig.servos if device == "servos" else rig.motors
    target = 2 if device == "servos" else 0x80
    try:
        drive(driver, 4)
        assert driver.last_targets.reason == "command" and any(wheel_commands(rig))
        emu.inject(fault, count=None, target=target)
        durations = drive(driver, N)
        # stopped after N failed cycles: the next cycle sends zeros to every controller
        drive(driver, 1)
        assert driver.last_targets.reason.startswith("faults")
        if device == "motors" and fault is Fault.UNPLUGGED:
            # nothing reaches an unplugged line: the controllers' own serial timeout stops them
            assert rig.wait(lambda: wheel_commands(rig) == [0, 0, 0, 0], 0.6)
        else:  # (wait: on a loaded machine the emulator thread may not have run yet)
            assert rig.wait(lambda: rig.motors.controllers[0x81].command_counts_s == [0, 0], 1.0)
        if device == "servos":
            assert rig.wait(lambda: rig.motors.controllers[0x80].command_counts_s == [0, 0], 1.0)
        # bounded: per cycle at most (1 + retries) attempts per transaction, each ≤ timeout
        transactions = 4 if device == "servos" else 3
        assert max(durations) < transactions * 3 * TIMEOUT_S + 0.15
        warned = [t for level, t in rig.logs if level == "warn"]
        assert any("consecutive failures" in t for t in warned), rig.logs
        if fault is not Fault.UNPLUGGED:
            assert any("retry 2/2" in t for _, t in rig.logs)
        # the device answers again: the wheels follow commands again
        emu.clear_faults()
        emu.replug()
        deadline = time.monotonic() + 3.0
        while driver.last_targets.reason != "command" and time.monotonic() < deadline:
            drive(driver, 1)
            time.sleep(0.02)
        drive(driver, 2)
        assert driver.last_targets.reason == "command", rig.logs[-5:]
        assert any("answers again" in t for _, t in rig.logs)
        enc = driver.params.wheel_encoders()[0]
        assert rig.wait(lambda: wheel_commands(rig) == [enc.counts_s(w) for w in WHEEL], 1.0)
    finally:
        driver.shutdown()


def test_unplugged_controllers_stop_themselves_on_their_serial_timeout(rig):
    driver = make_driver(rig, controller_timeout_s=0.2)
    try:
        drive(driver, 4)
        assert all(c.timeout_s == 0.2 for c in rig.motors.controllers.values())
        rig.motors.unplug()                      # the host cannot reach them any more
        t0 = time.monotonic()
        assert rig.wait(lambda: wheel_commands(rig) == [0, 0, 0, 0], 1.0)
        assert 0.15 < time.monotonic() - t0 < 0.5
    finally:
        driver.shutdown()


def test_watchdog_stops_the_wheels_and_holds_the_steering(rig):
    driver = make_driver(rig)
    try:
        drive(driver, 2)
        driver.command(STEER, WHEEL)
        # the watchdog counts from the command's arrival, not from the end of its cycle
        # (a cycle of serial round trips took 16 ms on a loaded machine: 0.484 s measured)
        last = driver.last_command_s
        driver.cycle()
        goals = [s.last_goal_ticks for s in rig.servos.servos.values()]
        while time.monotonic() - last < 1.0:
            driver.cycle()
            time.sleep(0.01)
            if driver.last_targets.reason == "watchdog":
                break
        stopped_after = time.monotonic() - last
        assert driver.last_targets.reason == "watchdog"
        assert 0.5 <= stopped_after < 0.75   # 0.5 s + the next cycle (late on a loaded machine)
        assert rig.wait(lambda: wheel_commands(rig) == [0, 0, 0, 0], 1.0)
        jogs = rig.servos.servos[1].jogs
        driver.cycle()
        driver.cycle()
        assert rig.servos.servos[1].jogs == jogs       # no new goal: the steering holds
        assert [s.last_goal_ticks for s in rig.servos.servos.values()] == goals
    finally:
        driver.shutdown()


def test_servo_alarm_is_decoded_cleared_and_torque_restored(rig):
    driver = make_driver(rig)
    try:
        drive(driver, 3)
        rig.servos.set_error(3, hx.StatusError.OVERLOAD_DETECTED)
        assert rig.servos.servos[3].torque == hx.Torque.FREE
        drive(driver, 2)
        assert any("overload_detected" in t for _, t in rig.logs)
        assert rig.servos.servos[3].torque == hx.Torque.ON   # clear errors + torque on
        drive(driver, 2)
        assert driver.last_targets.reason == "command"
    finally:
        driver.shutdown()


def test_steering_beyond_the_joint_limits_is_clipped_and_logged(rig):
    driver = make_driver(rig)
    try:
        for _ in range(20):  # at 50 Hz: logged once a second, counted every time
            driver.command((math.radians(175.0), 0.0, 0.0, 0.0), (0.0,) * 4)
        driver.cycle()
        assert sum("clipped" in t for _, t in rig.logs) == 1
        assert driver.clipped_commands == 20
        cal = driver.params.servo_calibrations()[0]
        assert rig.servos.servos[1].last_goal_ticks == cal.rad_to_ticks(
            driver.params.steer_limit_rad)[0]
    finally:
        driver.shutdown()


@pytest.mark.parametrize("fault", [Fault.GARBAGE, Fault.TRUNCATED, Fault.BAD_CHECKSUM,
                                   Fault.NO_REPLY, Fault.LATE_REPLY])
def test_imu_reader_skips_bad_lines_and_keeps_reading(rig, fault):
    params = HwParams(**rig.ports(), reply_timeout_s=TIMEOUT_S)
    driver = HwDriver(params, log=rig.log)
    driver.start()
    try:
        assert rig.wait(lambda: driver.imu.stream.lines_ok >= 5, 2.0)
        rig.imu.inject(fault, count=5)
        ok = driver.imu.stream.lines_ok
        assert rig.wait(lambda: driver.imu.stream.lines_ok >= ok + 10, 2.0)
        bad = driver.imu.stream.lines_bad
        if fault in (Fault.GARBAGE, Fault.TRUNCATED, Fault.BAD_CHECKSUM):
            assert bad >= 5 and driver.imu.stream.last_error
        readings = driver.imu_readings()
        assert readings and all(r.accel_m_s2[2] == pytest.approx(9.81, abs=0.2)
                                for _, r in readings)
    finally:
        driver.shutdown()


def test_imu_unplug_and_replug(rig):
    params = HwParams(**rig.ports(), reply_timeout_s=TIMEOUT_S)
    driver = HwDriver(params, log=rig.log)
    driver.start()
    try:
        assert rig.wait(lambda: driver.imu.stream.lines_ok >= 5, 2.0)
        rig.imu.unplug()
        assert rig.wait(lambda: driver.imu.lost == 1, 2.0)
        imu_status = lambda: next(s for s in driver.diagnostics() if "imu" in s.name)  # noqa: E731
        assert rig.wait(lambda: imu_status().level == 2, 2.0)   # ERROR: no IMU line
        assert "no IMU line" in imu_status().message
        rig.imu.replug()
        ok = driver.imu.stream.lines_ok
        assert rig.wait(lambda: driver.imu.stream.lines_ok > ok + 5, 3.0)
    finally:
        driver.shutdown()


def test_razor_stream_counts_what_the_emulator_corrupts():
    # the sample in test data is parsed in test_razor.py; this checks the emulator's lines
    stream = RazorStream()
    assert stream.feed(b"#YPRAG=1.00,2.00\r\n#YPRAG=0.00,0.00,0.00,0.00,0.00,-256.00,0.00,0.00,"
                       b"0.00\r\n")
    assert stream.lines_bad == 1
