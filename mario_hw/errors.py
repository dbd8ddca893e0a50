"""mario_hw's exceptions: every one says which device, which bytes or which value was wrong."""

from __future__ import annotations


class HwError(Exception):
    """Base class of the hardware driver's errors."""


class HwConfigError(HwError, ValueError):
    """A parameter or calibration entry the driver refuses (the message names it)."""


class ProtocolError(HwError):
    """Bytes on the wire that do not form a valid packet of the protocol."""


class ChecksumError(ProtocolError):
    """A packet whose checksum or CRC does not match its content."""


class FrameError(ProtocolError):
    """A packet with a bad header, length or layout (truncated, garbage, wrong reply)."""


class DeviceTimeoutError(HwError):
    """A device that did not answer (in full) within its reply budget."""


class DeviceGoneError(HwError):
    """A serial device that is not there (unplugged, or never plugged in)."""


class LineError(ProtocolError):
    """A text line from the IMU that is not a valid output line of its firmware."""
