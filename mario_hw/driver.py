"""The hardware driver: one control cycle over the servo bus and the motor bus (in parallel,
they are separate serial lines), the IMU read in the background, health and diagnostics.

Imperative shell around :mod:`mario_hw.driver_core`'s rules; no ROS here (the node converts
messages and calls :meth:`HwDriver.command`, :meth:`HwDriver.cycle`, :meth:`shutdown`).
No exception from a device escapes a cycle: it is counted, logged and retried next cycle.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from mario_hw import driver_core as core
from mario_hw.buses import DynamixelBus, HerkulexBus, ImuReader, RoboclawBus
from mario_hw.errors import DeviceGoneError, HwError
from mario_hw.params import HwParams
from mario_hw.serial_link import SerialLink

Log = Callable[[str, str], None]  # (level: "info" | "warn" | "error", text)


class JointSample(NamedTuple):
    """One cycle's joint readings, servo1..4 and motor1..4 (rad, rad/s)."""

    stamp_s: float
    steer_rad: tuple[float, ...]
    steer_rate_rad_s: tuple[float, ...]
    wheel_rad: tuple[float, ...]
    wheel_rate_rad_s: tuple[float, ...]
    fresh: bool  # every device answered this cycle


class DeviceStatus(NamedTuple):
    """Diagnostics of one device."""

    name: str
    level: int                 # 0 OK, 1 WARN, 2 ERROR (diagnostic_msgs levels)
    message: str
    values: dict[str, str]


@dataclass
class CycleTimes:
    """Loop timing, for diagnostics and the bench."""

    cycles: int = 0
    last_s: float = 0.0
    total_s: float = 0.0
    worst_s: float = 0.0
    started_s: float | None = None
    recent: list[float] = field(default_factory=list)

    def add(self, t0: float, t1: float) -> None:
        """One cycle from t0 to t1 (monotonic seconds)."""
        if self.started_s is None:
            self.started_s = t0
        self.cycles += 1
        self.last_s = t1 - t0
        self.total_s += self.last_s
        self.worst_s = max(self.worst_s, self.last_s)


def _log_nowhere(_level: str, _text: str) -> None:
    return None


