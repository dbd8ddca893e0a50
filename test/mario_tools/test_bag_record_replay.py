"""mario record / mario replay between real processes over real DDS (isolated domains)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from mario_tools.bag.reader import BagReader
from mario_tools.bag.timing import ReplaySchedule, lateness_stats_ms, start_ns_for
from mario_tools.bag.writer import BagWriter
from mario_tools.ros_env import graph_env

pytestmark = pytest.mark.slow
TS = get_typestore(Stores.ROS2_JAZZY)

# A talker: /chatter (reliable) with its counter, /imu/data (best effort) at 100 Hz.
# Prints each counter it has published on stdout.
_TALKER = textwrap.dedent("""
    import sys, time, rclpy
    from rclpy.qos import qos_profile_sensor_data
    from std_msgs.msg import String
    from sensor_msgs.msg import Imu
    rclpy.init()
    node = rclpy.create_node("talker")
    chat = node.create_publisher(String, "/chatter", 100)
    imu = node.create_publisher(Imu, "/imu/data", qos_profile_sensor_data)
    i = 0
    try:
        while True:
            chat.publish(String(data=str(i)))
            m = Imu(); m.header.frame_id = "imu_link"; m.linear_acceleration.z = 9.81
            imu.publish(m)
            print(i, flush=True)
            i += 1
            time.sleep(0.01)
    except KeyboardInterrupt:
        pass
""")

# A listener: prints one JSON line with receive times of /chatter and the last /clock.
_LISTENER = textwrap.dedent("""
    import json, sys, time, rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    from rosgraph_msgs.msg import Clock
    rclpy.init()
    node = rclpy.create_node("listener")
    got, clock = [], []
    node.create_subscription(String, "/chatter",
                             lambda m: got.append((m.data, time.monotonic())), 1000)
    node.create_subscription(Clock, "/clock", lambda m: clock.append(
        m.clock.sec * 10**9 + m.clock.nanosec), 10)
    print("ready", flush=True)
    deadline = time.monotonic() + float(sys.argv[1])
    while time.monotonic() < deadline and not (got and got[-1][0] == "last"):
        rclpy.spin_once(node, timeout_sec=0.01)
    end = time.monotonic() + 0.5  # the final /clock follows the last message
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    print(json.dumps({"got": got, "last_clock_ns": clock[-1] if clock else None,
                      "n_clock": len(clock)}), flush=True)
""")


@contextmanager
def _proc(args: list[str], env: dict[str, str], **kw: object) -> Iterator[subprocess.Popen[str]]:
    p = subprocess.Popen(args, env=env, text=True, **kw)  # type: ignore[call-overload]
    try:
        yield p
    finally:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)


class _Lines:
    """Collects a process stream's lines in a thread."""

    def __init__(self, stream: object) -> None:
        self.lines: list[str] = []
        self._t = threading.Thread(target=self._run, args=(stream,), daemon=True)
        self._t.start()

    def _run(self, stream: object) -> None:
        for line in stream:  # type: ignore[attr-defined]
            self.lines.append(line.rstrip("\n"))

    def wait_for(self, text: str, count: int = 1, timeout_s: float = 30.0) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if sum(text in ln for ln in self.lines) >= count:
                return True
            time.sleep(0.05)
        return False


def _recorder_cmd(out: Path) -> list[str]:
    return [sys.executable, "-m", "mario_tools.bag.record_node", "-o", str(out),
            "/chatter", "/imu/data"]


