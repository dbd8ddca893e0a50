"""The device buses: HerkuleX (or Dynamixel) steering servos, RoboClaw motor controllers and
the Razor IMU, each over its own :class:`SerialLink`. Imperative shell around the pure
protocol modules; every call either returns checked values or raises an HwError.

Retries are bounded per call (``retries`` extra attempts, each within ``reply_timeout_s``);
a device that is gone raises DeviceGoneError at once (no retry: the link reopens itself
at most once a second).
"""

from __future__ import annotations

import termios
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple, TypeVar

from mario_hw import dynamixel2 as dxl
from mario_hw import herkulex as hx
from mario_hw import razor
from mario_hw import roboclaw as rc
from mario_hw.errors import DeviceGoneError, DeviceTimeoutError, HwError, ProtocolError
from mario_hw.serial_link import SerialLink

T = TypeVar("T")


@dataclass
class CallStats:
    """Round trips of one bus: count, retries, the last error."""

    calls: int = 0
    retries: int = 0
    failures: int = 0
    last_error: str = ""
    last_round_trip_s: float = 0.0


def with_retries(stats: CallStats, retries: int, call: Callable[[], T],
                 on_retry: Callable[[str], None] | None = None,
                 settle: Callable[[], None] | None = None) -> T:
    """``call()`` with at most ``retries`` extra attempts on timeouts and bad bytes;
    ``settle()`` runs before each retry (let a late reply arrive and drop it)."""
    stats.calls += 1
    for attempt in range(retries + 1):
        t0 = time.perf_counter()
        try:
            out = call()
        except DeviceGoneError as err:
            stats.failures += 1
            stats.last_error = str(err)
            raise
        except (DeviceTimeoutError, ProtocolError) as err:
            stats.last_error = str(err)
            if attempt == retries:
                stats.failures += 1
                raise
            stats.retries += 1
            if on_retry is not None:
                on_retry(f"{err} (retry {attempt + 1}/{retries})")
            if settle is not None:
                settle()
            continue
        stats.last_round_trip_s = time.perf_counter() - t0
        return out
    raise AssertionError("unreachable")


class ServoReading(NamedTuple):
    """One steering servo: angle, rate, status flags (empty when the backend has none)."""

    angle_rad: float
    rate_rad_s: float
    flags: tuple[str, ...]
    faulted: bool


# --------------------------------------------------------------------------- HerkuleX


