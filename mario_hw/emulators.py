"""Device emulators on pseudo-terminals: HerkuleX servos, RoboClaw controllers, a Dynamixel
bus, the Razor IMU and a joystick, speaking the real bytes with simple physics and faults.

Each device owns a pty pair; ``link`` is a symlink to the slave (as udev's /dev/mario/* names
are on the robot), so pyserial opens it like a real port. Replies are held back for the
time their bytes (and the request's) take on the wire at ``baud`` (10 bits per byte), so
round trips are what a real line would give. Faults are injected per reply (``inject``):
no reply, a late reply, a bad checksum, a truncated reply, garbage instead of the reply,
and unplugging (the pty closes and the symlink goes; ``replug`` brings a new one).
"""

from __future__ import annotations

import contextlib
import errno
import math
import os
import random
import threading
import time
import tty
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path

from mario_hw import dynamixel2 as dxl
from mario_hw import herkulex as hx
from mario_hw import razor
from mario_hw import roboclaw as rc

_TICK_S = 0.02  # physics is exact for any step; requests bring it up to date first
_LATE_S = 0.15
_GARBAGE = b"\x13\x37\x00\xaa\x55\x0f\xf0\x42"
_STALE_INPUT_S = 0.02  # a partial request older than this is dropped (the device's timeout)


class Fault(StrEnum):
    """Fault classes a device can be told to show."""

    NO_REPLY = "no_reply"
    LATE_REPLY = "late_reply"
    BAD_CHECKSUM = "bad_checksum"
    TRUNCATED = "truncated"
    GARBAGE = "garbage"
    UNPLUGGED = "unplugged"


@dataclass
class _Plan:
    kind: Fault
    remaining: int | None
    until_s: float | None
    target: int | None


@dataclass
class DeviceStats:
    """What a device has seen: requests by command, replies, faults applied."""

    requests: dict[str, int] = field(default_factory=dict)
    replies: int = 0
    faults: dict[str, int] = field(default_factory=dict)
    bad_requests: int = 0

    def count(self, name: str) -> None:
        """One more request called ``name``."""
        self.requests[name] = self.requests.get(name, 0) + 1


