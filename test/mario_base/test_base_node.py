"""The base_controller node over real DDS: a node process; this test is the rest of the graph."""

from __future__ import annotations

import contextlib
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PointStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from mario_base import ros_conversions as conv
from mario_tools.ros_env import free_domain_id, graph_env

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / "mario_base" / "config" / "base.yaml"
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
W = np.array([[0.188, -0.188], [0.188, 0.188], [-0.188, 0.188], [-0.188, -0.188]])
R_WHEEL = 0.0825
MAX_RATE = 146 * 2 * math.pi / 60


class Graph:
    """This test's side of the graph: publishes /cmd_vel and /joint_states, records the rest."""

    def __init__(self, context) -> None:
        self.node = rclpy.create_node("base_test_peer", context=context)
        self.cmd = self.node.create_publisher(Twist, "/cmd_vel", RELIABLE)
        self.joints = self.node.create_publisher(JointState, "/joint_states",
                                                 qos_profile_sensor_data)
        self.lock = threading.Lock()
        self.commands: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.command_stamps: list[float] = []
        self.clock = self.node.create_publisher(Clock, "/clock", RELIABLE)
        self.odom: list[Odometry] = []
        self.icr: list[np.ndarray] = []
        self.icr_c: list[np.ndarray] = []
        self.node.create_subscription(JointState, "/joint_commands", self._on_cmd, RELIABLE)
        self.node.create_subscription(Odometry, "/wheel/odom", self._on_odom, RELIABLE)
        self.node.create_subscription(PointStamped, "/base/icr", self._on_icr, RELIABLE)
        self.node.create_subscription(PointStamped, "/base/icr_corrected", self._on_icr_c,
                                      RELIABLE)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        with contextlib.suppress(Exception):  # the context is shut down at teardown
            self.executor.spin()

    def _on_cmd(self, msg: JointState) -> None:
        # raw arrays: NaN must be visible here if it ever got through
        steer = np.array(msg.position[:4])
        rate = np.array(msg.velocity[4:8])
        with self.lock:
            self.commands.append((time.monotonic(), steer, rate))
            self.command_stamps.append(conv.stamp_to_time(msg.header.stamp))

    def _on_odom(self, msg: Odometry) -> None:
        with self.lock:
            self.odom.append(msg)

    def _on_icr(self, msg: PointStamped) -> None:
        with self.lock:
            self.icr.append(conv.point_from_ros(msg))

    def _on_icr_c(self, msg: PointStamped) -> None:
        with self.lock:
            self.icr_c.append(conv.point_from_ros(msg))

    def since(self, t0: float) -> list[tuple[float, np.ndarray, np.ndarray]]:
        with self.lock:
            return [c for c in self.commands if c[0] >= t0]

    def drive(self, twist, duration_s: float, rate_hz: float = 20.0) -> float:
        """Publish ``twist`` for ``duration_s``; returns the monotonic time of the last publish."""
        end = time.monotonic() + duration_s
        last = time.monotonic()
        while time.monotonic() < end:
            self.cmd.publish(conv.twist_to_ros(twist))
            last = time.monotonic()
            time.sleep(1.0 / rate_hz)
        return last


def _stop(proc: subprocess.Popen) -> None:
    """SIGINT, and SIGINT again if the node has not exited 10 s later, then SIGABRT.

    A clean exit is the check, not its speed. With the sim clock held still the node's
    executor waits on nothing but rclpy's SIGINT guard condition, and under load one SIGINT
    was not acted on: py-spy found the node in rcl_wait 38 s after it (CI of ff61e03, and
    once in 13 loaded runs here). A second Ctrl-C is what an operator, and the launcher's
    SIGTERM, would send. Past that, graph_env's PYTHONFAULTHANDLER makes SIGABRT write the
    node's stacks to its log, which the exit-code assertion prints.
    """
    for signum, wait_s in ((signal.SIGINT, 10.0), (signal.SIGINT, 20.0),
                           (signal.SIGABRT, 10.0)):
        proc.send_signal(signum)
        try:
            proc.wait(timeout=wait_s)
            return
        except subprocess.TimeoutExpired:
            continue
    proc.kill()
    proc.wait()