class HerkulexBus:
    """Four DRS-0101 on one line: S_JOG goals in one packet, RAM reads of each position."""

    def __init__(self, link: SerialLink, calibrations: Sequence[hx.ServoCalibration],
                 reply_timeout_s: float = 0.015, retries: int = 2,
                 max_rate_rad_s: float = hx.MAX_RATE_RAD_S) -> None:
        self.link = link
        self.cal = tuple(calibrations)
        self.reply_timeout_s = reply_timeout_s
        self.retries = retries
        self.max_rate_rad_s = max_rate_rad_s
        self.stats = CallStats()
        self.on_retry: Callable[[str], None] | None = None
        self._last_goal: list[float | None] = [None] * len(self.cal)

    @property
    def ids(self) -> tuple[int, ...]:
        """Servo ids in joint order."""
        return tuple(c.servo_id for c in self.cal)

    def _send(self, packet: hx.Packet) -> None:
        self.link.write(hx.encode(packet))

    def _request(self, packet: hx.Packet, parse: Callable[[hx.Packet], T]) -> T:
        def once() -> T:
            self.link.write(hx.encode(packet))
            raw = self.link.read_until(_one_herkulex_packet, self.reply_timeout_s)
            found = hx.split(raw)
            if not found.packets:
                msg = f"{self.link.port}: no valid reply to {hx.Cmd(packet.cmd).name} " \
                      f"({'; '.join(found.errors) or raw.hex()})"
                raise ProtocolError(msg)
            return parse(found.packets[0])
        return with_retries(self.stats, self.retries, once, self.on_retry, self._settle)

    def _settle(self) -> None:
        self.link.settle(self.reply_timeout_s / 3)

    def configure(self) -> None:
        """Clear alarms and switch torque on for every servo."""
        for pid in self.ids:
            self._send(hx.clear_errors(pid))
            self._send(hx.torque(pid, hx.Torque.ON))
        self._last_goal = [None] * len(self.cal)

    def recover(self, index: int) -> None:
        """Clear one servo's alarm and re-enable its torque."""
        pid = self.ids[index]
        self._send(hx.clear_errors(pid))
        self._send(hx.torque(pid, hx.Torque.ON))

    def set_goals(self, angles_rad: Sequence[float]) -> list[bool]:
        """S_JOG all goals at once, playtime from the largest travel at the rate limit.

        Returns which goals were clipped to the servo's range.
        """
        jogs, clipped, travel = [], [], 0.0
        for k, (cal, angle) in enumerate(zip(self.cal, angles_rad, strict=True)):
            ticks, was = cal.rad_to_ticks(angle)
            clipped.append(was)
            jogs.append(hx.Jog(cal.servo_id, ticks, int(hx.JogSet.GREEN)))
            last = self._last_goal[k]
            travel = max(travel, abs(angle - last) if last is not None else 0.0)
            self._last_goal[k] = angle
        self._send(hx.s_jog(hx.playtime_for(travel, self.max_rate_rad_s), jogs))
        return clipped

    def read(self, index: int) -> ServoReading:
        """Angle, rate and status of servo ``index`` (one RAM read of 6 bytes at 58)."""
        cal = self.cal[index]
        addr = hx.Ram.CALIBRATED_POSITION

        def parse(p: hx.Packet) -> hx.ReadReply:
            return hx.parse_read_ack(p, cal.servo_id, addr, 6)

        reply = self._request(hx.ram_read(cal.servo_id, addr, 6), parse)
        ticks = int.from_bytes(reply.data[0:2], "little") & 0x3FF
        diff = int.from_bytes(reply.data[4:6], "little", signed=True)
        return ServoReading(cal.ticks_to_rad(ticks), cal.rate_to_rad_s(diff),
                            tuple(reply.status.flags()), reply.status.faulted)

    def stat(self, index: int) -> hx.Status:
        """STAT of servo ``index``."""
        pid = self.ids[index]
        return self._request(hx.stat(pid), lambda p: hx.parse_stat_ack(p, pid))

    def torque_off(self) -> None:
        """Every servo limp (shutdown)."""
        for pid in self.ids:
            self._send(hx.torque(pid, hx.Torque.FREE))

    def reboot(self, index: int) -> None:
        """REBOOT servo ``index``."""
        self._send(hx.reboot(self.ids[index]))


def _one_herkulex_packet(buf: bytes) -> bool:
    start = buf.find(hx.HEADER)
    return start >= 0 and len(buf) - start >= 3 and len(buf) - start >= buf[start + 2]


# --------------------------------------------------------------------------- Dynamixel