class HwDriver:
    """Servos + motor controllers + IMU behind one ``cycle()``."""

    def __init__(self, params: HwParams, log: Log = _log_nowhere,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.params = params
        self.log = log
        self.clock = clock
        p = params
        if p.servo_backend == "herkulex":
            self.servo_link: SerialLink | None = SerialLink(p.servo_port, p.servo_baud)
            self.servos: HerkulexBus | DynamixelBus = HerkulexBus(
                self.servo_link, p.servo_calibrations(), p.reply_timeout_s, p.retries,
                p.max_steer_rate_rad_s)
        else:
            self.servo_link = None
            self.servos = DynamixelBus(p.servo_port, p.servo_baud, p.dynamixel_calibrations(),
                                       p.retries)
        self.motor_link = SerialLink(p.motor_port, p.motor_baud)
        self.motors = RoboclawBus(self.motor_link, p.motor_addresses, p.wheel_encoders(),
                                  p.reply_timeout_s, p.retries, p.controller_timeout_s)
        self.imu = (ImuReader(SerialLink(p.imu_port, p.imu_baud), p.razor_params(), clock)
                    if p.imu_enabled else None)
        retry_log = lambda text: self.log("debug", text)  # noqa: E731
        self.servos.on_retry = retry_log
        self.motors.on_retry = retry_log
        self.servo_health = [core.DeviceHealth(f"servo{k + 1} (id {i})")
                             for k, i in enumerate(p.servo_ids)]
        self.motor_health = {a: core.DeviceHealth(f"motor controller {a:#x}")
                             for a in p.motor_addresses}
        self._servos_ready = False
        self._motors_ready = dict.fromkeys(p.motor_addresses, False)
        self._steer = [0.0] * 4
        self._steer_rate = [0.0] * 4
        self._wheel = [0.0] * 4
        self._wheel_rate = [0.0] * 4
        self._command: tuple[tuple[float, ...], tuple[float, ...]] | None = None
        self._command_s: float | None = None
        self._recover_after_s = [0.0] * 4
        self.last_targets = core.Targets(None, (0.0,) * 4, "no command")
        self.times = CycleTimes()
        self.clipped_commands = 0
        self.stopped_by = ""
        self._next_log_s: dict[str, float] = {}
        self._pool = ThreadPoolExecutor(max_workers=2, thread_name_prefix="hw-bus")
        self._closed = False

    # -- inputs ------------------------------------------------------------------------

    def start(self) -> None:
        """Start the IMU reader (buses are configured on their first cycle)."""
        if self.imu is not None:
            self.imu.start()

    def command(self, steer_rad: tuple[float, ...], wheel_rad_s: tuple[float, ...],
                now_s: float | None = None) -> None:
        """A /joint_commands: steering clipped to the joint limits (logged), NaN refused."""
        if not all(math.isfinite(v) for v in (*steer_rad, *wheel_rad_s)):
            self._throttled("nan", f"refused non-finite joint command {steer_rad} {wheel_rad_s}")
            return
        steer, clipped = core.clip_steering(steer_rad, self.params.steer_limit_rad)
        wheel, wclipped = core.clip_wheels(wheel_rad_s, self.params.max_wheel_rate_rad_s)
        if clipped or wclipped:
            self.clipped_commands += 1
            self._throttled("clip", f"joint command clipped to the limits: servo {clipped} "
                                    f"motor {wclipped} (steer {steer_rad}, wheel {wheel_rad_s}; "
                                    f"{self.clipped_commands} clipped so far)")
        self._command = (steer, wheel)
        self._command_s = self.clock() if now_s is None else now_s

    @property
    def last_command_s(self) -> float | None:
        """When the last accepted command arrived (the driver's clock)."""
        return self._command_s

    def _throttled(self, key: str, text: str, period_s: float = 1.0) -> None:
        """A warning at most once per ``period_s`` for ``key`` (commands come at 50 Hz)."""
        now = self.clock()
        if now >= self._next_log_s.get(key, -math.inf):
            self._next_log_s[key] = now + period_s
            self.log("warn", text)

    # -- the cycle ---------------------------------------------------------------------

    def failing(self) -> list[str]:
        """Devices that have failed ``stop_after_failures`` cycles in a row."""
        return core.failing([*self.servo_health, *self.motor_health.values()],
                            self.params.stop_after_failures)

    def cycle(self) -> JointSample:
        """Send the targets, read every joint; never raises on a device error."""
        t0 = self.clock()
        steer_cmd, wheel_cmd = self._command if self._command else (None, (0.0,) * 4)
        targets = core.targets(t0, steer_cmd, wheel_cmd, self._command_s,
                               self.params.command_timeout_s, self.failing())
        if targets.reason != self.last_targets.reason:
            if targets.reason.startswith(("watchdog", "faults")):
                self.stopped_by = targets.reason
                self.log("warn", f"wheels stopped: {targets.reason}")
            elif targets.reason == "command" and self.last_targets.reason != "no command":
                self.log("info", "wheels follow commands again")
        self.last_targets = targets
        servo_job = self._pool.submit(self._servo_cycle, targets, t0)
        try:
            motor_ok = self._motor_cycle(targets)
        except Exception as err:  # a bug must not take the watchdog and the logs with it
            motor_ok = self._unexpected(err, list(self.motor_health.values()))
        try:
            servo_ok = servo_job.result()
        except Exception as err:
            servo_ok = self._unexpected(err, self.servo_health)
        t1 = self.clock()
        self.times.add(t0, t1)
        return JointSample(t1, tuple(self._steer), tuple(self._steer_rate), tuple(self._wheel),
                           tuple(self._wheel_rate), servo_ok and motor_ok)

    def _unexpected(self, err: Exception, healths: list[core.DeviceHealth]) -> bool:
        self.log("error", f"unexpected {type(err).__name__} in the driver: {err}")
        for h in healths:
            h.failure(f"{type(err).__name__}: {err}", self.params.stop_after_failures)
        return False

    def _note(self, message: str | None, level: str = "warn") -> None:
        if message:
            self.log(level, message)

    def _servo_cycle(self, targets: core.Targets, now_s: float) -> bool:
        stop_after = self.params.stop_after_failures
        try:
            if not self._servos_ready:
                self.servos.configure()
                self._servos_ready = True
            if targets.steer_rad is not None:
                self.servos.set_goals(targets.steer_rad)
        except HwError as err:
            self._servos_ready = False
            for h in self.servo_health:
                self._note(h.failure(str(err), stop_after))
            return False
        ok = True
        for k, health in enumerate(self.servo_health):
            try:
                reading = self.servos.read(k)
            except DeviceGoneError as err:
                self._servos_ready = False
                for h in self.servo_health[k:]:
                    self._note(h.failure(str(err), stop_after))
                return False
            except HwError as err:
                self._note(health.failure(str(err), stop_after))
                ok = False
                continue
            self._steer[k], self._steer_rate[k] = reading.angle_rad, reading.rate_rad_s
            if reading.faulted:
                ok = False
                self._note(health.failure(f"alarm {', '.join(reading.flags)}", stop_after))
                if now_s >= self._recover_after_s[k]:  # clear it, at most once a second
                    self._recover_after_s[k] = now_s + 1.0
                    try:
                        self.servos.recover(k)
                    except HwError as err:
                        self._note(f"{health.name}: could not clear the alarm: {err}")
                continue
            self._note(health.success(), "info")
        return ok

    def _motor_cycle(self, targets: core.Targets) -> bool:
        stop_after = self.params.stop_after_failures
        ok = True
        for c, (address, health) in enumerate(self.motor_health.items()):
            wheels = (targets.wheel_rad_s[2 * c], targets.wheel_rad_s[2 * c + 1])
            try:
                if not self._motors_ready[address]:
                    self.motors.configure(address)
                    self._motors_ready[address] = True
                self.motors.set_speeds(address, wheels)
                reading = self.motors.read(address)
            except DeviceGoneError as err:
                for a, h in list(self.motor_health.items())[c:]:
                    self._motors_ready[a] = False
                    self._note(h.failure(str(err), stop_after))
                return False
            except HwError as err:
                self._motors_ready[address] = False  # re-arm its timeout when it answers
                self._note(health.failure(str(err), stop_after))
                ok = False
                continue
            self._wheel[2 * c:2 * c + 2] = reading.angle_rad
            self._wheel_rate[2 * c:2 * c + 2] = reading.rate_rad_s
            self._note(health.success(), "info")
        return ok

    # -- outputs -----------------------------------------------------------------------

    def imu_readings(self) -> list:
        """IMU readings since the last call (receive time, :class:`razor.ImuReading`)."""
        return self.imu.drain() if self.imu is not None else []

    def diagnostics(self) -> list[DeviceStatus]:
        """One status per device, with its values and error counts."""
        out = []
        stop_after = self.params.stop_after_failures
        for k, h in enumerate(self.servo_health):
            values = {"angle_rad": f"{self._steer[k]:.4f}",
                      "rate_rad_s": f"{self._steer_rate[k]:.3f}"}
            out.append(_status(h, stop_after, values, self.params.servo_port))
        for c, (address, h) in enumerate(self.motor_health.items()):
            values = {f"motor{2 * c + m + 1}_rate_rad_s": f"{self._wheel_rate[2 * c + m]:.3f}"
                      for m in range(2)}
            stats = self.motors.stats[address]
            values.update(retries=str(stats.retries),
                          round_trip_ms=f"{stats.last_round_trip_s * 1e3:.2f}")
            out.append(_status(h, stop_after, values, self.params.motor_port))
        if self.imu is not None:
            s = self.imu.stream
            age = (self.clock() - self.imu.last_sample_s if self.imu.last_sample_s is not None
                   else math.inf)
            level = 0 if age < 0.5 else 2
            msg = "ok" if level == 0 else f"no IMU line for {age:.1f} s"
            if level == 0 and s.lines_bad:
                msg = f"ok ({s.lines_bad} malformed lines skipped)"
            out.append(DeviceStatus("mario_hw: imu (razor)", level, msg, {
                "port": self.params.imu_port, "lines_ok": str(s.lines_ok),
                "lines_bad": str(s.lines_bad), "last_error": s.last_error or self.imu.last_error,
            }))
        t = self.times
        rate = t.cycles / (self.clock() - t.started_s) if t.started_s and t.cycles else 0.0
        out.append(DeviceStatus("mario_hw: control loop", 0 if not self.failing() else 2,
                                self.last_targets.reason, {
                                    "cycles": str(t.cycles), "rate_hz": f"{rate:.1f}",
                                    "last_cycle_ms": f"{t.last_s * 1e3:.2f}",
                                    "worst_cycle_ms": f"{t.worst_s * 1e3:.2f}",
                                    "clipped_commands": str(self.clipped_commands)}))
        return out

    def shutdown(self) -> None:
        """Wheels stopped, servo torque off, ports closed (each step tried even if one fails)."""
        if self._closed:
            return
        self._closed = True
        for address in self.params.motor_addresses:
            for _ in range(2):
                try:
                    self.motors.stop(address)
                    break
                except Exception as err:
                    self.log("warn", f"shutdown: could not stop controller {address:#x}: {err}")
        try:
            self.servos.torque_off()
        except Exception as err:
            self.log("warn", f"shutdown: could not switch servo torque off: {err}")
        self._pool.shutdown(wait=True)
        if self.imu is not None:
            self.imu.stop()
        self.motor_link.close()
        if self.servo_link is not None:
            self.servo_link.close()
        elif isinstance(self.servos, DynamixelBus):
            self.servos.close()


def _status(h: core.DeviceHealth, stop_after: int, values: dict[str, Any],
            port: str) -> DeviceStatus:
    level = 0 if h.consecutive == 0 else (2 if h.consecutive >= stop_after else 1)
    message = "ok" if level == 0 else f"{h.consecutive} failed cycle(s): {h.last_error}"
    return DeviceStatus(f"mario_hw: {h.name}", level, message, {
        "port": port, **{k: str(v) for k, v in values.items()},
        "errors": str(h.errors), "answered": str(h.answered), "last_error": h.last_error})
