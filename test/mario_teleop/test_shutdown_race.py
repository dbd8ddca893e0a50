"""A node's main exits cleanly when rclpy's signal handler shuts the context down while the
executor builds its wait set (rclpy raises RCLError there; seen once in a CI run of the
fusion node, which then exited 1 on a plain SIGINT)."""

from __future__ import annotations

import pytest
import rclpy
from rclpy._rclpy_pybind11 import RCLError

from mario_teleop import teleop_node


def _spin_after_shutdown(node) -> None:
    rclpy.shutdown()  # what the SIGINT handler does, mid-spin
    raise RCLError("failed to initialize wait set: the given context is not valid")


def _spin_with_live_context(node) -> None:
    raise RCLError("some other rcl failure")


def test_the_race_with_the_signal_handler_is_a_clean_exit(monkeypatch, ros_domain) -> None:
    monkeypatch.setattr(teleop_node.rclpy, "spin", _spin_after_shutdown)
    assert teleop_node.main([]) == 0


def test_an_rcl_error_on_a_live_context_is_not_swallowed(monkeypatch, ros_domain) -> None:
    monkeypatch.setattr(teleop_node.rclpy, "spin", _spin_with_live_context)
    with pytest.raises(RCLError, match="some other"):
        teleop_node.main([])