class DynamixelBus:
    """X-series servos through ``dynamixel-sdk``: GroupSyncWrite goals, GroupSyncRead state."""

    def __init__(self, port: str, baud: int, calibrations: Sequence[dxl.XCalibration],
                 retries: int = 2) -> None:
        import dynamixel_sdk as sdk

        self._sdk = sdk
        self.port_name, self.baud = port, baud
        self.cal = tuple(calibrations)
        self.retries = retries
        self.stats = CallStats()
        self.on_retry: Callable[[str], None] | None = None
        self.port: object | None = None
        self.packet = sdk.PacketHandler(2.0)
        self._state: dict[int, tuple[float, float]] = {}
        self._next_open_s = 0.0

    @property
    def ids(self) -> tuple[int, ...]:
        """Servo ids in joint order."""
        return tuple(c.dxl_id for c in self.cal)

    def _ensure_open(self) -> object:
        import serial

        if self.port is not None:
            return self.port
        now = time.monotonic()
        if now < self._next_open_s:
            msg = f"{self.port_name}: not open"
            raise DeviceGoneError(msg)
        self._next_open_s = now + 1.0
        port = self._sdk.PortHandler(self.port_name)
        try:
            ok = port.openPort() and port.setBaudRate(self.baud)
        except (serial.SerialException, OSError, termios.error) as err:
            msg = f"{self.port_name}: cannot open: {err}"
            raise DeviceGoneError(msg) from None
        if not ok:
            msg = f"{self.port_name}: cannot open at {self.baud} baud"
            raise DeviceGoneError(msg)
        self.port = port
        return port

    def _guard(self, call: Callable[[object], T]) -> T:
        import serial

        port = self._ensure_open()
        try:
            return call(port)
        except (serial.SerialException, OSError, TypeError, termios.error) as err:
            self.close()
            msg = f"{self.port_name}: device lost ({err})"
            raise DeviceGoneError(msg) from None

    def _check(self, result: int, what: str) -> None:
        if result == self._sdk.COMM_SUCCESS:
            return
        text = f"{self.port_name}: {what}: {self.packet.getTxRxResult(result)}"
        if result == self._sdk.COMM_RX_CORRUPT:
            raise ProtocolError(text)
        raise DeviceTimeoutError(text)

    def configure(self) -> None:
        """Torque on for every servo."""
        for i in self.ids:
            def on(port: object, i: int = i) -> None:
                result, _err = self.packet.write1ByteTxRx(port, i, dxl.XReg.TORQUE_ENABLE, 1)
                self._check(result, f"torque on servo {i}")
            with_retries(self.stats, self.retries, lambda on=on: self._guard(on), self.on_retry)

    def recover(self, index: int) -> None:
        """Reboot is Dynamixel's way out of a hardware error; then torque on again."""
        self.configure()

    def set_goals(self, angles_rad: Sequence[float]) -> list[bool]:
        """GroupSyncWrite of Goal Position to all servos; returns the clipped flags."""
        clipped = []

        def write(port: object) -> None:
            group = self._sdk.GroupSyncWrite(port, self.packet, dxl.XReg.GOAL_POSITION, 4)
            for cal, angle in zip(self.cal, angles_rad, strict=True):
                ticks, was = cal.rad_to_ticks(angle)
                clipped.append(was)
                group.addParam(cal.dxl_id, list(ticks.to_bytes(4, "little", signed=True)))
            self._check(group.txPacket(), "sync write goals")

        self._guard(write)
        return clipped

    def _sync_read(self) -> None:
        def read(port: object) -> None:
            group = self._sdk.GroupSyncRead(port, self.packet, dxl.XReg.PRESENT_VELOCITY, 8)
            for i in self.ids:
                group.addParam(i)
            self._check(group.txRxPacket(), "sync read state")
            for cal in self.cal:
                if not group.isAvailable(cal.dxl_id, dxl.XReg.PRESENT_VELOCITY, 8):
                    msg = f"{self.port_name}: no state from servo {cal.dxl_id}"
                    raise DeviceTimeoutError(msg)
                vel = group.getData(cal.dxl_id, dxl.XReg.PRESENT_VELOCITY, 4)
                pos = group.getData(cal.dxl_id, dxl.XReg.PRESENT_POSITION, 4)
                vel = vel - (1 << 32) if vel & 0x80000000 else vel
                pos = pos - (1 << 32) if pos & 0x80000000 else pos
                self._state[cal.dxl_id] = (cal.ticks_to_rad(pos), cal.velocity_to_rad_s(vel))

        with_retries(self.stats, self.retries, lambda: self._guard(read), self.on_retry)

    def read(self, index: int) -> ServoReading:
        """State of servo ``index`` (one GroupSyncRead serves all four: done at index 0)."""
        if index == 0 or self.cal[index].dxl_id not in self._state:
            self._state.clear()
            self._sync_read()
        angle, rate = self._state[self.cal[index].dxl_id]
        return ServoReading(angle, rate, (), False)

    def torque_off(self) -> None:
        """Every servo limp."""
        for i in self.ids:
            self._guard(lambda port, i=i: self.packet.write1ByteTxOnly(
                port, i, dxl.XReg.TORQUE_ENABLE, 0))

    def close(self) -> None:
        """Close the port."""
        if self.port is not None:
            import contextlib

            with contextlib.suppress(Exception):
                self.port.closePort()  # type: ignore[attr-defined]
            self.port = None


# --------------------------------------------------------------------------- RoboClaw


class MotorReading(NamedTuple):
    """Both motors of one controller: encoder angle (rad) and rate (rad/s)."""

    angle_rad: tuple[float, float]
    rate_rad_s: tuple[float, float]