def _start_graph(log_path: Path, extra_args: tuple[str, ...] = (),
                 clock_s: float | None = None):
    """Start the node on a fresh domain and this test's peer; yields the peer (a generator)."""
    domain = free_domain_id()
    env = graph_env(domain)
    log = log_path.open("w")
    proc = subprocess.Popen([sys.executable, "-m", "mario_base.base_node", "--ros-args",
                             "--params-file", str(PARAMS), *extra_args], env=env, cwd=REPO,
                            stdout=log, stderr=subprocess.STDOUT, text=True)
    saved = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = env["ROS_AUTOMATIC_DISCOVERY_RANGE"]
    context = rclpy.Context()
    rclpy.init(context=context)
    peer = Graph(context)
    try:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and not (
                peer.commands and peer.node.count_subscribers("/cmd_vel") > 0):
            if proc.poll() is not None:
                pytest.fail(f"base node exited early: {log_path.read_text()}")
            if clock_s is not None:  # a sim-time node only ticks when /clock moves
                clock_s += 0.02
                peer.clock.publish(Clock(clock=conv.time_to_stamp(clock_s)))
            time.sleep(0.02)
        assert peer.commands, "no /joint_commands from the base node within 20 s"
        yield peer
    finally:
        _stop(proc)
        peer.executor.shutdown(timeout_sec=1.0)
        peer.node.destroy_node()
        rclpy.try_shutdown(context=context)
        log.close()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    assert proc.returncode == 0, f"base node exit {proc.returncode}: {log_path.read_text()}"


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    yield from _start_graph(tmp_path_factory.mktemp("base_node") / "node.log")


def _expected_wheel_velocities(twist) -> np.ndarray:
    """v_i = v_c + θ̇ k × W_i by hand (4, 2)."""
    vx, vy, w = twist
    return np.column_stack([vx - w * W[:, 1], vy + w * W[:, 0]])


def _realised(steer: np.ndarray, rate: np.ndarray) -> np.ndarray:
    return (rate * R_WHEEL)[:, None] * np.column_stack([np.cos(steer), np.sin(steer)])


@pytest.mark.parametrize(("label", "twist"), [
    ("crab", (0.0, 0.3, 0.0)),
    ("spot turn", (0.0, 0.0, 1.0)),
    ("coordinated", (0.3, 0.0, 0.5)),
    ("reverse crab", (-0.25, -0.1, 0.0)),
])
def test_joint_commands_realise_the_twist(graph, label, twist):
    t0 = time.monotonic()
    graph.drive(twist, 1.2)
    cmds = graph.since(t0)
    assert len(cmds) > 20, f"{label}: only {len(cmds)} commands in 1.2 s at 50 Hz"
    _, steer, rate = cmds[-1]
    assert np.all(np.abs(steer) <= math.radians(160) + 1e-9)
    np.testing.assert_allclose(_realised(steer, rate), _expected_wheel_velocities(twist),
                               atol=1e-6, err_msg=label)


def test_fig_5_7_command_is_moved_off_wheel_2(graph):
    t0 = time.monotonic()
    n_icr = len(graph.icr)
    graph.drive((0.1, -0.1, 0.53), 1.0)
    _, _, rate = graph.since(t0)[-1]
    assert abs(rate[1]) * R_WHEEL > 0.02                # wheel 2 is driven (not 0)
    icr = graph.icr[-1]
    icr_c = graph.icr_c[-1]
    assert len(graph.icr) > n_icr
    np.testing.assert_allclose(icr, [0.188, 0.188], atol=1e-3)
    assert abs(np.linalg.norm(icr_c - W[1]) - 0.08) < 0.2 * 0.08


def test_silence_stops_the_wheels_within_the_timeout(graph):
    last = graph.drive((0.3, 0.0, 0.0), 0.8)
    _, steer_before, rate_before = graph.commands[-1]
    assert np.all(np.abs(rate_before) > 1.0)
    deadline = last + 2.0
    stopped_at = None
    while time.monotonic() < deadline and stopped_at is None:
        for t, _, rate in graph.since(last):
            if np.all(rate == 0.0):
                stopped_at = t
                break
        time.sleep(0.01)
    assert stopped_at is not None, "wheels never stopped after /cmd_vel went silent"
    delay = stopped_at - last
    # fresh for cmd_vel_timeout_s = 0.5 s, then stopped at the next 20 ms tick (+ DDS, load)
    assert 0.3 < delay < 0.5 + 0.3, f"stopped {delay:.3f} s after the last /cmd_vel"
    _, steer_after, _ = graph.commands[-1]
    np.testing.assert_allclose(steer_after, steer_before, atol=1e-9)   # steering held


