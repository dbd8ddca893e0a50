"""Dynamixel Protocol 2.0 packets (ROBOTIS e-manual): pure encode/decode, CRC-16 and stuffing.

Packet: ``FF FF FD 00 id len_l len_h instruction params… crc_l crc_h`` with ``len`` =
params + 3 and the CRC-16 of ROBOTIS (poly 0x8005, init 0, not reflected) over everything
before it. In the payload, ``FF FF FD`` is sent as ``FF FF FD FD`` (byte stuffing). A status
packet's instruction is 0x55 and its first parameter the error byte. The driver's Dynamixel
backend talks through ``dynamixel-sdk``; this module is what the emulator and the golden
tests read and write.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

from mario_hw.errors import ChecksumError, FrameError, HwConfigError

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE


class Instruction(IntEnum):
    """Protocol 2.0 instructions."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    FACTORY_RESET = 0x06
    REBOOT = 0x08
    CLEAR = 0x10
    STATUS = 0x55
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83
    BULK_READ = 0x92
    BULK_WRITE = 0x93


class XReg(IntEnum):
    """X-series control table addresses the backend uses (XM/XL-430 family)."""

    MODEL_NUMBER = 0
    OPERATING_MODE = 11
    TORQUE_ENABLE = 64
    HARDWARE_ERROR_STATUS = 70
    GOAL_POSITION = 116
    PRESENT_VELOCITY = 128
    PRESENT_POSITION = 132


def _crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
        table.append(crc & 0xFFFF)
    return tuple(table)


_TABLE = _crc_table()