class RoboclawBus:
    """Two-motor controllers sharing a line, addressed 0x80, 0x81, …; motors in joint order."""

    def __init__(self, link: SerialLink, addresses: Sequence[int],
                 encoders: Sequence[rc.WheelEncoder], reply_timeout_s: float = 0.015,
                 retries: int = 2, controller_timeout_s: float = 0.3) -> None:
        if len(encoders) != 2 * len(addresses):
            msg = f"{len(addresses)} controllers need {2 * len(addresses)} encoders, got " \
                  f"{len(encoders)}"
            raise HwError(msg)
        self.link = link
        self.addresses = tuple(addresses)
        self.encoders = tuple(encoders)
        self.reply_timeout_s = reply_timeout_s
        self.retries = retries
        self.controller_timeout_s = controller_timeout_s
        self.stats = {a: CallStats() for a in self.addresses}
        self.on_retry: Callable[[str], None] | None = None

    def _write(self, address: int, packet: bytes) -> None:
        def once() -> None:
            self.link.write(packet)
            rc.check_ack(address, self.link.read_exact(1, self.reply_timeout_s))
        with_retries(self.stats[address], self.retries, once, self.on_retry, self._settle)

    def _settle(self) -> None:
        self.link.settle(self.reply_timeout_s / 3)

    def _read(self, address: int, cmd: int) -> bytes:
        def once() -> bytes:
            self.link.write(rc.read_command(address, cmd))
            raw = self.link.read_exact(rc.READ_LENGTH[cmd] + 2, self.reply_timeout_s)
            return rc.parse_reply(address, cmd, raw)
        return with_retries(self.stats[address], self.retries, once, self.on_retry, self._settle)

    def configure(self, address: int) -> None:
        """Arm the controller-side serial timeout (motors stop if the host goes silent)."""
        self._write(address, rc.set_serial_timeout(address, self.controller_timeout_s))

    def set_speeds(self, address: int, wheel_rad_s: tuple[float, float]) -> None:
        """Both motors of controller ``address`` at these wheel rates."""
        k = 2 * self.addresses.index(address)
        counts = [self.encoders[k + m].counts_s(wheel_rad_s[m]) for m in range(2)]
        self._write(address, rc.mixed_speed(address, counts[0], counts[1]))

    def read(self, address: int) -> MotorReading:
        """Encoder counts and speeds of controller ``address``, as wheel rad and rad/s."""
        k = 2 * self.addresses.index(address)
        counts = rc.parse_encoders(self._read(address, rc.Cmd.READ_ENCODERS))
        s1 = rc.parse_speed(self._read(address, rc.Cmd.READ_SPEED_M1))
        s2 = rc.parse_speed(self._read(address, rc.Cmd.READ_SPEED_M2))
        e1, e2 = self.encoders[k], self.encoders[k + 1]
        return MotorReading((e1.rad(counts.m1_counts), e2.rad(counts.m2_counts)),
                            (e1.rad(s1), e2.rad(s2)))

    def read_encoders(self, address: int) -> rc.Encoders:
        """Both encoder counts of controller ``address`` (one transaction)."""
        return rc.parse_encoders(self._read(address, rc.Cmd.READ_ENCODERS))

    def battery_v(self, address: int) -> float:
        """Main battery voltage seen by controller ``address``."""
        return int.from_bytes(self._read(address, rc.Cmd.READ_MAIN_BATTERY), "big") / 10.0

    def stop(self, address: int) -> None:
        """Both motors of ``address`` to zero speed."""
        self._write(address, rc.mixed_speed(address, 0, 0))


# --------------------------------------------------------------------------- Razor


class ImuReader:
    """A thread that reads Razor lines and keeps the newest readings (bounded queue)."""

    def __init__(self, link: SerialLink, params: razor.RazorParams,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.link = link
        self.params = params
        self.stream = razor.RazorStream()
        self.clock = clock
        self.readings: deque[tuple[float, razor.ImuReading]] = deque(maxlen=20)
        self.last_error = ""
        self.lost = 0
        self.last_sample_s: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="razor")
        self._lock = threading.Lock()

    def start(self) -> ImuReader:
        """Start reading."""
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop and close the port."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self.link.close()

    def drain(self) -> list[tuple[float, razor.ImuReading]]:
        """Readings since the last call, oldest first, with their receive times."""
        with self._lock:
            out = list(self.readings)
            self.readings.clear()
        return out

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.link.read_until(lambda b: b"\n" in b, 0.2)
            except DeviceTimeoutError as err:
                self.last_error = str(err)
                continue
            except DeviceGoneError as err:
                if self.last_error != str(err):
                    self.lost += 1
                self.last_error = str(err)
                self.stream.reset()
                self._stop.wait(0.2)
                continue
            now = self.clock()
            for sample in self.stream.feed(data):
                reading = razor.to_reading(sample, self.params)
                with self._lock:
                    self.readings.append((now, reading))
                self.last_sample_s = now
