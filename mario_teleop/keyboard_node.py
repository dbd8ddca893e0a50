"""ROS 2 node ``teleop_keyboard``: terminal keys → /cmd_vel (teleop_twist_keyboard's layout).

A thin shell around :mod:`mario_teleop.keyboard`: the terminal is put in raw mode,
characters are read non-blocking, and while a key is held (its auto-repeat keeps
arriving) the twist is published at ``rate_hz``; on release one zero twist follows,
then silence. Ctrl-C leaves and restores the terminal. Parameters: ``speed_m_s``,
``turn_rad_s``, ``max_speed_m_s``, ``max_turn_rad_s``, ``key_timeout_s``, ``rate_hz``.
The timers use the steady clock (a person types in wall time, also under sim time).
Run in a terminal: ``python -m mario_teleop.keyboard_node``.
"""

from __future__ import annotations

import os
import select
import sys
import termios
import tty

import rclpy
from geometry_msgs.msg import Twist
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from mario_teleop.errors import TeleopError
from mario_teleop.keyboard import (
    QUIT_KEYS,
    KeyboardParams,
    initial_keyboard_state,
    on_key,
    tick,
)
from mario_teleop.ros_conversions import declare_typed, twist_to_msg
from mario_teleop.twist import ZERO_TWIST

NODE_NAME = "teleop_keyboard"
_RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
_KEY_POLL_S = 0.01

BANNER = """\
MARIO keyboard teleop: hold a key to move.
   u    i    o        U    I    O     (shift: crab, no turning)
   j    k    l        J    K    L
   m    ,    .        M    <    >
q/z: all speeds +/-10 %   w/x: linear only   e/c: angular only
k, space or any other key: stop        Ctrl-C: quit"""


class NotATerminalError(RuntimeError):
    """stdin is not a terminal, so there are no keys to read."""


class KeyboardNode(Node):
    """Reads keys from ``fd`` (a tty in raw mode) and publishes /cmd_vel."""

    def __init__(self, fd: int) -> None:
        super().__init__(NODE_NAME)
        defaults = KeyboardParams()
        values = {name: declare_typed(self, name, getattr(defaults, name))
                  for name in ("speed_m_s", "turn_rad_s", "max_speed_m_s", "max_turn_rad_s",
                               "key_timeout_s", "rate_hz")}
        self.params = KeyboardParams(**values)
        self.state = initial_keyboard_state(self.params)
        self.quit = False
        self._fd = fd
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._pub = self.create_publisher(Twist, "cmd_vel", _RELIABLE)
        self._keys = self.create_timer(_KEY_POLL_S, self._read_keys, clock=self._steady)
        self._tick = self.create_timer(1.0 / self.params.rate_hz, self._publish,
                                       clock=self._steady)

    def _now_s(self) -> float:
        return self._steady.now().nanoseconds * 1e-9

    def _read_keys(self) -> None:
        while select.select([self._fd], [], [], 0.0)[0]:
            data = os.read(self._fd, 64)
            if not data:  # the terminal went away
                self.quit = True
                return
            now = self._now_s()
            for key in data.decode(errors="ignore"):
                if key in QUIT_KEYS:
                    self.quit = True
                    return
                before = (self.state.speed_m_s, self.state.turn_rad_s)
                self.state = on_key(self.state, key, now, self.params)
                if (self.state.speed_m_s, self.state.turn_rad_s) != before:
                    self._say(f"speed {self.state.speed_m_s:.2f} m/s, "
                              f"turn {self.state.turn_rad_s:.2f} rad/s")

    def _publish(self) -> None:
        twist, self.state = tick(self.state, self._now_s(), self.params)
        if twist is not None:
            self._pub.publish(twist_to_msg(twist))

    def send_stop(self) -> None:
        """One last zero twist on leaving, so nothing keeps driving on our behalf."""
        self._pub.publish(twist_to_msg(ZERO_TWIST))

    @staticmethod
    def _say(text: str) -> None:
        sys.stderr.write(text.replace("\n", "\r\n") + "\r\n")
        sys.stderr.flush()


def main(args: list[str] | None = None) -> int:
    """Entry point: ``python -m mario_teleop.keyboard_node [--ros-args ...]`` in a terminal."""
    fd = sys.stdin.fileno()
    if not os.isatty(fd):
        print(f"{NODE_NAME}: cannot start: stdin is not a terminal (run it in a terminal, "
              f"not under a launcher)", file=sys.stderr)
        return 2
    saved = termios.tcgetattr(fd)
    rclpy.init(args=args)
    node = None
    try:
        node = KeyboardNode(fd)
        tty.setraw(fd)
        KeyboardNode._say(BANNER)
        while rclpy.ok() and not node.quit:
            rclpy.spin_once(node, timeout_sec=0.05)
        if node.quit:
            node.send_stop()
    except TeleopError as err:
        print(f"{NODE_NAME}: cannot start: {err}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:  # the signal handler shut the context down mid-wait (rclpy's race)
        if node is None or node.context.ok():
            raise
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
