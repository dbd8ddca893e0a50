"""Every node of the graph by name, as the module the launcher runs with ``python -m``.

Each module has ``main(args=None)`` that initialises rclpy, spins, and exits
cleanly on Ctrl-C (the ros2/examples convention). Nothing here imports rclpy.
"""

from __future__ import annotations

NODES: dict[str, str] = {
    "twin": "mario_sim.twin_node",          # MuJoCo digital twin (swaps with "hw")
    "hw": "mario_hw.hw_node",               # servos, motor controllers, IMU over serial
    "base": "mario_base.base_node",         # /cmd_vel -> /joint_commands, /wheel/odom
    "joy": "mario_teleop.joy_node",         # /dev/input/jsN -> /joy
    "teleop": "mario_teleop.teleop_node",   # /joy -> /cmd_vel
    "keyboard": "mario_teleop.keyboard_node",  # terminal keys -> /cmd_vel
    "route": "mario_teleop.route_node",     # route follower -> /cmd_vel
    "vo": "mario_vo.vo_node",               # stereo -> /vo/odom + /vo/quality
    "fusion": "mario_fusion.fusion_node",   # sources -> /odometry/filtered
    "navsat": "mario_fusion.navsat_node",   # /gps/fix + /imu + /odometry/filtered -> /odometry/gps
    "drift": "mario_drift.drift_node",      # /vo/odom + /vo/quality -> /vo/odom_corrected
}


class UnknownNodeError(KeyError):
    """A node name that is not in :data:`NODES`."""


def node_module(name: str) -> str:
    """The module that runs node ``name``."""
    try:
        return NODES[name]
    except KeyError:
        msg = f"unknown node {name!r}; known nodes: {', '.join(sorted(NODES))}"
        raise UnknownNodeError(msg) from None
