"""HerkuleX DRS-0101 smart-servo protocol (Dongbu Robot manual): pure bytes in, bytes out.

Packet: ``FF FF size pID cmd cs1 cs2 data…`` with ``size`` the whole packet length,
``cs1 = (size ^ pID ^ cmd ^ data…) & 0xFE`` and ``cs2 = ~cs1 & 0xFE`` (DESIGN.md §9). A
reply carries the request's command with bit 0x40 set; READ and STAT replies end with the
status error and status detail bytes. Positions are 0..1023 ticks of 0.325° about the
centre tick 512 (DRS-0101, ~320° range); joint angles map to ticks through a per-servo
:class:`ServoCalibration` (offset and direction, from the driver's YAML).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum, IntFlag
from typing import NamedTuple

from mario_hw.errors import ChecksumError, FrameError, HwConfigError

HEADER = b"\xff\xff"
MIN_PACKET = 7
MAX_PACKET = 223  # the manual's limit on one packet
BROADCAST_ID = 0xFE
ACK_BIT = 0x40
TICK_RAD = math.radians(0.325)       # DRS-0101 position resolution
CENTER_TICKS = 512
MIN_TICKS, MAX_TICKS = 21, 1002      # the DRS-0101's default EEP position limits (±159.6°)
PLAYTIME_S = 0.0112                  # one playtime (and differential-position) unit
MAX_RATE_RAD_S = math.radians(60.0) / 0.166  # no-load speed at 7.4 V


class Cmd(IntEnum):
    """Request commands (a reply has ``cmd | ACK_BIT``)."""

    EEP_WRITE = 0x01
    EEP_READ = 0x02
    RAM_WRITE = 0x03
    RAM_READ = 0x04
    I_JOG = 0x05
    S_JOG = 0x06
    STAT = 0x07
    ROLLBACK = 0x08
    REBOOT = 0x09


class Ram(IntEnum):
    """Volatile register addresses of the DRS-0101 (those the driver uses)."""

    ID = 0
    ACK_POLICY = 1
    MIN_POSITION = 20
    MAX_POSITION = 22
    STATUS_ERROR = 48
    STATUS_DETAIL = 49
    TORQUE_CONTROL = 52
    LED_CONTROL = 53
    VOLTAGE = 54
    TEMPERATURE = 55
    CALIBRATED_POSITION = 58
    ABSOLUTE_POSITION = 60
    DIFFERENTIAL_POSITION = 62
    PWM = 64
    ABSOLUTE_GOAL_POSITION = 68


class Eep(IntEnum):
    """Non-volatile register addresses (copied into RAM at boot)."""

    MODEL_NO1 = 0
    BAUD_RATE = 4
    ID = 6
    ACK_POLICY = 7
    MIN_POSITION = 26
    MAX_POSITION = 28


class Torque(IntEnum):
    """Values of RAM TORQUE_CONTROL."""

    FREE = 0x00
    BRAKE = 0x40
    ON = 0x60


class StatusError(IntFlag):
    """Status error byte."""

    EXCEED_INPUT_VOLTAGE_LIMIT = 0x01
    EXCEED_ALLOWED_POT_LIMIT = 0x02
    EXCEED_TEMPERATURE_LIMIT = 0x04
    INVALID_PACKET = 0x08
    OVERLOAD_DETECTED = 0x10
    DRIVER_FAULT_DETECTED = 0x20
    EEP_REG_DISTORTED = 0x40


class StatusDetail(IntFlag):
    """Status detail byte."""

    MOVING = 0x01
    INPOSITION = 0x02
    CHECKSUM_ERROR = 0x04
    UNKNOWN_COMMAND = 0x08
    EXCEED_REG_RANGE = 0x10
    GARBAGE_DETECTED = 0x20
    MOTOR_ON = 0x40


class JogSet(IntFlag):
    """The SET byte of a JOG entry."""

    STOP = 0x01
    SPEED_MODE = 0x02   # 0: position control
    GREEN = 0x04
    BLUE = 0x08
    RED = 0x10
    NO_ACTION = 0x20


#: errors that stop the servo's torque until they are cleared (the manual's alarm policy)
FAULTS = (StatusError.EXCEED_INPUT_VOLTAGE_LIMIT | StatusError.EXCEED_ALLOWED_POT_LIMIT
          | StatusError.EXCEED_TEMPERATURE_LIMIT | StatusError.OVERLOAD_DETECTED
          | StatusError.DRIVER_FAULT_DETECTED | StatusError.EEP_REG_DISTORTED)


class Status(NamedTuple):
    """Status error and detail bytes of a reply."""

    error: StatusError
    detail: StatusDetail

    @classmethod
    def from_bytes(cls, error: int, detail: int) -> Status:
        """Keep only the defined bits (bit 7 is reserved in both bytes)."""
        return cls(StatusError(error & 0x7F), StatusDetail(detail & 0x7F))

    def flags(self) -> list[str]:
        """Names of the set flags, lower case (``exceed_input_voltage_limit``, ``motor_on``)."""
        return [f.name.lower() for f in (*StatusError, *StatusDetail)
                if f.name and ((isinstance(f, StatusError) and f in self.error)
                               or (isinstance(f, StatusDetail) and f in self.detail))]

    @property
    def faulted(self) -> bool:
        """An alarm that cuts the torque is set."""
        return bool(self.error & FAULTS)


@dataclass(frozen=True)
class Packet:
    """One HerkuleX packet: servo id, command (with ACK_BIT on replies) and data bytes."""

    pid: int
    cmd: int
    data: bytes = b""

    def __post_init__(self) -> None:
        if not 0 <= self.pid <= 0xFE:
            msg = f"HerkuleX id must be 0..254, got {self.pid}"
            raise HwConfigError(msg)
        if not 0 <= self.cmd <= 0xFF:
            msg = f"HerkuleX command must be one byte, got {self.cmd}"
            raise HwConfigError(msg)
        if MIN_PACKET + len(self.data) > MAX_PACKET:
            msg = f"HerkuleX packet of {MIN_PACKET + len(self.data)} bytes > {MAX_PACKET}"
            raise HwConfigError(msg)


def checksums(size: int, pid: int, cmd: int, data: bytes) -> tuple[int, int]:
    """(cs1, cs2): cs1 = XOR of size, pID, cmd and data, masked 0xFE; cs2 = ~cs1 & 0xFE."""
    x = size ^ pid ^ cmd
    for b in data:
        x ^= b
    cs1 = x & 0xFE
    return cs1, (~cs1) & 0xFE


def encode(packet: Packet) -> bytes:
    """The bytes of ``packet`` on the wire."""
    size = MIN_PACKET + len(packet.data)
    cs1, cs2 = checksums(size, packet.pid, packet.cmd, packet.data)
    return HEADER + bytes([size, packet.pid, packet.cmd, cs1, cs2]) + packet.data


def decode(frame: bytes) -> Packet:
    """One whole packet from ``frame``; raises FrameError or ChecksumError saying why."""
    if len(frame) < MIN_PACKET or frame[:2] != HEADER:
        msg = f"not a HerkuleX packet: {frame.hex()}"
        raise FrameError(msg)
    size = frame[2]
    if size != len(frame):
        msg = f"HerkuleX size byte {size} but {len(frame)} bytes: {frame.hex()}"
        raise FrameError(msg)
    pid, cmd, cs1, cs2 = frame[3], frame[4], frame[5], frame[6]
    data = bytes(frame[7:])
    want = checksums(size, pid, cmd, data)
    if (cs1, cs2) != want:
        msg = (f"HerkuleX checksum {cs1:02x} {cs2:02x}, expected {want[0]:02x} {want[1]:02x}: "
               f"{frame.hex()}")
        raise ChecksumError(msg)
    return Packet(pid, cmd, data)


class Split(NamedTuple):
    """What :func:`split` found in a byte stream."""

    packets: list[Packet]
    rest: bytes          # an incomplete packet's start, to prepend to the next bytes
    errors: list[str]    # garbage skipped, bad checksums


def split(buffer: bytes) -> Split:
    """Cut a byte stream into packets, resynchronising on the header after garbage."""
    packets: list[Packet] = []
    errors: list[str] = []
    i = 0
    while True:
        start = buffer.find(HEADER, i)
        if start < 0:
            tail = buffer[i:]
            keep = b"\xff" if tail.endswith(b"\xff") else b""
            if len(tail) > len(keep):
                errors.append(f"garbage {tail[:len(tail) - len(keep)].hex()}")
            return Split(packets, keep, errors)
        if start > i:
            errors.append(f"garbage {buffer[i:start].hex()}")
        if len(buffer) - start < 3:
            return Split(packets, buffer[start:], errors)
        size = buffer[2 + start]
        if size == 0xFF:  # a third FF: the header starts one byte later
            i = start + 1
            continue
        if not MIN_PACKET <= size <= MAX_PACKET:
            errors.append(f"bad size byte {size} at {buffer[start:start + 3].hex()}")
            i = start + 2
            continue
        if len(buffer) - start < size:
            return Split(packets, buffer[start:], errors)
        frame = buffer[start:start + size]
        try:
            packets.append(decode(frame))
            i = start + size
        except (FrameError, ChecksumError) as err:
            errors.append(str(err))
            i = start + 2


# --------------------------------------------------------------------------- requests


def ram_read(pid: int, address: int, length: int) -> Packet:
    """RAM_READ ``length`` bytes from ``address``."""
    return Packet(pid, Cmd.RAM_READ, bytes([address, length]))


def eep_read(pid: int, address: int, length: int) -> Packet:
    """EEP_READ ``length`` bytes from ``address``."""
    return Packet(pid, Cmd.EEP_READ, bytes([address, length]))


def ram_write(pid: int, address: int, values: bytes) -> Packet:
    """RAM_WRITE ``values`` from ``address``."""
    return Packet(pid, Cmd.RAM_WRITE, bytes([address, len(values)]) + bytes(values))


def eep_write(pid: int, address: int, values: bytes) -> Packet:
    """EEP_WRITE ``values`` from ``address`` (survives a reboot)."""
    return Packet(pid, Cmd.EEP_WRITE, bytes([address, len(values)]) + bytes(values))


def stat(pid: int) -> Packet:
    """STAT: ask for the status error and detail bytes."""
    return Packet(pid, Cmd.STAT)


def reboot(pid: int) -> Packet:
    """REBOOT the servo (no reply)."""
    return Packet(pid, Cmd.REBOOT)


def rollback(pid: int, keep_id: bool = True, keep_baud: bool = True) -> Packet:
    """ROLLBACK to factory EEP values, optionally keeping the id and baud rate."""
    return Packet(pid, Cmd.ROLLBACK, bytes([int(keep_id), int(keep_baud)]))


def torque(pid: int, mode: Torque) -> Packet:
    """Torque on, brake or free (RAM TORQUE_CONTROL)."""
    return ram_write(pid, Ram.TORQUE_CONTROL, bytes([int(mode)]))


def clear_errors(pid: int) -> Packet:
    """Clear the status error and detail registers (the manual's way out of an alarm)."""
    return ram_write(pid, Ram.STATUS_ERROR, b"\x00\x00")


class Jog(NamedTuple):
    """One servo's entry of an I_JOG or S_JOG packet."""

    pid: int
    value: int                     # goal ticks (position mode) or signed speed (speed mode)
    set_byte: int = int(JogSet.GREEN)
    playtime: int = 0              # I_JOG only, units of PLAYTIME_S


def _jog_value(jog: Jog) -> bytes:
    if jog.set_byte & JogSet.SPEED_MODE:
        if not -1023 <= jog.value <= 1023:
            msg = f"servo {jog.pid}: jog speed {jog.value} outside ±1023"
            raise HwConfigError(msg)
        raw = abs(jog.value) | (0x4000 if jog.value < 0 else 0)
    else:
        if not 0 <= jog.value <= 1023:
            msg = f"servo {jog.pid}: jog position {jog.value} outside 0..1023 ticks"
            raise HwConfigError(msg)
        raw = jog.value
    return raw.to_bytes(2, "little")


def _playtime(value: int) -> int:
    if not 0 <= value <= 255:
        msg = f"playtime {value} outside 0..255 (units of {PLAYTIME_S * 1e3:.1f} ms)"
        raise HwConfigError(msg)
    return value


def i_jog(jogs: list[Jog] | tuple[Jog, ...]) -> Packet:
    """I_JOG: each servo its own goal and playtime, one packet to the broadcast id."""
    data = b"".join(_jog_value(j) + bytes([j.set_byte, j.pid, _playtime(j.playtime)])
                    for j in jogs)
    return Packet(BROADCAST_ID if len(jogs) != 1 else jogs[0].pid, Cmd.I_JOG, data)


def s_jog(playtime: int, jogs: list[Jog] | tuple[Jog, ...]) -> Packet:
    """S_JOG: goals for several servos that all arrive after one playtime (synchronised)."""
    data = bytes([_playtime(playtime)]) + b"".join(
        _jog_value(j) + bytes([j.set_byte, j.pid]) for j in jogs)
    return Packet(BROADCAST_ID if len(jogs) != 1 else jogs[0].pid, Cmd.S_JOG, data)


def parse_jogs(packet: Packet) -> tuple[int | None, list[Jog]]:
    """(S_JOG playtime or None, entries) of an I_JOG / S_JOG packet (the emulator's side)."""
    if packet.cmd == Cmd.S_JOG:
        body, playtime, step = packet.data[1:], packet.data[0] if packet.data else 0, 4
    elif packet.cmd == Cmd.I_JOG:
        body, playtime, step = packet.data, None, 5
    else:
        msg = f"not a JOG packet: command {packet.cmd:#04x}"
        raise FrameError(msg)
    if len(body) % step or (packet.cmd == Cmd.S_JOG and not packet.data):
        msg = f"JOG data of {len(packet.data)} bytes is not whole entries"
        raise FrameError(msg)
    jogs = []
    for k in range(0, len(body), step):
        raw = int.from_bytes(body[k:k + 2], "little")
        set_byte, pid = body[k + 2], body[k + 3]
        if set_byte & JogSet.SPEED_MODE:
            value = -(raw & 0x3FF) if raw & 0x4000 else raw & 0x3FF
        else:
            value = raw & 0x3FF
        jogs.append(Jog(pid, value, set_byte, body[k + 4] if step == 5 else 0))
    return playtime, jogs


# --------------------------------------------------------------------------- replies


class ReadReply(NamedTuple):
    """A RAM_READ / EEP_READ ACK."""

    pid: int
    address: int
    data: bytes
    status: Status


def parse_read_ack(packet: Packet, pid: int, address: int, length: int,
                   eep: bool = False) -> ReadReply:
    """Check that ``packet`` answers a read of ``length`` bytes at ``address`` from ``pid``."""
    cmd = (Cmd.EEP_READ if eep else Cmd.RAM_READ) | ACK_BIT
    if packet.cmd != cmd or packet.pid != pid:
        msg = (f"expected {Cmd(cmd & ~ACK_BIT).name} ACK from servo {pid}, got command "
               f"{packet.cmd:#04x} from servo {packet.pid}")
        raise FrameError(msg)
    d = packet.data
    if len(d) != 4 + length or d[0] != address or d[1] != length:
        msg = f"servo {pid}: read ACK {d.hex()} does not answer address {address} length {length}"
        raise FrameError(msg)
    return ReadReply(pid, address, bytes(d[2:2 + length]), Status.from_bytes(d[-2], d[-1]))


def parse_stat_ack(packet: Packet, pid: int) -> Status:
    """The status of a STAT ACK from ``pid``."""
    if packet.cmd != Cmd.STAT | ACK_BIT or packet.pid != pid or len(packet.data) != 2:
        msg = f"expected STAT ACK from servo {pid}, got {encode(packet).hex()}"
        raise FrameError(msg)
    return Status.from_bytes(packet.data[0], packet.data[1])


def read_ack(pid: int, address: int, data: bytes, status: Status, eep: bool = False) -> Packet:
    """The ACK a servo sends for a read (the emulator's side)."""
    cmd = (Cmd.EEP_READ if eep else Cmd.RAM_READ) | ACK_BIT
    return Packet(pid, cmd, bytes([address, len(data)]) + bytes(data)
                  + bytes([int(status.error), int(status.detail)]))


def stat_ack(pid: int, status: Status) -> Packet:
    """The ACK a servo sends for STAT (the emulator's side)."""
    return Packet(pid, Cmd.STAT | ACK_BIT, bytes([int(status.error), int(status.detail)]))


# --------------------------------------------------------------------------- calibration


@dataclass(frozen=True)
class ServoCalibration:
    """Joint angle ↔ ticks for one steering servo.

    ``joint_rad = direction · (ticks − 512) · 0.325° + offset_rad``; goals are clipped to
    ``[min_ticks, max_ticks]`` (the servo's EEP position limits).
    """

    servo_id: int
    offset_rad: float = 0.0
    direction: int = 1
    min_ticks: int = MIN_TICKS
    max_ticks: int = MAX_TICKS

    def __post_init__(self) -> None:
        if not 0 <= self.servo_id <= 0xFD:
            msg = f"servo id must be 0..253, got {self.servo_id}"
            raise HwConfigError(msg)
        if self.direction not in (1, -1):
            msg = f"servo {self.servo_id}: direction must be 1 or -1, got {self.direction}"
            raise HwConfigError(msg)
        if not math.isfinite(self.offset_rad) or abs(self.offset_rad) > math.pi:
            msg = f"servo {self.servo_id}: offset_rad must be within ±π, got {self.offset_rad}"
            raise HwConfigError(msg)
        if not 0 <= self.min_ticks < self.max_ticks <= 1023:
            msg = (f"servo {self.servo_id}: need 0 <= min_ticks < max_ticks <= 1023, got "
                   f"{self.min_ticks}, {self.max_ticks}")
            raise HwConfigError(msg)

    def ticks_to_rad(self, ticks: float) -> float:
        """Joint angle of a position reading, rad."""
        return self.direction * (ticks - CENTER_TICKS) * TICK_RAD + self.offset_rad

    def rate_to_rad_s(self, ticks_per_unit: float) -> float:
        """Joint rate from DIFFERENTIAL_POSITION (ticks per 11.2 ms), rad/s."""
        return self.direction * ticks_per_unit * TICK_RAD / PLAYTIME_S

    def rad_to_ticks(self, joint_rad: float) -> tuple[int, bool]:
        """(goal ticks, clipped): the nearest tick inside the limits; NaN is refused."""
        if not math.isfinite(joint_rad):
            msg = f"servo {self.servo_id}: non-finite steering goal {joint_rad}"
            raise HwConfigError(msg)
        raw = CENTER_TICKS + self.direction * (joint_rad - self.offset_rad) / TICK_RAD
        ticks = round(raw)
        clipped = min(max(ticks, self.min_ticks), self.max_ticks)
        return clipped, clipped != ticks

    def limits_rad(self) -> tuple[float, float]:
        """The joint range the tick limits allow, rad (lower, upper)."""
        a, b = self.ticks_to_rad(self.min_ticks), self.ticks_to_rad(self.max_ticks)
        return min(a, b), max(a, b)


def playtime_for(travel_rad: float, max_rate_rad_s: float = MAX_RATE_RAD_S,
                 min_units: int = 1) -> int:
    """Playtime units for a move of ``travel_rad`` at no more than ``max_rate_rad_s``."""
    units = math.ceil(abs(travel_rad) / max_rate_rad_s / PLAYTIME_S)
    return min(max(units, min_units), 255)
