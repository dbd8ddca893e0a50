"""A serial port with deadlines (pyserial): the only mario_hw module besides the buses and
the emulators that touches a device file.

Every read has a deadline, so a device that stops answering costs its reply budget and no
more; a port that goes away (unplugged) raises :class:`DeviceGoneError` and is reopened by
:meth:`SerialLink.ensure_open` no more often than ``reopen_period_s``.
"""

from __future__ import annotations

import contextlib
import select
import termios
import time
from collections.abc import Callable

import serial

from mario_hw.errors import DeviceGoneError, DeviceTimeoutError

_DEFAULT_REOPEN_S = 1.0
#: what pyserial raises when the device went away (termios.error is not an OSError)
_PORT_ERRORS = (serial.SerialException, OSError, termios.error)


class SerialLink:
    """One serial device path (``/dev/mario/servos`` on the robot, a pty in tests)."""

    def __init__(self, port: str, baud: int, reopen_period_s: float = _DEFAULT_REOPEN_S) -> None:
        self.port = port
        self.baud = baud
        self.reopen_period_s = reopen_period_s
        self._serial: serial.Serial | None = None
        self._next_open_s = 0.0
        self.opens = 0

    @property
    def is_open(self) -> bool:
        """Whether the device is open now."""
        return self._serial is not None

    def ensure_open(self) -> None:
        """Open the device if it is closed (at most once per ``reopen_period_s``)."""
        if self._serial is not None:
            return
        now = time.monotonic()
        if now < self._next_open_s:
            msg = f"{self.port}: not open (next try in {self._next_open_s - now:.1f} s)"
            raise DeviceGoneError(msg)
        self._next_open_s = now + self.reopen_period_s
        try:
            self._serial = serial.Serial(self.port, self.baud, timeout=0, write_timeout=0.5,
                                         exclusive=True)
        except (*_PORT_ERRORS, ValueError) as err:
            msg = f"{self.port}: cannot open at {self.baud} baud: {err}"
            raise DeviceGoneError(msg) from None
        self.opens += 1

    def close(self) -> None:
        """Close the device (safe to call when closed)."""
        if self._serial is not None:
            with contextlib.suppress(*_PORT_ERRORS):
                self._serial.flush()  # what was written (torque off) leaves before we close
            with contextlib.suppress(*_PORT_ERRORS):
                self._serial.close()
            self._serial = None

    def _gone(self, err: Exception) -> DeviceGoneError:
        self.close()
        return DeviceGoneError(f"{self.port}: device lost ({err})")

    def write(self, data: bytes) -> None:
        """Send ``data`` (after dropping any stale input: late replies, garbage)."""
        self.ensure_open()
        assert self._serial is not None
        try:
            self._serial.reset_input_buffer()
            self._serial.write(data)
        except _PORT_ERRORS as err:
            raise self._gone(err) from None

    def settle(self, wait_s: float) -> None:
        """Wait ``wait_s`` for stray bytes (a late reply) and drop them."""
        time.sleep(wait_s)
        if self._serial is not None:
            try:
                self._serial.reset_input_buffer()
            except _PORT_ERRORS as err:
                raise self._gone(err) from None

    def read_available(self) -> bytes:
        """Whatever has arrived (non-blocking)."""
        self.ensure_open()
        assert self._serial is not None
        try:
            waiting = self._serial.in_waiting
            return self._serial.read(waiting) if waiting else b""
        except _PORT_ERRORS as err:
            raise self._gone(err) from None

    def _wait_readable(self, remaining_s: float) -> bool:
        assert self._serial is not None
        ready, _, _ = select.select([self._serial.fileno()], [], [], max(remaining_s, 0.0))
        return bool(ready)

    def read_exact(self, n: int, timeout_s: float) -> bytes:
        """Exactly ``n`` bytes, or DeviceTimeoutError (with what did arrive) at the deadline."""
        return self.read_until(lambda got: len(got) >= n, timeout_s)[:n]

    def read_until(self, done: Callable[[bytes], bool], timeout_s: float) -> bytes:
        """Bytes until ``done(buffer)`` holds, or DeviceTimeoutError at the deadline."""
        self.ensure_open()
        assert self._serial is not None
        deadline = time.monotonic() + timeout_s
        got = b""
        try:
            while not done(got):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    msg = (f"{self.port}: no complete reply within {timeout_s * 1e3:.0f} ms"
                           + (f" (got {got.hex()})" if got else ""))
                    raise DeviceTimeoutError(msg)
                if self._wait_readable(remaining):
                    # readable with nothing to read = hung up: pyserial raises on it
                    got += self._serial.read(max(self._serial.in_waiting, 1))
        except _PORT_ERRORS as err:
            raise self._gone(err) from None
        return got
