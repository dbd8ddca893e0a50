"""The twin and the base controller as real processes over DDS, driven from this test."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from mario_tools.ros_env import free_domain_id, graph_env, release_domain_id

pytestmark = pytest.mark.slow

_RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)


class Graph:
    """twin + base processes, and a sim-time test node that commands and listens."""

    def __init__(self, domain: int, tmp_path) -> None:
        env = graph_env(domain)
        self.procs = []
        # real_time_factor:=1 is an integer for a double, as YAML reads `1`: the twin
        # declares with dynamic typing and takes it as 1.0 (strictly typed, rclpy refused it)
        for module, params in (
                ("mario_sim.twin_node", ["-p", "world:=flat", "-p", "real_time_factor:=1",
                                         "-p", "lockstep:=true",
                                         "-p", "wait_for_commands_s:=20.0"]),
                ("mario_base.base_node", ["-p", "use_sim_time:=true"])):
            log = open(tmp_path / f"{module}.log", "w")  # noqa: SIM115
            self.procs.append(subprocess.Popen(
                [sys.executable, "-m", module, "--ros-args", *params], env=env,
                stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
        os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
        rclpy.init()
        self.node = rclpy.create_node("graph_test",
                                      parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.pub = self.node.create_publisher(Twist, "/cmd_vel", _RELIABLE)
        self.gt: list[Odometry] = []
        self.commands: list[JointState] = []
        self.node.create_subscription(Odometry, "/ground_truth/odom", self.gt.append, _RELIABLE)
        self.node.create_subscription(JointState, "/joint_commands", self.commands.append,
                                      _RELIABLE)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def sim_now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def spin_for_sim(self, seconds: float, twist: tuple[float, float, float] | None,
                     wall_limit_s: float = 60.0) -> None:
        """Spin until ``seconds`` of sim time pass, publishing ``twist`` at ~20 Hz sim."""
        start = self.sim_now()
        last_pub = -1.0
        wall_end = time.monotonic() + wall_limit_s
        while self.sim_now() - start < seconds and time.monotonic() < wall_end:
            now = self.sim_now()
            if twist is not None and now - last_pub >= 0.05:
                msg = Twist()
                msg.linear.x, msg.linear.y, msg.angular.z = twist
                self.pub.publish(msg)
                last_pub = now
            self.executor.spin_once(timeout_sec=0.01)

    def pose(self) -> tuple[float, float, float]:
        p = self.gt[-1].pose.pose
        yaw = 2 * math.atan2(p.orientation.z, p.orientation.w)
        return p.position.x, p.position.y, yaw

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.shutdown()
        for p in self.procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    domain = free_domain_id()
    g = Graph(domain, tmp_path_factory.mktemp("graph"))
    # wait for the twin's clock and ground truth
    deadline = time.monotonic() + 60
    while (not g.gt or g.sim_now() <= 0) and time.monotonic() < deadline:
        g.executor.spin_once(timeout_sec=0.1)
        msg = Twist()
        g.pub.publish(msg)
    assert g.gt, "no ground truth from the twin"
    yield g
    g.close()
    release_domain_id(domain)


def _moved(graph: Graph, twist, seconds: float = 3.0):
    graph.spin_for_sim(1.5, (0.0, 0.0, 0.0))  # settle, steer
    x0, y0, yaw0 = graph.pose()
    graph.spin_for_sim(seconds, twist)
    x1, y1, yaw1 = graph.pose()
    c, s = math.cos(yaw0), math.sin(yaw0)
    dx, dy = x1 - x0, y1 - y0
    body = (c * dx + s * dy, -s * dx + c * dy)
    dyaw = math.atan2(math.sin(yaw1 - yaw0), math.cos(yaw1 - yaw0))
    return body, dyaw


@pytest.mark.parametrize(("name", "twist", "check"), [
    ("forward", (0.3, 0.0, 0.0), lambda b, w: b[0] > 0.6 and abs(b[1]) < 0.1 and abs(w) < 0.1),
    ("crab", (0.0, 0.3, 0.0), lambda b, w: b[1] > 0.6 and abs(b[0]) < 0.1 and abs(w) < 0.1),
    ("spot turn", (0.0, 0.0, 0.5), lambda b, w: w > 0.9 and math.hypot(*b) < 0.1),
    ("coordinated", (0.3, 0.0, 0.3), lambda b, w: b[0] > 0.5 and b[1] > 0.05 and w > 0.5),
])
def test_cmd_vel_moves_the_twin_the_right_way(graph, name, twist, check):
    body, dyaw = _moved(graph, twist)
    assert check(body, dyaw), f"{name}: moved {body} m, turned {dyaw} rad"


def test_silence_on_cmd_vel_stops_the_wheels_within_half_a_second(graph):
    graph.spin_for_sim(2.0, (0.4, 0.0, 0.0))
    graph.commands.clear()
    t_silence = graph.sim_now()
    graph.spin_for_sim(1.0, None)
    late = [c for c in graph.commands
            if c.header.stamp.sec + c.header.stamp.nanosec * 1e-9 > t_silence + 0.55]
    assert late, "the base kept publishing joint commands"
    assert all(np.allclose(c.velocity[4:8], 0.0) for c in late)
    twist = graph.gt[-1].twist.twist
    assert abs(twist.linear.x) < 0.05


def test_nan_and_huge_commands_never_reach_joint_commands(graph):
    graph.commands.clear()
    graph.spin_for_sim(0.5, (float("nan"), 0.0, 0.0))
    graph.spin_for_sim(0.5, (1e6, 0.0, 0.0))
    graph.spin_for_sim(0.5, (0.0, float("inf"), 0.0))
    assert graph.commands
    for c in graph.commands:
        assert all(math.isfinite(v) for v in (*c.position, *c.velocity))
        assert max(abs(v) for v in c.velocity[4:8]) < 16.0  # motor limit 15.3 rad/s