def crc16(data: bytes) -> int:
    """CRC-16 of Protocol 2.0 (poly 0x8005, init 0, no reflection)."""
    crc = 0
    for b in data:
        crc = ((crc << 8) ^ _TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(payload: bytes) -> bytes:
    """Insert 0xFD after every ``FF FF FD`` of the payload."""
    out = bytearray()
    for b in payload:
        out.append(b)
        if len(out) >= 3 and out[-3:] == b"\xff\xff\xfd":
            out.append(0xFD)
    return bytes(out)


def unstuff(payload: bytes) -> bytes:
    """Remove the 0xFD stuffed after each ``FF FF FD``."""
    out = bytearray()
    i = 0
    while i < len(payload):
        out.append(payload[i])
        if len(out) >= 3 and out[-3:] == b"\xff\xff\xfd" and payload[i + 1:i + 2] == b"\xfd":
            i += 1
        i += 1
    return bytes(out)


@dataclass(frozen=True)
class Packet:
    """An instruction or status packet (a status packet's params start with the error byte)."""

    dxl_id: int
    instruction: int
    params: bytes = b""

    def __post_init__(self) -> None:
        if not 0 <= self.dxl_id <= 0xFE:
            msg = f"Dynamixel id must be 0..254, got {self.dxl_id}"
            raise HwConfigError(msg)


def encode(packet: Packet) -> bytes:
    """The bytes of ``packet`` on the wire."""
    body = stuff(bytes([packet.instruction]) + packet.params)
    head = HEADER + bytes([packet.dxl_id]) + (len(body) + 2).to_bytes(2, "little")
    frame = head + body
    return frame + crc16(frame).to_bytes(2, "little")


def decode(frame: bytes) -> Packet:
    """One whole packet; FrameError or ChecksumError says what is wrong."""
    if len(frame) < 10 or frame[:4] != HEADER:
        msg = f"not a Dynamixel 2.0 packet: {frame.hex()}"
        raise FrameError(msg)
    length = int.from_bytes(frame[5:7], "little")
    if len(frame) != 7 + length:
        msg = f"Dynamixel length field {length} but {len(frame) - 7} bytes follow: {frame.hex()}"
        raise FrameError(msg)
    crc = int.from_bytes(frame[-2:], "little")
    want = crc16(frame[:-2])
    if crc != want:
        msg = f"Dynamixel CRC {crc:04x}, expected {want:04x}: {frame.hex()}"
        raise ChecksumError(msg)
    body = unstuff(frame[7:-2])
    return Packet(frame[4], body[0], bytes(body[1:]))


class Split(NamedTuple):
    """What :func:`split` found in a byte stream."""

    packets: list[Packet]
    rest: bytes
    errors: list[str]


def split(buffer: bytes) -> Split:
    """Cut a byte stream into packets, skipping garbage and bad CRCs."""
    packets: list[Packet] = []
    errors: list[str] = []
    i = 0
    while True:
        start = buffer.find(HEADER, i)
        if start < 0:
            keep = max((k for k in range(1, 4) if buffer.endswith(HEADER[:k])), default=0)
            if len(buffer) - i > keep:
                errors.append(f"garbage {buffer[i:len(buffer) - keep].hex()}")
            return Split(packets, buffer[len(buffer) - keep:] if keep else b"", errors)
        if start > i:
            errors.append(f"garbage {buffer[i:start].hex()}")
        if len(buffer) - start < 7:
            return Split(packets, buffer[start:], errors)
        length = int.from_bytes(buffer[start + 5:start + 7], "little")
        if len(buffer) - start < 7 + length:
            return Split(packets, buffer[start:], errors)
        try:
            packets.append(decode(buffer[start:start + 7 + length]))
            i = start + 7 + length
        except (FrameError, ChecksumError) as err:
            errors.append(str(err))
            i = start + 4


# --------------------------------------------------------------------------- builders


def _u(value: int, size: int) -> bytes:
    return int(value).to_bytes(size, "little", signed=value < 0)


def ping(dxl_id: int) -> Packet:
    """PING."""
    return Packet(dxl_id, Instruction.PING)


def read(dxl_id: int, address: int, length: int) -> Packet:
    """READ ``length`` bytes at ``address``."""
    return Packet(dxl_id, Instruction.READ, _u(address, 2) + _u(length, 2))


def write(dxl_id: int, address: int, data: bytes) -> Packet:
    """WRITE ``data`` at ``address``."""
    return Packet(dxl_id, Instruction.WRITE, _u(address, 2) + bytes(data))


def reboot(dxl_id: int) -> Packet:
    """REBOOT."""
    return Packet(dxl_id, Instruction.REBOOT)


def sync_read(address: int, length: int, ids: list[int] | tuple[int, ...]) -> Packet:
    """SYNC_READ the same registers of several servos."""
    return Packet(BROADCAST_ID, Instruction.SYNC_READ,
                  _u(address, 2) + _u(length, 2) + bytes(ids))


def sync_write(address: int, length: int, values: dict[int, bytes]) -> Packet:
    """SYNC_WRITE ``values[id]`` (each ``length`` bytes) at ``address`` of each servo."""
    body = b"".join(bytes([i]) + bytes(v) for i, v in values.items())
    if any(len(v) != length for v in values.values()):
        msg = f"sync_write: every value must be {length} bytes, got {values}"
        raise HwConfigError(msg)
    return Packet(BROADCAST_ID, Instruction.SYNC_WRITE, _u(address, 2) + _u(length, 2) + body)


def status(dxl_id: int, error: int = 0, params: bytes = b"") -> Packet:
    """A status packet (the emulator's side)."""
    return Packet(dxl_id, Instruction.STATUS, bytes([error]) + bytes(params))


#: X-series position resolution: 4096 ticks per turn, centre 2048
X_TICKS_PER_REV = 4096
X_CENTER_TICKS = 2048
X_VELOCITY_UNIT_RPM = 0.229


@dataclass(frozen=True)
class XCalibration:
    """Joint angle ↔ X-series ticks.

    ``joint_rad = direction · (ticks − 2048) · 2π/4096 + offset_rad``.
    """

    dxl_id: int
    offset_rad: float = 0.0
    direction: int = 1
    min_ticks: int = 0
    max_ticks: int = X_TICKS_PER_REV - 1

    def __post_init__(self) -> None:
        if self.direction not in (1, -1):
            msg = f"servo {self.dxl_id}: direction must be 1 or -1, got {self.direction}"
            raise HwConfigError(msg)

    def ticks_to_rad(self, ticks: float) -> float:
        """Joint angle of a Present Position, rad."""
        return self.direction * (ticks - X_CENTER_TICKS) * 2 * math.pi / X_TICKS_PER_REV \
            + self.offset_rad

    def velocity_to_rad_s(self, units: float) -> float:
        """Joint rate of a Present Velocity (0.229 rpm units), rad/s."""
        return self.direction * units * X_VELOCITY_UNIT_RPM * 2 * math.pi / 60.0

    def rad_to_ticks(self, joint_rad: float) -> tuple[int, bool]:
        """(goal ticks, clipped)."""
        if not math.isfinite(joint_rad):
            msg = f"servo {self.dxl_id}: non-finite steering goal {joint_rad}"
            raise HwConfigError(msg)
        ticks = round(X_CENTER_TICKS + self.direction * (joint_rad - self.offset_rad)
                      * X_TICKS_PER_REV / (2 * math.pi))
        clipped = min(max(ticks, self.min_ticks), self.max_ticks)
        return clipped, clipped != ticks
