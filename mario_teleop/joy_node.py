"""ROS 2 node ``joy_node``: a Linux joystick device (/dev/input/jsN) → /joy (sensor_msgs/Joy).

joy_linux's parameters and behaviour: ``dev`` (/dev/input/js0), ``deadzone`` (0.05),
``autorepeat_rate`` (20 Hz, 0 = off), ``coalesce_interval`` (0.001 s). The device is
read non-blocking on a steady-clock poll timer (``poll_rate_hz``, 200), so a
joystick keeps working before /clock starts; the Joy stamps use the node clock.

A missing device gives one clear log line and is retried every second. A device that
goes away (a read error such as ENODEV; the device file removed or replaced; or, for a
FIFO or pty standing in for one, end-of-file after data) is closed, logged, and reopened
when it returns; its last state is dropped,
so nothing stale is published in between and the base controller's /cmd_vel timeout
stops the robot.
Run: ``python -m mario_teleop.joy_node --ros-args -p dev:=/dev/input/js0``.
"""

from __future__ import annotations

import errno
import os
import sys

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import Joy

from mario_teleop.errors import JoyParamError, TeleopError
from mario_teleop.joystick import (
    JoyParams,
    JoyState,
    Urgency,
    apply_event,
    publish_due,
    split_js_events,
)
from mario_teleop.ros_conversions import declare_typed, joy_state_to_msg

NODE_NAME = "joy_node"
_RETRY_S = 1.0
_IDENTITY_CHECK_S = 1.0
_READ_SIZE = 8 * 64


class JoyNode(Node):
    """Reads js_event bytes and publishes Joy; raises JoyParamError on bad parameters."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.dev = declare_typed(self, "dev", "/dev/input/js0")
        self.params = JoyParams(
            deadzone=declare_typed(self, "deadzone", 0.05),
            autorepeat_rate_hz=declare_typed(self, "autorepeat_rate", 20.0),
            coalesce_interval_s=declare_typed(self, "coalesce_interval", 0.001))
        poll_rate_hz = declare_typed(self, "poll_rate_hz", 200.0)
        if not 1.0 <= poll_rate_hz <= 2000.0:
            msg = f"poll_rate_hz must be in [1, 2000], got {poll_rate_hz}"
            raise JoyParamError(msg)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._pub = self.create_publisher(Joy, "joy", 10)
        self._fd: int | None = None
        self._identity: tuple[int, int] | None = None
        self._next_open_s = 0.0
        self._next_identity_check_s = 0.0
        self._reported_missing = False
        self._got_data = False
        self._reset()
        self._timer = self.create_timer(1.0 / poll_rate_hz, self._poll, clock=self._steady)

    def _t(self) -> float:
        return self._steady.now().nanoseconds * 1e-9

    def _reset(self) -> None:
        self._state = JoyState()
        self._buffer = b""
        self._pending_since: float | None = None
        self._last_publish: float | None = None

    # --- device -----------------------------------------------------------------------

    def _open(self, now: float) -> None:
        self._next_open_s = now + _RETRY_S
        try:
            fd = os.open(self.dev, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
        except OSError as err:
            if not self._reported_missing:
                self.get_logger().error(
                    f"Couldn't open joystick {self.dev}: {err.strerror}. Will retry every second.")
                self._reported_missing = True
            return
        st = os.fstat(fd)
        self._fd, self._identity = fd, (st.st_dev, st.st_ino)
        self._got_data = False
        self._reported_missing = False
        self._reset()
        self.get_logger().info(f"Opened joystick: {self.dev}. deadzone: {self.params.deadzone}.")

    def _lose(self, reason: str, now: float) -> None:
        if self._fd is not None:
            os.close(self._fd)
        self._fd = self._identity = None
        self._reset()
        self._next_open_s = now  # try again at once, then every second
        self.get_logger().error(
            f"Connection to joystick device {self.dev} lost ({reason}). Will reopen.")

    def _still_there(self) -> bool:
        try:
            st = os.stat(self.dev)
        except OSError:
            return False
        return (st.st_dev, st.st_ino) == self._identity

    def close(self) -> None:
        """Close the device."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    # --- poll -------------------------------------------------------------------------

    def _poll(self) -> None:
        now = self._t()
        if self._fd is None:
            if now >= self._next_open_s:
                self._open(now)
            if self._fd is None:
                return
        urgency = Urgency.NONE
        while True:
            try:
                chunk = os.read(self._fd, _READ_SIZE)
            except BlockingIOError:
                break
            except OSError as err:
                self._lose(f"{errno.errorcode.get(err.errno, err.errno)}: {err.strerror}", now)
                return
            if not chunk:
                # EOF: a real joystick never ends; a stand-in (FIFO, pty) does when its writer
                # goes away. Before any data it is a FIFO whose writer has not come yet.
                if self._got_data:
                    self._lose("end of file: the writer went away", now)
                    return
                if not self._still_there():
                    self._lose("device file gone", now)
                    return
                break
            self._got_data = True
            events, self._buffer = split_js_events(self._buffer + chunk)
            for event in events:
                self._state, u = apply_event(self._state, event, self.params.deadzone)
                if u is Urgency.NONE:
                    self.get_logger().warning(
                        f"Unknown js_event type 0x{event.type:02x} (number {event.number}, "
                        f"value {event.value}); ignored", throttle_duration_sec=5.0)
                if u is Urgency.SOON and self._pending_since is None:
                    self._pending_since = now
                urgency = max(urgency, u)
        if now >= self._next_identity_check_s:
            self._next_identity_check_s = now + _IDENTITY_CHECK_S
            if not self._still_there():
                self._lose("device file gone", now)
                return
        if publish_due(now, urgency, self._pending_since, self._last_publish, self.params):
            msg = joy_state_to_msg(self._state, self.get_clock().now().to_msg(), frame_id="joy")
            self._pub.publish(msg)
            self._pending_since = None
            self._last_publish = now


def main(args: list[str] | None = None) -> int:
    """Entry point: ``python -m mario_teleop.joy_node --ros-args -p dev:=...``."""
    rclpy.init(args=args)
    node = None
    try:
        node = JoyNode()
        rclpy.spin(node)
    except TeleopError as err:
        print(f"{NODE_NAME}: cannot start: {err}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:  # the signal handler shut the context down mid-wait (rclpy's race)
        if node is None or node.context.ok():
            raise
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