def test_nan_and_absurd_commands_never_reach_the_wheels(graph):
    graph.drive((0.4, 0.0, 0.0), 0.6)
    t0 = time.monotonic()
    nan = float("nan")
    for bad in ((nan, 0.0, 0.0), (0.0, 0.0, float("inf")), (1e9, 0.0, 0.0), (0.0, 3.0, 50.0)):
        graph.drive(bad, 0.4)
    cmds = graph.since(t0)
    assert len(cmds) > 40
    for _, steer, rate in cmds:
        assert np.all(np.isfinite(steer)) and np.all(np.isfinite(rate))
        assert np.all(np.abs(rate) <= MAX_RATE + 1e-9)
        assert np.all(np.abs(steer) <= math.radians(160) + 1e-9)
    # refused means stop, at once (not after the timeout)
    late = [rate for t, _, rate in cmds if t > t0 + 0.25]
    assert late and all(np.all(rate == 0.0) for rate in late)


def test_wheel_odometry_from_joint_states(graph):
    """1 s of a straight drive at 0.5 m/s on fake encoders → x ≈ 0.49 m, stamped like the input."""
    rate = 0.5 / R_WHEEL
    n_before = len(graph.odom)
    stamps = []
    start = time.monotonic()
    for k in range(50):
        t = 1000.0 + 0.02 * k
        reading = conv.JointReading(t, np.zeros(4), np.full(4, rate * 0.02 * k), np.zeros(4),
                                    np.full(4, rate))
        graph.joints.publish(conv.joint_state_to_ros(reading))
        stamps.append(conv.time_to_stamp(t))
        time.sleep(max(0.0, start + 0.02 * (k + 1) - time.monotonic()))
    deadline = time.monotonic() + 2.0
    last_stamp = (stamps[-1].sec, stamps[-1].nanosec)
    while time.monotonic() < deadline:
        with graph.lock:
            got = graph.odom[n_before:]
        if got and (got[-1].header.stamp.sec, got[-1].header.stamp.nanosec) == last_stamp:
            break
        time.sleep(0.02)
    assert got, "no /wheel/odom"
    sent = {(s.sec, s.nanosec) for s in stamps}
    assert all((m.header.stamp.sec, m.header.stamp.nanosec) in sent for m in got)
    final = got[-1]
    assert (final.header.stamp.sec, final.header.stamp.nanosec) == last_stamp
    assert final.header.frame_id == "odom" and final.child_frame_id == "base_link"
    pose, cov, twist, _ = conv.odometry_from_ros(final)
    np.testing.assert_allclose(pose, [0.5 * 0.98, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(twist, [0.5, 0.0, 0.0], atol=1e-6)
    assert cov[0, 0] > 0.0


def test_bad_parameters_stop_the_node_with_the_reason(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("base_controller:\n  ros__parameters:\n    singular_radius_m: -0.5\n")
    proc = subprocess.run([sys.executable, "-m", "mario_base.base_node", "--ros-args",
                           "--params-file", str(bad)], env=graph_env(free_domain_id()),
                          cwd=REPO, capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    assert "-0.5" in proc.stderr and "singular_radius_m" in proc.stderr


def test_timeout_runs_on_sim_time(tmp_path):
    """With use_sim_time the 0.5 s timeout is 0.5 s of /clock, here 10× faster than the wall."""
    sim_t = 100.0
    gen = _start_graph(tmp_path / "node.log", ("-p", "use_sim_time:=true"), clock_s=sim_t)
    peer = next(gen)
    try:
        with peer.lock:
            sim_t = max(peer.command_stamps)

        def tick(publish_cmd: bool) -> None:
            nonlocal sim_t
            sim_t += 0.1                 # 0.1 s of sim time per 10 ms of wall time
            peer.clock.publish(Clock(clock=conv.time_to_stamp(sim_t)))
            if publish_cmd:
                peer.cmd.publish(conv.twist_to_ros((0.3, 0.0, 0.0)))
            time.sleep(0.01)

        for _ in range(60):
            tick(True)
        last_cmd_sim = sim_t
        t_wall = time.monotonic()
        for _ in range(30):              # 3 s of sim time, 0.3 s of wall time
            tick(False)
        time.sleep(0.1)
        with peer.lock:
            pairs = list(zip(peer.command_stamps, peer.commands, strict=True))
        moving = [st for st, (t, _, rate) in pairs if t < t_wall and np.all(np.abs(rate) > 1.0)]
        assert moving, "the sim-time node never drove the wheels"
        zero = [st for st, (t, _, rate) in pairs if st > last_cmd_sim and np.all(rate == 0.0)]
        assert zero, "wheels not stopped after 3 s of sim time without /cmd_vel"
        # stopped by the sim clock: 0.5 s of /clock after the last command (+ clock steps)
        assert 0.4 <= zero[0] - last_cmd_sim <= 0.5 + 0.35
    finally:
        with contextlib.suppress(StopIteration):
            next(gen)


@pytest.mark.parametrize("on_cmd_vel", [True, False])
def test_a_new_cmd_vel_is_answered_at_once_only_with_command_on_cmd_vel(tmp_path, on_cmd_vel):
    """With the sim clock held still the timer cannot tick: a /cmd_vel reaches the wheels
    before the next /clock only when the base steps on each command (the default)."""
    flag = "true" if on_cmd_vel else "false"
    gen = _start_graph(tmp_path / "node.log", ("-p", "use_sim_time:=true",
                                                "-p", f"command_on_cmd_vel:={flag}"),
                       clock_s=50.0)
    peer = next(gen)
    try:
        time.sleep(0.3)  # the start-up clock steps' commands are in
        t0 = time.monotonic()
        deadline = t0 + 1.5
        while time.monotonic() < deadline:
            peer.cmd.publish(conv.twist_to_ros((0.3, 0.0, 0.0)))
            time.sleep(0.05)
        moving = [c for c in peer.since(t0) if np.all(np.abs(c[2]) > 1.0)]
        if on_cmd_vel:
            assert moving, "command_on_cmd_vel: no wheel command while the clock stood still"
            np.testing.assert_allclose(moving[0][2], 0.3 / R_WHEEL, rtol=1e-6)
        else:
            assert not moving, "the timer stepped the base without /clock moving"
            with peer.lock:
                sim_t = max(peer.command_stamps)
            t1 = time.monotonic()
            for _ in range(5):  # now the clock moves: the timer answers the command
                sim_t += 0.02
                peer.clock.publish(Clock(clock=conv.time_to_stamp(sim_t)))
                peer.cmd.publish(conv.twist_to_ros((0.3, 0.0, 0.0)))
                time.sleep(0.05)
            assert [c for c in peer.since(t1) if np.all(np.abs(c[2]) > 1.0)]
    finally:
        with contextlib.suppress(StopIteration):
            next(gen)


def test_a_late_first_joint_state_does_not_step_the_steering_past_its_rate_limit(tmp_path):
    """The base starts from the measured steering angles, but only before it has sent a
    moving command: a first /joint_states that arrives mid-turn (discovery late under load)
    must not jump the command from where the servos were told to go back to where they
    are, which is a step far beyond the servos' 6.3 rad/s."""
    gen = _start_graph(tmp_path / "node.log", ("-p", "use_sim_time:=true"), clock_s=50.0)
    peer = next(gen)
    try:
        time.sleep(0.3)
        with peer.lock:
            sim_t = max(peer.command_stamps)
            n_before = len(peer.commands)

        def tick(joints: bool) -> None:
            nonlocal sim_t
            sim_t += 0.02
            if joints:  # the wheels reported straight ahead: far from the turn's ±45°
                peer.joints.publish(conv.joint_state_to_ros(conv.JointReading(
                    sim_t, np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4))))
            peer.clock.publish(Clock(clock=conv.time_to_stamp(sim_t)))
            time.sleep(0.02)
            peer.cmd.publish(conv.twist_to_ros((0.0, 0.0, 0.5)))  # spin in place
            time.sleep(0.05)

        for _ in range(12):  # 0.24 s at 6.3 rad/s: the steering reaches the spin's angles
            tick(joints=False)
        for _ in range(8):
            tick(joints=True)
        with peer.lock:
            steer = np.array([c[1] for c in peer.commands[n_before:]])
            stamps = np.array(peer.command_stamps[n_before:])
        assert np.abs(steer).max() > 0.7, "the spin never turned the wheels"
        dt = np.diff(stamps)
        step = np.abs(np.diff(steer, axis=0)).max(axis=1)
        assert np.all(step <= 6.3085 * np.maximum(dt, 0.0) + 1e-9), \
            f"steering stepped {step.max():.3f} rad in one command"
    finally:
        with contextlib.suppress(StopIteration):
            next(gen)
    assert "first /joint_states arrived after motion was commanded" in \
        (tmp_path / "node.log").read_text()
