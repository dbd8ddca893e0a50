"""RoboClaw-compatible packet serial (Basicmicro user manual): pure encode/decode.

A command is ``address cmd data… crc_hi crc_lo``, the CRC-16/XMODEM (poly 0x1021, init 0)
of everything before it; a write is acknowledged with one 0xFF byte. A read is sent as
``address cmd`` and answered ``data… crc_hi crc_lo``, the CRC covering address, cmd and the
reply data. Multi-byte values are big-endian. Two motors per controller; on one serial line
controllers answer to their own address (0x80..0x87).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

from mario_hw.errors import ChecksumError, FrameError, HwConfigError

ACK = 0xFF
MIN_ADDRESS, MAX_ADDRESS = 0x80, 0x87
MAX_COUNTS_S = 2**31 - 1


class Cmd(IntEnum):
    """The packet-serial commands the driver uses."""

    SET_SERIAL_TIMEOUT = 14   # [value] in 0.1 s, 0 = off; both motors stop when it lapses
    READ_SERIAL_TIMEOUT = 15
    READ_ENC_M1 = 16          # -> [count i32, status u8]
    READ_ENC_M2 = 17
    READ_SPEED_M1 = 18        # -> [counts/s i32, direction u8 (1 = backward)]
    READ_SPEED_M2 = 19
    RESET_ENCODERS = 20
    READ_MAIN_BATTERY = 24    # -> [0.1 V u16]
    SPEED_M1 = 35             # [counts/s i32]
    SPEED_M2 = 36
    MIXED_SPEED = 37          # [m1 counts/s i32, m2 counts/s i32]
    READ_ENCODERS = 78        # -> [m1 count i32, m2 count i32]


#: reply data lengths of the read commands
READ_LENGTH: dict[int, int] = {
    Cmd.READ_SERIAL_TIMEOUT: 1, Cmd.READ_ENC_M1: 5, Cmd.READ_ENC_M2: 5,
    Cmd.READ_SPEED_M1: 5, Cmd.READ_SPEED_M2: 5, Cmd.READ_MAIN_BATTERY: 2,
    Cmd.READ_ENCODERS: 8,
}
#: data lengths of the write commands
WRITE_LENGTH: dict[int, int] = {
    Cmd.SET_SERIAL_TIMEOUT: 1, Cmd.RESET_ENCODERS: 0, Cmd.SPEED_M1: 4, Cmd.SPEED_M2: 4,
    Cmd.MIXED_SPEED: 8,
}


def crc16_xmodem(data: bytes, crc: int = 0) -> int:
    """CRC-16/XMODEM: poly 0x1021, init 0, no reflection, no final XOR."""
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
        crc &= 0xFFFF
    return crc


def _address(address: int) -> int:
    if not MIN_ADDRESS <= address <= MAX_ADDRESS:
        msg = f"controller address must be 0x80..0x87, got {address:#x}"
        raise HwConfigError(msg)
    return address


def _i32(value: int, what: str) -> bytes:
    if not -MAX_COUNTS_S <= value <= MAX_COUNTS_S:
        msg = f"{what} {value} does not fit a signed 32-bit value"
        raise HwConfigError(msg)
    return int(value).to_bytes(4, "big", signed=True)


def write_command(address: int, cmd: int, data: bytes = b"") -> bytes:
    """A write command with its CRC."""
    head = bytes([_address(address), cmd]) + bytes(data)
    return head + crc16_xmodem(head).to_bytes(2, "big")


def read_command(address: int, cmd: int) -> bytes:
    """A read request (no CRC is sent with a read)."""
    return bytes([_address(address), cmd])


def speed(address: int, motor: int, counts_s: int) -> bytes:
    """Drive one motor at ``counts_s`` encoder counts per second (PID speed control)."""
    if motor not in (1, 2):
        msg = f"motor must be 1 or 2, got {motor}"
        raise HwConfigError(msg)
    cmd = Cmd.SPEED_M1 if motor == 1 else Cmd.SPEED_M2
    return write_command(address, cmd, _i32(counts_s, "speed"))


def mixed_speed(address: int, m1_counts_s: int, m2_counts_s: int) -> bytes:
    """Drive both motors of a controller in one packet."""
    return write_command(address, Cmd.MIXED_SPEED,
                         _i32(m1_counts_s, "m1 speed") + _i32(m2_counts_s, "m2 speed"))


def set_serial_timeout(address: int, timeout_s: float) -> bytes:
    """Controller-side watchdog: both motors stop if no valid packet arrives for ``timeout_s``."""
    units = round(timeout_s * 10)
    if not 0 <= units <= 255:
        msg = f"serial timeout must be 0..25.5 s, got {timeout_s}"
        raise HwConfigError(msg)
    return write_command(address, Cmd.SET_SERIAL_TIMEOUT, bytes([units]))


def reply(address: int, cmd: int, data: bytes) -> bytes:
    """A read reply with its CRC (the emulator's side)."""
    return bytes(data) + crc16_xmodem(bytes([address, cmd]) + bytes(data)).to_bytes(2, "big")


def parse_reply(address: int, cmd: int, raw: bytes) -> bytes:
    """The data of a read reply, after its length and CRC are checked."""
    n = READ_LENGTH[cmd]
    if len(raw) != n + 2:
        msg = f"controller {address:#x} cmd {cmd}: {len(raw)} bytes, expected {n + 2}: {raw.hex()}"
        raise FrameError(msg)
    data, crc = raw[:n], int.from_bytes(raw[n:], "big")
    want = crc16_xmodem(bytes([address, cmd]) + data)
    if crc != want:
        msg = (f"controller {address:#x} cmd {cmd}: CRC {crc:04x}, expected {want:04x}: "
               f"{raw.hex()}")
        raise ChecksumError(msg)
    return bytes(data)


def check_ack(address: int, raw: bytes) -> None:
    """A write's one-byte 0xFF acknowledgement."""
    if raw != bytes([ACK]):
        msg = f"controller {address:#x}: expected ACK ff, got {raw.hex() or 'nothing'}"
        raise FrameError(msg)


def i32(data: bytes) -> int:
    """A big-endian signed 32-bit value."""
    return int.from_bytes(data[:4], "big", signed=True)


class Encoders(NamedTuple):
    """Both encoder counts of one controller."""

    m1_counts: int
    m2_counts: int


def parse_encoders(data: bytes) -> Encoders:
    """READ_ENCODERS data."""
    return Encoders(i32(data[:4]), i32(data[4:8]))


def parse_speed(data: bytes) -> int:
    """READ_SPEED_Mx data → signed counts/s (its direction byte agrees with the sign)."""
    counts = i32(data[:4])
    if (data[4] == 1) != (counts < 0):
        msg = f"speed {counts} counts/s with direction byte {data[4]}"
        raise FrameError(msg)
    return counts


@dataclass(frozen=True)
class WheelEncoder:
    """Wheel rad ↔ encoder counts: ``counts_per_rev`` at the wheel (motor CPR × gearbox × 4)."""

    counts_per_rev: float
    direction: int = 1

    def __post_init__(self) -> None:
        if not (math.isfinite(self.counts_per_rev) and self.counts_per_rev > 0):
            msg = f"counts_per_rev must be > 0, got {self.counts_per_rev}"
            raise HwConfigError(msg)
        if self.direction not in (1, -1):
            msg = f"encoder direction must be 1 or -1, got {self.direction}"
            raise HwConfigError(msg)

    def counts_s(self, wheel_rad_s: float) -> int:
        """Speed command, counts/s, for a wheel rate (NaN refused)."""
        if not math.isfinite(wheel_rad_s):
            msg = f"non-finite wheel rate {wheel_rad_s}"
            raise HwConfigError(msg)
        return round(self.direction * wheel_rad_s * self.counts_per_rev / (2 * math.pi))

    def rad(self, counts: float) -> float:
        """Wheel angle of an encoder count, rad."""
        return self.direction * counts * 2 * math.pi / self.counts_per_rev
