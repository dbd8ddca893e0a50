"""Functional core, imperative shell: only the node and ros_conversions touch ROS."""

from __future__ import annotations

import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "mario_fusion"
_ROS = re.compile(r"^\s*(import|from)\s+(rclpy|\w+_msgs|builtin_interfaces|mujoco|serial)\b",
                  re.MULTILINE)


def test_pure_modules_import_no_ros() -> None:
    shells = {"fusion_node.py", "navsat_node.py", "ros_conversions.py"}
    offenders = {p.name: _ROS.findall(p.read_text()) for p in PACKAGE.glob("*.py")
                 if p.name not in shells and _ROS.search(p.read_text())}
    assert offenders == {}
    assert "import rclpy" in (PACKAGE / "fusion_node.py").read_text()
