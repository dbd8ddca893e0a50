"""The twin's lockstep rule (pure): hold sim time when a command stream falls behind; and a
stream that keeps lapsing stops a real twin process."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest
import rclpy
from geometry_msgs.msg import Twist

from mario_sim.errors import SimConfigError
from mario_sim.twin_node import lockstep_waiting_for, parse_lockstep_topics
from mario_tools.drive import lockstep_lapses, stereo_resends
from mario_tools.ros_env import free_domain_id, graph_env, release_domain_id

LEADS = {"/joint_commands": 0.04, "/cmd_vel": 0.12}


def _stop(proc: subprocess.Popen) -> None:
    """SIGTERM a twin still running; SIGKILL it if it is not gone in 10 s."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()


@pytest.mark.parametrize(("now", "heard", "expected"), [
    (1.00, {"/joint_commands": None, "/cmd_vel": None}, []),          # nothing heard yet
    (1.00, {"/joint_commands": 0.99, "/cmd_vel": 0.95}, []),          # both fresh
    (1.00, {"/joint_commands": 0.96, "/cmd_vel": 0.95}, ["/joint_commands"]),
    (1.00, {"/joint_commands": 0.99, "/cmd_vel": 0.88}, ["/cmd_vel"]),
    (1.00, {"/joint_commands": 0.90, "/cmd_vel": 0.80}, ["/joint_commands", "/cmd_vel"]),
    (1.00, {"/joint_commands": 0.90, "/cmd_vel": None}, ["/joint_commands"]),  # lapsed
])
def test_waits_only_for_streams_that_fell_behind(now, heard, expected):
    assert lockstep_waiting_for(now, heard, LEADS) == expected


def test_topic_specs_parse_and_bad_ones_are_refused():
    assert parse_lockstep_topics(["/joint_commands:0.04", "/cmd_vel:0.12"]) == LEADS
    with pytest.raises(SimConfigError, match="TOPIC:LEAD_S"):
        parse_lockstep_topics(["/odom:0.1"])
    with pytest.raises(SimConfigError, match="not a number"):
        parse_lockstep_topics(["/cmd_vel:soon"])
    # lead 0 (answered before /clock) only for streams that answer every sample of a tick
    assert parse_lockstep_topics(["/navsat/status:0"]) == {"/navsat/status": 0.0}
    with pytest.raises(SimConfigError, match="lead 0"):
        parse_lockstep_topics(["/cmd_vel:0"])


@pytest.mark.slow
def test_a_stream_that_keeps_lapsing_stops_the_twin_loudly(tmp_path):
    """lockstep_max_lapses: a consumer that keeps missing its samples ends the twin with exit
    code 3 and a message naming the stream, instead of a 10 s crawl per sample (issue 12)."""
    domain = free_domain_id()
    log = tmp_path / "twin.log"
    try:
        with log.open("w") as out:
            twin = subprocess.Popen(
                [sys.executable, "-m", "mario_sim.twin_node", "--ros-args",
                 "-p", "world:=flat", "-p", "lockstep:=true", "-p", "real_time_factor:=0.0",
                 "-p", 'lockstep_topics:=["/cmd_vel:0.01"]', "-p", "lockstep_max_wait_s:=0.3",
                 "-p", "lockstep_max_lapses:=2", "-p", "wait_for_commands_s:=0.5"],
                env=graph_env(domain), stdout=out, stderr=subprocess.STDOUT)
        env = graph_env(domain)
        os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
        rclpy.init()
        node = rclpy.create_node("lapsing_consumer")
        pub = node.create_publisher(Twist, "/cmd_vel", 10)
        deadline = time.monotonic() + 60
        while twin.poll() is None and time.monotonic() < deadline:
            pub.publish(Twist())  # heard once, then silent past the wait: one lapse each
            time.sleep(0.6)
        node.destroy_node()
        rclpy.shutdown()
        code = twin.wait(timeout=10)
    finally:
        if twin.poll() is None:
            twin.kill()
        release_domain_id(domain)
    text = log.read_text()
    assert code == 3, text[-2000:]
    assert "/cmd_vel lapsed 3 times" in text
    # what `mario drive` reads back from the twin's log into its JSON (lockstep_lapses)
    assert lockstep_lapses(log) == {"/cmd_vel": 3}
    assert lockstep_lapses(tmp_path / "no_such.log") == {}