class PtyDevice:
    """A serial device on a pty, served by a thread; subclasses speak a protocol."""

    name = "device"

    def __init__(self, link: str | Path, baud: int = 115200) -> None:
        self.link = Path(link)
        self.baud = baud
        self.stats = DeviceStats()
        self.lock = threading.RLock()
        self._plans: list[_Plan] = []
        self._outbox: list[tuple[float, bytes]] = []
        self._master: int | None = None
        self._slave: int | None = None
        self._buffer = b""
        self._buffer_t = 0.0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._last_tick = time.monotonic()
        self.rng = random.Random(0)

    # -- lifecycle ---------------------------------------------------------------------

    def start(self) -> PtyDevice:
        """Plug in and serve."""
        self._plug()
        self._thread = threading.Thread(target=self._serve, daemon=True, name=self.name)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and unplug."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._unplug()

    def __enter__(self) -> PtyDevice:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _plug(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self.link.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.link.with_name(f".{self.link.name}.tmp")
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        tmp.symlink_to(os.ttyname(slave))
        tmp.replace(self.link)
        with self.lock:
            self._master, self._slave = master, slave
            self._buffer = b""
            self._outbox.clear()

    def _unplug(self) -> None:
        with self.lock:
            with contextlib.suppress(FileNotFoundError):
                self.link.unlink()
            for fd in (self._master, self._slave):
                if fd is not None:
                    with contextlib.suppress(OSError):
                        os.close(fd)
            self._master = self._slave = None

    @property
    def plugged(self) -> bool:
        """Whether the device is plugged in."""
        return self._master is not None

    def unplug(self) -> None:
        """Pull the cable: the pty closes, the symlink goes."""
        self._count_fault(Fault.UNPLUGGED)
        self._unplug()

    def replug(self) -> None:
        """Plug back in (a new pty behind the same symlink, as udev does)."""
        if not self.plugged:
            self._plug()

    # -- faults ------------------------------------------------------------------------

    def inject(self, kind: Fault | str, count: int | None = 1, duration_s: float | None = None,
               target: int | None = None) -> None:
        """Show ``kind`` on the next ``count`` replies (None: all) or for ``duration_s``;
        ``target`` limits it to one servo id or controller address."""
        kind = Fault(kind)
        if kind is Fault.UNPLUGGED:
            self.unplug()
            return
        until = time.monotonic() + duration_s if duration_s is not None else None
        with self.lock:
            self._plans.append(_Plan(kind, None if until else count, until, target))

    def clear_faults(self) -> None:
        """No more injected faults."""
        with self.lock:
            self._plans.clear()

    def _count_fault(self, kind: Fault) -> None:
        self.stats.faults[kind.value] = self.stats.faults.get(kind.value, 0) + 1

    def _fault_for(self, target: int | None, now: float) -> Fault | None:
        with self.lock:
            self._plans = [p for p in self._plans if (p.until_s is None or p.until_s > now)
                           and (p.remaining is None or p.remaining > 0)]
            for plan in self._plans:
                if plan.target is None or plan.target == target:
                    if plan.remaining is not None:
                        plan.remaining -= 1
                    self._count_fault(plan.kind)
                    return plan.kind
        return None

    # -- serving -----------------------------------------------------------------------

    def wire_s(self, n_bytes: int) -> float:
        """Time ``n_bytes`` take on the line (8N1: 10 bits a byte)."""
        return n_bytes * 10.0 / self.baud

    def send(self, reply: bytes, request_len: int, now: float, target: int | None = None,
             corrupt: int | None = None) -> None:
        """Queue ``reply`` after the wire time, with whatever fault applies to ``target``.

        ``corrupt`` is the index of a checksum byte to damage for BAD_CHECKSUM.
        """
        fault = self._fault_for(target, now)
        delay = self.wire_s(request_len + len(reply)) + 1e-4
        if fault is Fault.NO_REPLY:
            return
        if fault is Fault.LATE_REPLY:
            delay += _LATE_S
        elif fault is Fault.BAD_CHECKSUM:
            k = corrupt if corrupt is not None else len(reply) - 1
            reply = reply[:k] + bytes([reply[k] ^ 0x02]) + reply[k + 1:]
        elif fault is Fault.TRUNCATED:
            reply = reply[:len(reply) // 2]
        elif fault is Fault.GARBAGE:
            reply = _GARBAGE[:max(len(reply), 1)]
        self.stats.replies += 1
        with self.lock:
            due = now + delay
            if self._outbox:  # one line: a reply goes out after the one before it
                due = max(due, self._outbox[-1][0] + self.wire_s(len(reply)))
            self._outbox.append((due, reply))

    def write_now(self, data: bytes) -> None:
        """Write to the line at once (streaming devices); dropped if nobody drains it."""
        with self.lock:
            if self._master is None:
                return
            try:
                os.write(self._master, data)
            except OSError as err:
                if err.errno not in (errno.EAGAIN, errno.EIO):
                    raise

    def _serve(self) -> None:
        import select

        while not self._stop.is_set():
            now = time.monotonic()
            with self.lock:
                master = self._master
                due = [o for o in self._outbox if o[0] <= now]
                self._outbox = [o for o in self._outbox if o[0] > now]
                wait = min([o[0] for o in self._outbox] + [self.next_wakeup(now)]) - now
            for _, data in due:
                self.write_now(data)
            self._tick(now)
            if master is None:
                time.sleep(_TICK_S)
                continue
            try:
                ready, _, _ = select.select([master], [], [], max(wait, 0.0))
            except (OSError, ValueError):
                continue
            if not ready:
                continue
            try:
                data = os.read(master, 4096)
            except OSError:
                time.sleep(_TICK_S)  # nobody has the slave open: EIO until they do
                continue
            now = time.monotonic()
            self._tick(now)
            with self.lock:
                if self._buffer and now - self._buffer_t > _STALE_INPUT_S:
                    self.stats.bad_requests += 1
                    self._buffer = b""
                self._buffer += data
                self._buffer_t = now
                self._buffer = self.on_bytes(self._buffer, now)

    def next_wakeup(self, now: float) -> float:
        """When the device next wants to act on its own (streaming devices: the next line)."""
        return now + _TICK_S

    def _tick(self, now: float) -> None:
        dt = now - self._last_tick
        if dt > 0:
            with self.lock:
                self.physics(now, dt)
            self._last_tick = now

    def on_bytes(self, buffer: bytes, now: float) -> bytes:
        """Handle what has arrived; return the unconsumed rest."""
        raise NotImplementedError

    def physics(self, now: float, dt: float) -> None:
        """Advance the device's state by ``dt`` seconds."""


# --------------------------------------------------------------------------- HerkuleX


@dataclass
class ServoState:
    """One DRS-0101 on the bus."""

    servo_id: int
    position_ticks: float = float(hx.CENTER_TICKS)
    goal_ticks: float = float(hx.CENTER_TICKS)
    rate_ticks_s: float = 0.0
    velocity_ticks_s: float = 0.0
    torque: int = int(hx.Torque.FREE)
    led: int = 0
    error: int = 0
    detail: int = 0
    jogs: int = 0
    last_goal_ticks: int | None = None
    eep: bytearray = field(default_factory=lambda: bytearray(54))

    def status(self) -> hx.Status:
        """Status bytes as the servo reports them now."""
        detail = self.detail
        if abs(self.velocity_ticks_s) > 1.0:
            detail |= hx.StatusDetail.MOVING
        if abs(self.position_ticks - self.goal_ticks) <= 1.0:
            detail |= hx.StatusDetail.INPOSITION
        if self.torque == hx.Torque.ON:
            detail |= hx.StatusDetail.MOTOR_ON
        return hx.Status.from_bytes(self.error, detail)

    def ram(self) -> bytes:
        """The RAM register image (addresses 0..73)."""
        ram = bytearray(74)
        ram[0], ram[1] = self.servo_id, 1
        ram[20:22] = hx.MIN_TICKS.to_bytes(2, "little")
        ram[22:24] = hx.MAX_TICKS.to_bytes(2, "little")
        status = self.status()
        ram[48], ram[49] = int(status.error), int(status.detail)
        ram[52], ram[53] = self.torque, self.led
        ram[54], ram[55] = 100, 0x9E          # 7.4 V at 0.074 V/LSB; ~25 °C
        pos = round(self.position_ticks)
        ram[58:60] = pos.to_bytes(2, "little")
        ram[60:62] = pos.to_bytes(2, "little")
        diff = round(self.velocity_ticks_s * hx.PLAYTIME_S)
        ram[62:64] = diff.to_bytes(2, "little", signed=True)
        ram[68:70] = round(self.goal_ticks).to_bytes(2, "little")
        return bytes(ram)


class HerkulexEmulator(PtyDevice):
    """DRS-0101 servos sharing one serial line (ACK policy 1: replies to READ and STAT)."""

    name = "herkulex"

    def __init__(self, link: str | Path, ids: tuple[int, ...] = (1, 2, 3, 4),
                 baud: int = 115200) -> None:
        super().__init__(link, baud)
        self.servos = {i: ServoState(i) for i in ids}
        for s in self.servos.values():
            s.eep[0], s.eep[1], s.eep[6], s.eep[7] = 0x01, 0x01, s.servo_id, 1

    def set_error(self, servo_id: int, error: hx.StatusError) -> None:
        """Raise an alarm: a fault cuts the torque, as the default alarm policy does."""
        with self.lock:
            s = self.servos[servo_id]
            s.error |= int(error)
            if error & hx.FAULTS:
                s.torque = int(hx.Torque.FREE)

    def on_bytes(self, buffer: bytes, now: float) -> bytes:
        found = hx.split(buffer)
        if found.errors:
            self.stats.bad_requests += len(found.errors)
        for packet in found.packets:
            self._handle(packet, now)
        return found.rest

    def _handle(self, p: hx.Packet, now: float) -> None:
        name = hx.Cmd(p.cmd).name if p.cmd in hx.Cmd._value2member_map_ else f"cmd{p.cmd}"
        self.stats.count(name)
        size = hx.MIN_PACKET + len(p.data)
        if p.cmd in (hx.Cmd.S_JOG, hx.Cmd.I_JOG):
            playtime, jogs = hx.parse_jogs(p)
            for j in jogs:
                s = self.servos.get(j.pid)
                if s is None:
                    continue
                units = playtime if playtime is not None else j.playtime
                s.goal_ticks = float(min(max(j.value, hx.MIN_TICKS), hx.MAX_TICKS))
                s.last_goal_ticks = j.value
                travel = abs(s.goal_ticks - s.position_ticks)
                max_rate = hx.MAX_RATE_RAD_S / hx.TICK_RAD
                s.rate_ticks_s = min(max_rate, travel / max(units * hx.PLAYTIME_S, 1e-3))
                s.jogs += 1
            return
        targets = list(self.servos) if p.pid == hx.BROADCAST_ID else [p.pid]
        for pid in targets:
            s = self.servos.get(pid)
            if s is None:
                continue
            if p.cmd in (hx.Cmd.RAM_WRITE, hx.Cmd.EEP_WRITE) and len(p.data) >= 2:
                addr, values = p.data[0], p.data[2:2 + p.data[1]]
                if p.cmd == hx.Cmd.EEP_WRITE:
                    s.eep[addr:addr + len(values)] = values
                    continue
                for k, v in enumerate(values):
                    self._ram_write(s, addr + k, v)
            elif p.cmd in (hx.Cmd.RAM_READ, hx.Cmd.EEP_READ) and p.pid != hx.BROADCAST_ID:
                addr, length = p.data[0], p.data[1]
                image = s.ram() if p.cmd == hx.Cmd.RAM_READ else bytes(s.eep)
                reply = hx.encode(hx.read_ack(pid, addr, image[addr:addr + length], s.status(),
                                              eep=p.cmd == hx.Cmd.EEP_READ))
                self.send(reply, size, now, pid, corrupt=5)
            elif p.cmd == hx.Cmd.STAT and p.pid != hx.BROADCAST_ID:
                self.send(hx.encode(hx.stat_ack(pid, s.status())), size, now, pid, corrupt=5)
            elif p.cmd == hx.Cmd.REBOOT:
                self.servos[pid] = ServoState(pid, position_ticks=s.position_ticks,
                                              goal_ticks=s.position_ticks, eep=s.eep)

    @staticmethod
    def _ram_write(s: ServoState, addr: int, value: int) -> None:
        if addr == hx.Ram.TORQUE_CONTROL:
            if value == hx.Torque.ON and s.error & hx.FAULTS:
                return  # an alarm must be cleared first
            s.torque = value
            if value != hx.Torque.ON:
                s.goal_ticks = s.position_ticks
        elif addr == hx.Ram.LED_CONTROL:
            s.led = value
        elif addr == hx.Ram.STATUS_ERROR:
            s.error = value
        elif addr == hx.Ram.STATUS_DETAIL:
            s.detail = value

    def physics(self, now: float, dt: float) -> None:
        for s in self.servos.values():
            before = s.position_ticks
            if s.torque == hx.Torque.ON:
                step = s.rate_ticks_s * dt
                gap = s.goal_ticks - s.position_ticks
                s.position_ticks += max(-step, min(step, gap))
            s.velocity_ticks_s = (s.position_ticks - before) / dt


# --------------------------------------------------------------------------- RoboClaw


@dataclass
class ControllerState:
    """One two-motor controller."""

    address: int
    command_counts_s: list[int] = field(default_factory=lambda: [0, 0])
    speed_counts_s: list[float] = field(default_factory=lambda: [0.0, 0.0])
    encoder_counts: list[float] = field(default_factory=lambda: [0.0, 0.0])
    timeout_s: float = 0.0
    last_packet_s: float = 0.0
    timed_out: bool = False
    speed_commands: int = 0


class RoboclawEmulator(PtyDevice):
    """Packet-serial motor controllers on one line, each answering to its address.

    Each motor's speed follows its command within ``accel_counts_s2``; encoders integrate
    the speed. With a serial timeout set, both motors stop when no valid packet arrives.
    """

    name = "roboclaw"

    def __init__(self, link: str | Path, addresses: tuple[int, ...] = (0x80, 0x81),
                 baud: int = 115200, accel_counts_s2: float = 40000.0) -> None:
        super().__init__(link, baud)
        self.controllers = {a: ControllerState(a) for a in addresses}
        self.accel_counts_s2 = accel_counts_s2

    def on_bytes(self, buffer: bytes, now: float) -> bytes:
        while buffer:
            address = buffer[0]
            if not rc.MIN_ADDRESS <= address <= rc.MAX_ADDRESS:
                self.stats.bad_requests += 1
                buffer = buffer[1:]
                continue
            if len(buffer) < 2:
                return buffer
            cmd = buffer[1]
            if cmd in rc.READ_LENGTH:
                self._read(address, cmd, now)
                buffer = buffer[2:]
            elif cmd in rc.WRITE_LENGTH:
                n = 2 + rc.WRITE_LENGTH[cmd] + 2
                if len(buffer) < n:
                    return buffer
                packet, buffer = buffer[:n], buffer[n:]
                if rc.crc16_xmodem(packet) != 0:
                    self.stats.bad_requests += 1  # a bad CRC is ignored, not answered
                    continue
                self._write(address, cmd, packet[2:-2], now)
            else:
                self.stats.bad_requests += 1
                buffer = buffer[2:]
        return b""

    def _read(self, address: int, cmd: int, now: float) -> None:
        c = self.controllers.get(address)
        if c is None:
            return
        self.stats.count(rc.Cmd(cmd).name)
        c.last_packet_s, c.timed_out = now, False
        if cmd == rc.Cmd.READ_ENCODERS:
            data = b"".join(_i32(round(e)) for e in c.encoder_counts)
        elif cmd in (rc.Cmd.READ_ENC_M1, rc.Cmd.READ_ENC_M2):
            data = _i32(round(c.encoder_counts[cmd - rc.Cmd.READ_ENC_M1])) + b"\x00"
        elif cmd in (rc.Cmd.READ_SPEED_M1, rc.Cmd.READ_SPEED_M2):
            v = round(c.speed_counts_s[cmd - rc.Cmd.READ_SPEED_M1])
            data = _i32(v) + bytes([1 if v < 0 else 0])
        elif cmd == rc.Cmd.READ_MAIN_BATTERY:
            data = (121).to_bytes(2, "big")   # 12.1 V
        else:  # READ_SERIAL_TIMEOUT
            data = bytes([round(c.timeout_s * 10)])
        reply = rc.reply(address, cmd, data)
        self.send(reply, 2, now, address, corrupt=len(reply) - 1)

    def _write(self, address: int, cmd: int, data: bytes, now: float) -> None:
        c = self.controllers.get(address)
        if c is None:
            return
        self.stats.count(rc.Cmd(cmd).name)
        c.last_packet_s, c.timed_out = now, False
        if cmd == rc.Cmd.MIXED_SPEED:
            c.command_counts_s = [rc.i32(data[:4]), rc.i32(data[4:8])]
            c.speed_commands += 1
        elif cmd in (rc.Cmd.SPEED_M1, rc.Cmd.SPEED_M2):
            c.command_counts_s[cmd - rc.Cmd.SPEED_M1] = rc.i32(data)
            c.speed_commands += 1
        elif cmd == rc.Cmd.SET_SERIAL_TIMEOUT:
            c.timeout_s = data[0] / 10.0
        elif cmd == rc.Cmd.RESET_ENCODERS:
            c.encoder_counts = [0.0, 0.0]
        self.send(bytes([rc.ACK]), 2 + len(data) + 2, now, address, corrupt=0)

    def physics(self, now: float, dt: float) -> None:
        for c in self.controllers.values():
            if c.timeout_s > 0 and now - c.last_packet_s > c.timeout_s and not c.timed_out:
                c.command_counts_s = [0, 0]
                c.timed_out = True
            for m in range(2):
                step = self.accel_counts_s2 * dt
                gap = c.command_counts_s[m] - c.speed_counts_s[m]
                c.speed_counts_s[m] += max(-step, min(step, gap))
                c.encoder_counts[m] += c.speed_counts_s[m] * dt


def _i32(value: int) -> bytes:
    return int(value).to_bytes(4, "big", signed=True)


# --------------------------------------------------------------------------- Dynamixel


@dataclass
class DxlServoState:
    """One X-series servo in position mode."""

    dxl_id: int
    position_ticks: float = float(dxl.X_CENTER_TICKS)
    goal_ticks: float = float(dxl.X_CENTER_TICKS)
    velocity_ticks_s: float = 0.0
    torque: int = 0
    writes: int = 0


class DynamixelEmulator(PtyDevice):
    """X-series servos on a Protocol 2.0 bus: PING, READ, WRITE, SYNC_READ, SYNC_WRITE."""

    name = "dynamixel"
    rate_ticks_s = 6.0 * dxl.X_TICKS_PER_REV / 60.0 * 8  # ~48 rpm no-load

    def __init__(self, link: str | Path, ids: tuple[int, ...] = (1, 2, 3, 4),
                 baud: int = 1_000_000) -> None:
        super().__init__(link, baud)
        self.servos = {i: DxlServoState(i) for i in ids}

    def _table(self, s: DxlServoState) -> bytes:
        t = bytearray(150)
        t[0:2] = (1060).to_bytes(2, "little")  # XL430-W250
        t[11] = 3
        t[64] = s.torque
        t[116:120] = round(s.goal_ticks).to_bytes(4, "little", signed=True)
        rpm = s.velocity_ticks_s / dxl.X_TICKS_PER_REV * 60.0
        t[128:132] = round(rpm / dxl.X_VELOCITY_UNIT_RPM).to_bytes(4, "little", signed=True)
        t[132:136] = round(s.position_ticks).to_bytes(4, "little", signed=True)
        return bytes(t)

    def on_bytes(self, buffer: bytes, now: float) -> bytes:
        found = dxl.split(buffer)
        self.stats.bad_requests += len(found.errors)
        for p in found.packets:
            self._handle(p, now)
        return found.rest

    def _reply(self, dxl_id: int, params: bytes, request_len: int, now: float) -> None:
        raw = dxl.encode(dxl.status(dxl_id, 0, params))
        self.send(raw, request_len, now, dxl_id, corrupt=len(raw) - 1)

    def _handle(self, p: dxl.Packet, now: float) -> None:
        name = (dxl.Instruction(p.instruction).name
                if p.instruction in dxl.Instruction._value2member_map_ else str(p.instruction))
        self.stats.count(name)
        n = len(dxl.encode(p))
        if p.instruction == dxl.Instruction.SYNC_WRITE:
            addr, length = int.from_bytes(p.params[0:2], "little"), int.from_bytes(
                p.params[2:4], "little")
            body = p.params[4:]
            for k in range(0, len(body), 1 + length):
                s = self.servos.get(body[k])
                if s is not None:
                    self._write(s, addr, body[k + 1:k + 1 + length])
            return
        if p.instruction == dxl.Instruction.SYNC_READ:
            addr, length = int.from_bytes(p.params[0:2], "little"), int.from_bytes(
                p.params[2:4], "little")
            for i in p.params[4:]:
                s = self.servos.get(i)
                if s is not None:
                    self._reply(i, self._table(s)[addr:addr + length], n, now)
                    n = 0
            return
        s = self.servos.get(p.dxl_id)
        if s is None:
            return
        if p.instruction == dxl.Instruction.PING:
            self._reply(s.dxl_id, bytes([0x24, 0x04, 0x26]), n, now)
        elif p.instruction == dxl.Instruction.READ:
            addr, length = int.from_bytes(p.params[0:2], "little"), int.from_bytes(
                p.params[2:4], "little")
            self._reply(s.dxl_id, self._table(s)[addr:addr + length], n, now)
        elif p.instruction == dxl.Instruction.WRITE:
            self._write(s, int.from_bytes(p.params[0:2], "little"), p.params[2:])
            self._reply(s.dxl_id, b"", n, now)
        elif p.instruction == dxl.Instruction.REBOOT:
            s.torque = 0
            self._reply(s.dxl_id, b"", n, now)

    @staticmethod
    def _write(s: DxlServoState, addr: int, data: bytes) -> None:
        if addr == dxl.XReg.TORQUE_ENABLE and data:
            s.torque = data[0]
        elif addr == dxl.XReg.GOAL_POSITION and len(data) == 4:
            s.goal_ticks = float(int.from_bytes(data, "little", signed=True))
            s.writes += 1

    def physics(self, now: float, dt: float) -> None:
        for s in self.servos.values():
            before = s.position_ticks
            if s.torque:
                step = self.rate_ticks_s * dt
                s.position_ticks += max(-step, min(step, s.goal_ticks - s.position_ticks))
            s.velocity_ticks_s = (s.position_ticks - before) / dt


# --------------------------------------------------------------------------- Razor IMU


class RazorEmulator(PtyDevice):
    """The AHRS firmware streaming ``#YPRAG=`` lines at ``rate_hz`` (board level, at rest,
    turning at ``yaw_rate_rad_s`` about the vertical if set)."""

    name = "razor"

    def __init__(self, link: str | Path, rate_hz: float = 50.0, baud: int = 57600) -> None:
        super().__init__(link, baud)
        self.rate_hz = rate_hz
        self.yaw_deg = 0.0
        self.yaw_rate_rad_s = 0.0
        self.lines = 0
        self._next_line_s = 0.0

    def next_wakeup(self, now: float) -> float:
        return min(self._next_line_s, now + _TICK_S)

    def on_bytes(self, buffer: bytes, now: float) -> bytes:
        self.stats.count("command")  # '#o…' output-mode commands: accepted silently
        return b""

    def physics(self, now: float, dt: float) -> None:
        self.yaw_deg = (self.yaw_deg - math.degrees(self.yaw_rate_rad_s) * dt + 180) % 360 - 180
        if now < self._next_line_s:
            return
        self._next_line_s = max(self._next_line_s + 1.0 / self.rate_hz, now - 0.05)
        noise = self.rng.gauss
        sample = razor.RazorSample(
            self.yaw_deg, noise(0, 0.05), noise(0, 0.05),
            (noise(0, 1.0), noise(0, 1.0), -razor.ACCEL_LSB_PER_G + noise(0, 1.0)),
            (noise(0, 0.002), noise(0, 0.002), -self.yaw_rate_rad_s + noise(0, 0.002)))
        line = razor.format_line(sample).encode()
        fault = self._fault_for(None, now)
        if fault is Fault.NO_REPLY:
            return
        if fault is Fault.TRUNCATED:
            line = line[:len(line) // 2] + b"\r\n"
        elif fault is Fault.BAD_CHECKSUM:
            line = line.replace(b".", b"#", 1)
        elif fault is Fault.GARBAGE:
            line = _GARBAGE + b"\r\n"
        elif fault is Fault.LATE_REPLY:
            self._next_line_s = now + _LATE_S
        self.lines += 1
        self.write_now(line)


# --------------------------------------------------------------------------- joystick


def js_event(time_ms: int, value: int, type_: int, number: int) -> bytes:
    """One ``struct js_event``: u32 time, s16 value, u8 type, u8 number (little-endian)."""
    return (time_ms.to_bytes(4, "little") + value.to_bytes(2, "little", signed=True)
            + bytes([type_, number]))


class JoystickEmulator(PtyDevice):
    """A PS3 pad at rest (6 axes, 17 buttons) on a pty standing in for /dev/input/js0."""

    name = "joystick"
    AXES, BUTTONS = 6, 17

    def __init__(self, link: str | Path) -> None:
        super().__init__(link, 115200)
        self.t0 = time.monotonic()

    def _plug(self) -> None:
        super()._plug()
        init = 0x80
        events = [js_event(0, 0, 0x02 | init, n) for n in range(self.AXES)]
        events += [js_event(0, 0, 0x01 | init, n) for n in range(self.BUTTONS)]
        self.write_now(b"".join(events))

    def _ms(self) -> int:
        return int((time.monotonic() - self.t0) * 1000) & 0xFFFFFFFF

    def button(self, number: int, pressed: bool) -> None:
        """Press or release a button."""
        self.write_now(js_event(self._ms(), int(pressed), 0x01, number))

    def axis(self, number: int, value: int) -> None:
        """Move an axis (−32767..32767)."""
        self.write_now(js_event(self._ms(), value, 0x02, number))

    def on_bytes(self, buffer: bytes, now: float) -> bytes:
        return b""