def test_recorded_bag_opens_with_rosbags_and_mcap(tmp_path: Path, ros_domain: int) -> None:
    env = graph_env(ros_domain)
    out = tmp_path / "rec"
    with _proc([sys.executable, "-c", _TALKER], env, stdout=subprocess.DEVNULL), \
            _proc(_recorder_cmd(out), env, stderr=subprocess.PIPE) as rec:
        err = _Lines(rec.stderr)
        assert err.wait_for("subscribed", 2), err.lines
        time.sleep(1.2)
        rec.send_signal(signal.SIGINT)
        rec.wait(timeout=10)
    assert rec.returncode == 0, err.lines
    with AnyReader([out], default_typestore=TS) as r:
        types = {c.topic: c.msgtype for c in r.connections}
        counts = {c.topic: c.msgcount for c in r.connections}
        values = [int(r.deserialize(raw, c.msgtype).data) for c, _, raw in r.messages()
                  if c.topic == "/chatter"]
    assert types == {"/chatter": "std_msgs/msg/String", "/imu/data": "sensor_msgs/msg/Imu"}
    assert counts["/chatter"] > 50 and counts["/imu/data"] > 50  # ~1.2 s at 100 Hz
    assert values == list(range(values[0], values[0] + len(values)))  # reliable: no gaps
    mcap_counts: dict[str, int] = {}
    for f in sorted(out.glob("*.mcap")):
        with f.open("rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for _, channel, _, msg in reader.iter_decoded_messages():
                mcap_counts[channel.topic] = mcap_counts.get(channel.topic, 0) + 1
                if channel.topic == "/imu/data":
                    assert msg.header.frame_id == "imu_link"
    assert mcap_counts == counts
    with BagReader(out) as br:  # the IMU was offered best effort: recorded as such
        assert "best_effort" in str(br.topics["/imu/data"].qos[0].reliability).lower()


def test_sigkill_recorder_keeps_all_but_the_last_chunk(tmp_path: Path, ros_domain: int) -> None:
    env = graph_env(ros_domain)
    out = tmp_path / "killed"
    with _proc([sys.executable, "-c", _TALKER], env, stdout=subprocess.PIPE) as talker, \
            _proc(_recorder_cmd(out), env, stderr=subprocess.PIPE) as rec:
        said = _Lines(talker.stdout)
        err = _Lines(rec.stderr)
        assert err.wait_for("subscribed", 2), err.lines
        time.sleep(1.5)
        published_at_kill = int(said.lines[-1])
        os.kill(rec.pid, signal.SIGKILL)
        rec.wait(timeout=5)
    assert not (out / "metadata.yaml").exists()
    with BagReader(out) as r:
        values = [int(r.deserialize(m).data) for m in r.messages(["/chatter"])]
    assert len(values) > 50
    assert values == list(range(values[0], values[0] + len(values)))  # gap-free prefix
    # chunks close every 0.5 s: at most ~0.5 s (50 messages at 100 Hz) is lost, plus what
    # was still in flight in DDS on a loaded machine (the writer-level test is exact)
    assert values[-1] >= published_at_kill - 150


def test_attach_recorder_in_process(tmp_path: Path, ros_domain: int) -> None:
    """The API mario drive --record uses: a Recorder on an existing node."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String

    from mario_tools.bag.record_node import attach_recorder

    rclpy.init()
    try:
        node = rclpy.create_node("drive_like")
        talker = rclpy.create_node("talker_in_process")
        pub = talker.create_publisher(String, "/chatter", 100)
        rec = attach_recorder(node, BagWriter(tmp_path / "inproc"),
                              {"/chatter": "std_msgs/msg/String"})
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        ex.add_node(talker)
        deadline = time.monotonic() + 10
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        for i in range(20):
            pub.publish(String(data=str(i)))
            ex.spin_once(timeout_sec=0.01)
        end = time.monotonic() + 1.0
        while rec.received < 20 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        rec.close()
        node.destroy_node()
        talker.destroy_node()
    finally:
        rclpy.try_shutdown()
    with BagReader(tmp_path / "inproc") as r:
        assert [r.deserialize(m).data for m in r.messages()] == [str(i) for i in range(20)]
    assert (tmp_path / "inproc" / "metadata.yaml").exists()


def test_record_cli_without_topics_says_why(tmp_path: Path) -> None:
    res = subprocess.run([sys.executable, "-m", "mario_tools.cli", "record", "-o",
                          str(tmp_path / "x")], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert "name topics to record, or --all" in res.stderr


def _timing_bag(path: Path) -> list[int]:
    """60 /chatter messages with irregular 20–80 ms gaps, then "last"; the stamps (ns)."""
    rng = np.random.default_rng(7)
    gaps_ns = (rng.uniform(0.02, 0.08, size=60) * 1e9).astype(int)
    stamps = list(5_000_000_000 + np.concatenate([[0], np.cumsum(gaps_ns)]))
    String = TS.types["std_msgs/msg/String"]
    with BagWriter(path) as w:
        w.add_topic("/chatter", "std_msgs/msg/String")
        for i, t in enumerate(stamps):
            text = "last" if i == len(stamps) - 1 else str(i)
            w.write("/chatter", int(t), TS.serialize_cdr(String(data=text), "std_msgs/msg/String"))
    return [int(t) for t in stamps]


def test_replay_rate_1_reproduces_timing_within_5ms(tmp_path: Path, ros_domain: int) -> None:
    env = graph_env(ros_domain)
    bag = tmp_path / "timing"
    stamps = _timing_bag(bag)
    with _proc([sys.executable, "-c", _LISTENER, "30"], env, stdout=subprocess.PIPE) as lis:
        lines = _Lines(lis.stdout)
        assert lines.wait_for("ready")
        rep = subprocess.run([sys.executable, "-m", "mario_tools.bag.replay_node", str(bag),
                              "--clock", "--wait-for-subscribers", "1", "--delay", "1.0",
                              "--json"], env=env, text=True,
                             capture_output=True, timeout=60)
        assert rep.returncode == 0, rep.stderr
        assert lines.wait_for("{", timeout_s=35)
    result = json.loads(next(ln for ln in lines.lines if ln.startswith("{")))
    got = result["got"]
    assert len(got) == len(stamps), "reliable replay delivered every message"
    recv = np.array([t for _, t in got])
    bag_gaps = np.diff(np.array(stamps)) / 1e9
    err_ms = np.abs(np.diff(recv) - bag_gaps) * 1e3
    assert float(np.median(err_ms)) < 5.0
    assert result["last_clock_ns"] == stamps[-1]  # /clock shows bag time
    summary = json.loads(rep.stdout)
    assert summary["published"] == len(stamps)


def test_replay_with_record_stamps_in_bag_time(tmp_path: Path, ros_domain: int) -> None:
    env = graph_env(ros_domain)
    bag = tmp_path / "timing"
    stamps = _timing_bag(bag)
    out = tmp_path / "replayed"
    rep = subprocess.run([sys.executable, "-m", "mario_tools.bag.replay_node", str(bag),
                          "--rate", "2", "--record", str(out), "--delay", "1.5"], env=env,
                         text=True, capture_output=True, timeout=60)
    assert rep.returncode == 0, rep.stderr
    with BagReader(out) as r:
        got = [(m.t_ns, r.deserialize(m).data) for m in r.messages(["/chatter"])]
        assert "/clock" in r.topics
    assert len(got) >= len(stamps) - 1  # the recorder's own discovery may miss the first
    t = np.array([g[0] for g in got])
    # stamped with sim time (bag time from /clock), not wall time
    assert stamps[0] <= t.min() and t.max() <= stamps[-1] + 200_000_000


def test_peer_ros1_bag_replays_over_dds(shared_data: Path, tmp_path: Path,
                                        ros_domain: int) -> None:
    """robot_localization's test2.bag (ROS 1) replayed as ROS 2 Odometry and recorded."""
    env = graph_env(ros_domain)
    out = tmp_path / "peer"
    rep = subprocess.run([sys.executable, "-m", "mario_tools.bag.replay_node",
                          str(shared_data / "robot_localization" / "test2.bag"),
                          "--rate", "10", "--start-offset", "55", "--record", str(out),
                          "--delay", "1.5"], env=env, text=True, capture_output=True,
                         timeout=60)
    assert rep.returncode == 0, rep.stderr
    with BagReader(out) as r:
        odom = r.topics["/jackal_velocity_controller/odom"]
        assert odom.msgtype == "nav_msgs/msg/Odometry"
        # 6.2 s of 50 Hz odometry remain after the offset: ~310 messages
        assert 250 <= odom.count <= 320
        first = r.deserialize(next(r.messages(["/jackal_velocity_controller/odom"])))
    assert first.header.stamp.sec >= 102  # 47.6 s + 55 s: the bag's own stamps came through


def test_replay_pipeline_records_the_fused_estimate(tmp_path: Path, ros_domain: int) -> None:
    """replay --pipeline fusion=wo_imu.yaml --record OUT, then eval sees the `fused` row."""
    config = Path(__file__).resolve().parents[2] / "mario_fusion" / "config" / "wo_imu.yaml"
    if not config.is_file():
        pytest.skip(f"{config} is absent")
    import importlib.util  # importlib mode: load the sibling test's bag builder by path

    spec = importlib.util.spec_from_file_location("eval_bags", Path(__file__).with_name(
        "test_eval.py"))
    assert spec is not None and spec.loader is not None
    eval_bags = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(eval_bags)
    _synthetic_bag = eval_bags._synthetic_bag

    bag = tmp_path / "drive"
    _synthetic_bag(bag)
    out = tmp_path / "out"
    rep = subprocess.run([sys.executable, "-m", "mario_tools.bag.replay_node", str(bag),
                          "--rate", "5", "--pipeline", f"fusion={config}", "--record", str(out),
                          "--delay", "2"], env=graph_env(ros_domain), text=True,
                         capture_output=True, timeout=90)
    assert rep.returncode == 0, rep.stderr[-2000:]
    from mario_tools.evaluate import evaluate_trajectories, trajectories_from_bag

    gt, estimates, names = trajectories_from_bag(out)
    assert names["fused"] == "/odometry/filtered"
    result = evaluate_trajectories(gt, estimates)
    assert result["fused"]["samples"] > 20  # 30 Hz over 2 s of replay
    assert result["wheel_odom"]["rmse_2d_m"] == pytest.approx(0.3)  # the replayed input


def test_replay_of_a_bad_bag_is_one_line_exit_2(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x00" * 100)
    res = subprocess.run([sys.executable, "-m", "mario_tools.cli", "replay", str(junk)],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert res.stderr.strip().count("\n") == 0
    assert "junk.mcap" in res.stderr and "Traceback" not in res.stderr


# --------------------------------------------------------------------------- pure timing


@pytest.mark.parametrize(("t_ns", "rate", "due"), [
    (1_000_000_000, 1.0, 10.0),     # the first message at the start
    (1_500_000_000, 1.0, 10.5),
    (1_500_000_000, 5.0, 10.1),     # 0.5 s of bag in 0.1 s
    (3_000_000_000, 0.5, 14.0),     # half speed
])
def test_schedule_due_times(t_ns: int, rate: float, due: float) -> None:
    s = ReplaySchedule(1_000_000_000, 10.0, rate)
    assert s.due_wall_s(t_ns) == pytest.approx(due)
    assert s.bag_ns_at(due) == t_ns


def test_start_offset_and_lateness() -> None:
    assert start_ns_for(10**9, 2.5) == 3_500_000_000
    with pytest.raises(Exception, match="start-offset"):
        start_ns_for(0, -1.0)
    st = lateness_stats_ms([0.001, 0.003, 0.02])
    assert st["median_late_ms"] == pytest.approx(3.0)
    assert st["late_over_10ms"] == 1


class _FakePub:
    def __init__(self, log: list[tuple[str, object]], topic: str) -> None:
        self.log, self.topic = log, topic

    def publish(self, msg: object) -> None:
        self.log.append((self.topic, msg))

    def get_subscription_count(self) -> int:
        return 1


class _FakeNode:
    """Just enough of rclpy.Node for Replayer: publishers that log what they publish."""

    def __init__(self) -> None:
        self.log: list[tuple[str, object]] = []

    def create_publisher(self, cls: object, topic: str, qos: object) -> _FakePub:
        return _FakePub(self.log, topic)


def test_replayer_offset_loop_and_clock_without_dds(tmp_path: Path) -> None:
    bag = tmp_path / "timing"
    stamps = _timing_bag(bag)
    node = _FakeNode()
    with BagReader(bag) as r:
        from mario_tools.bag.replay_node import Replayer

        rep = Replayer(node, r, clock=True)  # type: ignore[arg-type]
        loops: list[int] = []

        def on_loop(n: int) -> None:
            loops.append(n)
            if n == 2:
                rep.stop()

        offset_s = (stamps[50] - stamps[0]) / 1e9
        stats = rep.play(rate=float("inf"), start_offset_s=offset_s, loop=True, on_loop=on_loop)
    chatter = [bytes(m) for t, m in node.log if t == "/chatter"]
    clocks = [m.clock.sec * 10**9 + m.clock.nanosec for t, m in node.log if t == "/clock"]
    assert stats.published == 2 * 11 and loops == [1, 2]  # messages 50..60, twice
    texts = [TS.deserialize_cdr(c, "std_msgs/msg/String").data for c in chatter]
    assert texts == [*map(str, range(50, 60)), "last"] * 2
    # /clock never runs ahead of the message it precedes, and jumps back on the loop
    assert clocks[0] == stamps[50] and max(clocks) == stamps[-1]
    back = [i for i in range(1, len(clocks)) if clocks[i] < clocks[i - 1]]
    assert len(back) == 1 and clocks[back[0]] == stamps[50]