def test_a_start_gate_that_runs_out_says_what_it_still_waited_for(tmp_path):
    """A drive whose VO (or base) is not up when the twin's start gate runs out begins
    without it; the twin says so, naming what was missing, instead of starting silently."""
    domain = free_domain_id()
    log = tmp_path / "twin.log"
    wanted = "start gate: still waiting after 1 s"
    try:
        with log.open("w") as out:
            twin = subprocess.Popen(
                [sys.executable, "-m", "mario_sim.twin_node", "--ros-args",
                 "-p", "world:=flat", "-p", "real_time_factor:=1.0",
                 "-p", "wait_for_commands_s:=1.0", "-p", 'wait_for_subscribers:=["/imu/data:1"]'],
                env=graph_env(domain), stdout=out, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 90  # the twin's start-up is seconds, more on a busy CI
        while wanted not in log.read_text() and twin.poll() is None \
                and time.monotonic() < deadline:
            time.sleep(0.2)
    finally:
        _stop(twin)
        release_domain_id(domain)
    text = log.read_text()
    assert wanted in text, text[-2000:]
    assert "a /joint_commands publisher: False" in text
    assert "topics short of subscribers: ['/imu/data']" in text


@pytest.mark.slow
def test_a_stereo_pair_lost_to_vo_is_sent_again(tmp_path):
    """A best-effort image sent before VO's reader has matched the twin is lost to VO (the
    first pair of a drive, when discovery is slow). Lockstep waits for VO's answer to every
    pair, so without a resend the drive stalls for lockstep_max_wait_s and VO starts a frame
    late. The twin sends the pair again; here a consumer drops the first left image it gets,
    and must still answer the first pair, with no lapse."""
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image, JointState

    domain = free_domain_id()
    log = tmp_path / "twin.log"
    answered: list[int] = []
    try:
        env = graph_env(domain)
        os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
        rclpy.init()
        node = rclpy.create_node("lossy_vo")
        node.create_publisher(JointState, "/joint_commands", 10)  # the twin's start gate
        quality = node.create_publisher(DiagnosticStatus, "/vo/quality", 10)
        halves: dict[int, set[str]] = {}
        dropped: list[int] = []

        def on_image(side: str, msg: Image) -> None:
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            if side == "left" and not dropped:
                dropped.append(stamp)  # lost on the way
                return
            halves.setdefault(stamp, set()).add(side)
            if len(halves[stamp]) == 2 and stamp not in answered:
                answered.append(stamp)
                quality.publish(DiagnosticStatus(
                    name="vo", values=[KeyValue(key="stamp_ns", value=str(stamp))]))

        for side in ("left", "right"):
            node.create_subscription(Image, f"/stereo/{side}/image_rect",
                                     lambda m, s=side: on_image(s, m), qos_profile_sensor_data)
        with log.open("w") as out:
            twin = subprocess.Popen(
                [sys.executable, "-m", "mario_sim.twin_node", "--ros-args",
                 "-p", "world:=flat", "-p", "camera:=vga", "-p", "lockstep:=true",
                 "-p", "real_time_factor:=0.0", "-p", 'lockstep_topics:=["/vo/quality:0"]',
                 "-p", "lockstep_max_wait_s:=20.0", "-p", "lockstep_resend_after_s:=0.5",
                 "-p", "wait_for_commands_s:=30.0",
                 "-p", 'wait_for_subscribers:=["/stereo/left/image_rect:1", '
                       '"/stereo/right/image_rect:1"]'],
                env=env, stdout=out, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 90
        while len(answered) < 3 and twin.poll() is None and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        node.destroy_node()
        rclpy.shutdown()
    finally:
        _stop(twin)
        release_domain_id(domain)
    text = log.read_text()
    assert len(answered) >= 3, text[-2000:]
    assert answered[0] == dropped[0], (answered, dropped)  # the lost pair was answered...
    assert answered == sorted(answered) and len(set(answered)) == len(answered)
    assert stereo_resends(log) >= 1                        # ...because it came again...
    assert lockstep_lapses(log) == {}                      # ...before the wait lapsed
