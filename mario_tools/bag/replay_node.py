"""Bag replay on an rclpy node: messages at their original timing, /clock, pipeline nodes.

``mario replay`` runs :func:`run_replay`; :class:`Replayer` is reusable in-process (the
benchmark drives it). Publishers use the QoS the bag recorded (best effort for sensor
streams), messages go out as CDR bytes (``publish(bytes)``), ROS 1 bags are converted.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from mario_tools.bag.errors import BagError
from mario_tools.bag.qos import reliability_of
from mario_tools.bag.reader import BagReader
from mario_tools.bag.ros_conversions import message_class, qos_from_reliability
from mario_tools.bag.timing import ReplaySchedule, lateness_stats_ms, start_ns_for

#: Seconds between /clock messages while waiting for the next bag message.
_CLOCK_PERIOD_S = 0.01
#: /clock is republished before a message only when bag time moved this far (1 ms), so a
#: dense stream does not double its traffic with clock messages.
_CLOCK_MIN_STEP_NS = 1_000_000


#: Topics each pipeline node publishes (left out of the replay when that node runs).
_PIPELINE_OUTPUTS = {
    "vo": ("/vo/odom", "/vo/quality"),
    "drift": ("/vo/odom_corrected",),
    "fusion": ("/odometry/filtered", "/accel/filtered", "/diagnostics"),
}


def _decompressed(compressed: Any) -> Any:
    """A sensor_msgs/Image (rclpy) from a recorded PNG/JPEG CompressedImage."""
    from sensor_msgs.msg import Image

    from mario_tools.bag.images import compressed_to_array

    arr, encoding = compressed_to_array(compressed)
    msg = Image()
    msg.header.stamp.sec = int(compressed.header.stamp.sec)
    msg.header.stamp.nanosec = int(compressed.header.stamp.nanosec)
    msg.header.frame_id = str(compressed.header.frame_id)
    msg.height, msg.width = int(arr.shape[0]), int(arr.shape[1])
    msg.encoding = encoding
    msg.step = int(arr.strides[0])
    msg.data = arr.tobytes()
    return msg


def _log(text: str) -> None:
    print(f"mario replay: {text}", file=sys.stderr, flush=True)


@dataclass
class ReplayStats:
    """What one pass (or all loops) published."""

    published: int = 0
    skipped_topics: list[str] = field(default_factory=list)
    lateness_s: list[float] = field(default_factory=list)
    loops: int = 0
    wall_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        """Summary for printing."""
        return {"published": self.published, "loops": self.loops, "wall_s": self.wall_s,
                "skipped_topics": self.skipped_topics, **lateness_stats_ms(self.lateness_s)}


class Replayer:
    """Publishes ``reader``'s messages from ``node``; :meth:`play` blocks until done."""

    def __init__(self, node: Node, reader: BagReader, topics: Sequence[str] | None = None,
                 clock: bool = False, decompress_images: bool = True) -> None:
        self.node = node
        self._decompress: set[str] = set()
        self.reader = reader
        self.stats = ReplayStats()
        self._stop = threading.Event()
        names = list(topics) if topics else [t.name for t in reader.topics.values()
                                             if t.known_type and t.count]
        if clock:  # this replayer is the clock: a recorded /clock would fight it
            names = [n for n in names if n != "/clock"]
        self._pubs: dict[str, Any] = {}
        for name in names:
            if name not in reader.topics:
                msg = f"{reader.path}: no topic {name} in this bag"
                raise BagError(msg)
            info = reader.topics[name]
            try:
                cls = message_class(info.msgtype)
            except BagError as err:
                _log(f"warning: not replaying {name}: {err}")
                self.stats.skipped_topics.append(name)
                continue
            rel = reliability_of(list(info.qos), name, info.msgtype)
            if (decompress_images and info.msgtype == "sensor_msgs/msg/CompressedImage"
                    and name.endswith("/compressed")):
                # what `mario record --compress-images` stored: back to the raw topic
                from sensor_msgs.msg import Image

                self._pubs[name] = node.create_publisher(
                    Image, name.removesuffix("/compressed"), qos_from_reliability(rel, 100))
                self._decompress.add(name)
                continue
            self._pubs[name] = node.create_publisher(cls, name, qos_from_reliability(rel, 100))
        self._clock_pub = None
        self._last_clock_ns = -(2**62)
        if clock:
            from rosgraph_msgs.msg import Clock

            self._clock_pub = node.create_publisher(Clock, "/clock",
                                                    qos_from_reliability("reliable", 10))

    @property
    def topics(self) -> list[str]:
        """Topics this replayer publishes."""
        return sorted(self._pubs)

    def wait_for_subscribers(self, count: int, timeout_s: float = 30.0) -> bool:
        """Block until every publisher has ``count`` matched subscriptions (or timeout)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not self._stop.is_set():
            if all(p.get_subscription_count() >= count for p in self._pubs.values()):
                return True
            time.sleep(0.05)
        return False

    def stop(self) -> None:
        """Ask :meth:`play` to return after the current message."""
        self._stop.set()

    def _publish_clock(self, t_ns: int, min_step_ns: int = 0) -> None:
        if self._clock_pub is None or t_ns - self._last_clock_ns < min_step_ns:
            return
        self._last_clock_ns = t_ns
        from rosgraph_msgs.msg import Clock

        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(max(t_ns, 0), 1_000_000_000)
        self._clock_pub.publish(msg)

    def prime_clock(self, start_offset_s: float = 0.0) -> None:
        """Publish /clock at the first stamp to play, so sim-time nodes start there."""
        self._publish_clock(start_ns_for(self.reader.start_ns, start_offset_s))

    def _wait_until(self, sched: ReplaySchedule, due: float) -> None:
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= due:
                return
            gap = due - now
            if self._clock_pub is not None and gap > _CLOCK_PERIOD_S:
                self._publish_clock(sched.bag_ns_at(now))
                time.sleep(min(_CLOCK_PERIOD_S, gap - 0.001))
            elif gap > 0.002:
                time.sleep(gap - 0.001)
            # the last millisecond: spin for a precise start

    def play(self, rate: float = 1.0, start_offset_s: float = 0.0, loop: bool = False,
             on_loop: Callable[[int], None] | None = None) -> ReplayStats:
        """Publish every message at its bag time scaled by ``rate`` (inf = as fast as possible)."""
        start_ns = start_ns_for(self.reader.start_ns, start_offset_s)
        wall_start = time.monotonic()
        fast = rate == float("inf")
        last_ns: int | None = None
        while not self._stop.is_set():
            sched = ReplaySchedule(start_ns, time.monotonic(), 1.0 if fast else rate)
            self._last_clock_ns = -(2**62)  # a loop restarts /clock (time jumps back)
            for m in self.reader.messages(self._pubs, start_ns=start_ns):
                if self._stop.is_set():
                    break
                if not fast:
                    due = sched.due_wall_s(m.t_ns)
                    self._wait_until(sched, due)
                    self.stats.lateness_s.append(max(0.0, time.monotonic() - due))
                self._publish_clock(m.t_ns, _CLOCK_MIN_STEP_NS)
                if m.topic in self._decompress:
                    self._pubs[m.topic].publish(_decompressed(self.reader.deserialize(m)))
                else:
                    self._pubs[m.topic].publish(self.reader.cdr(m))
                self.stats.published += 1
                last_ns = m.t_ns
            self.stats.loops += 1
            if last_ns is not None:
                self._publish_clock(last_ns)  # /clock ends exactly at the last message
            if not loop:
                break
            if on_loop is not None:
                on_loop(self.stats.loops)
        self.stats.wall_s = time.monotonic() - wall_start
        return self.stats


# --------------------------------------------------------------------------- pipeline


def pipeline_entries(names: Sequence[str]) -> list[tuple[str, str, str | None]]:
    """(name, module, params file or None) for ``--pipeline`` items ``NAME[=PARAMS.yaml]``."""
    from mario_tools.nodes import UnknownNodeError, node_module

    out = []
    for item in names:
        name, _, params = item.partition("=")
        try:
            module = node_module(name.strip())
        except UnknownNodeError as err:
            msg = f"--pipeline: {err.args[0]}"
            raise BagError(msg) from None
        if params and not Path(params).is_file():
            msg = f"--pipeline: parameter file {params!r} of node {name!r} does not exist"
            raise BagError(msg)
        out.append((name.strip(), module, params or None))
    return out


def with_default_configs(names: Sequence[str], bag_topics: set[str]) -> list[str]:
    """Bare names get the configuration a drive would use: ``vo`` the robot's
    ``mario_vo/config/vo.yaml``; ``fusion`` SVO + WO + IMU when the bag has the stereo pair
    (and VO runs) or VO odometry, WO + IMU otherwise."""
    from mario_tools.drive import default_fusion_config, fusion_config_path
    from mario_tools.launcher import PACKAGE_ROOT

    bare = [n.strip() for n in names]
    vo = "vo" in bare or "/vo/odom" in bag_topics
    stereo = vo and ("/vo/odom" in bag_topics or "/stereo/left/image_rect" in bag_topics)
    defaults = {"fusion": fusion_config_path(default_fusion_config(stereo)),
                "vo": PACKAGE_ROOT / "mario_vo" / "config" / "vo.yaml"}
    return [f"{n}={defaults[n]}" if n in defaults else n for n in bare]


class Pipeline:
    """The ``--pipeline`` nodes: through :mod:`mario_tools.launcher` (logs, parent-death
    signal, process groups) when it is there, else plain ``python -m`` subprocesses."""

    def __init__(self, names: Sequence[str]) -> None:
        self.entries = pipeline_entries(names)
        self.launcher: Any = None
        self.procs: list[subprocess.Popen[bytes]] = []
        self.log_dir: Path | None = None

    def start(self) -> None:
        """Start every node on sim time, in the current graph (domain, discovery range)."""
        if not self.entries:
            return
        try:
            from mario_tools.launcher import Launcher, LaunchError, LaunchSpec, NodeSpec
        except ImportError:
            self._start_plain()
            return
        import tempfile

        nodes = tuple(NodeSpec(key=name, node=name, params_file=Path(params) if params else None,
                               params={"use_sim_time": True})
                      for name, _, params in self.entries)
        discovery = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        try:
            spec = LaunchSpec(graph="replay", nodes=nodes, discovery=discovery,
                              use_sim_time=True)
            self.log_dir = Path(tempfile.mkdtemp(prefix="mario_replay_"))
            self.launcher = Launcher(spec, self.log_dir,
                                     domain_id=int(os.environ.get("ROS_DOMAIN_ID", "0")),
                                     echo=True, base_env=os.environ)
            self.launcher.start()
        except LaunchError as err:
            msg = f"--pipeline: {err}"
            raise BagError(msg) from None
        _log(f"started {', '.join(n for n, _, _ in self.entries)} (logs in {self.log_dir})")

    def _start_plain(self) -> None:
        for name, module, params in self.entries:
            cmd = [sys.executable, "-m", module, "--ros-args", "-p", "use_sim_time:=true"]
            if params:
                cmd += ["--params-file", params]
            self.procs.append(subprocess.Popen(cmd, env=dict(os.environ),
                                               start_new_session=True))
            _log(f"started {name} ({module}), pid {self.procs[-1].pid}")

    def stop(self, grace_s: float = 5.0) -> None:
        """SIGINT each node, then harder signals for what is still running."""
        if self.launcher is not None:
            self.launcher.shutdown(grace_s=grace_s)
            self.launcher = None
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + grace_s
        for p in self.procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)
        self.procs = []


# --------------------------------------------------------------------------- CLI body


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def run_replay(bag: str, rate: float = 1.0, topics: Sequence[str] | None = None,
               start_offset_s: float = 0.0, loop: bool = False, clock: bool = False,
               pipeline: Sequence[str] = (), record: str | None = None, delay_s: float = 1.0,
               ros_args: Sequence[str] = (), wait_for_subscribers: int = 0
               ) -> tuple[int, dict[str, Any]]:
    """Replay ``bag``; (exit status, summary). Bag errors are the caller's (BagError)."""
    reader = BagReader(bag)
    pipeline = with_default_configs(pipeline, set(reader.topics))
    nodes = Pipeline(pipeline)  # unknown nodes / missing params fail before anything starts
    for w in reader.warnings:
        _log(f"warning: {w}")
    nodes.start()
    sim = bool(record) or bool(pipeline)
    rclpy.init(args=["mario_replay", *ros_args])
    signal.signal(signal.SIGTERM, _raise_interrupt)
    overrides = [Parameter("use_sim_time", value=True)] if sim else []
    node = Node("mario_replay", parameter_overrides=overrides)
    if topics is None and pipeline:
        # the pipeline recomputes these: replaying the recorded ones too would mix old and new
        redone = {t for name in pipeline for t in _PIPELINE_OUTPUTS.get(name.split("=")[0], ())}
        topics = [t.name for t in reader.topics.values()
                  if t.known_type and t.count and t.name not in redone]
    replayer = Replayer(node, reader, topics, clock=clock or sim)
    recorder = None
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    status = 0
    try:
        if record:
            from mario_tools.bag.record_node import Recorder
            from mario_tools.bag.writer import BagWriter

            recorder = Recorder(node, BagWriter(record), None)
        spinner.start()
        _log(f"replaying {len(replayer.topics)} topics of {bag} at rate {rate}"
             f"{' with /clock' if replayer._clock_pub else ''}")
        if wait_for_subscribers and not replayer.wait_for_subscribers(wait_for_subscribers):
            _log(f"warning: fewer than {wait_for_subscribers} subscriber(s) after 30 s")
        replayer.prime_clock(start_offset_s)
        time.sleep(delay_s)  # let DDS discovery match the subscribers first
        replayer.prime_clock(start_offset_s)
        replayer.play(rate=rate, start_offset_s=start_offset_s, loop=loop)
        if record:
            time.sleep(1.0)  # let the pipeline's last outputs arrive
    except (KeyboardInterrupt, ExternalShutdownException):
        replayer.stop()
    except BagError as err:
        _log(str(err))
        status = 2
    finally:
        if recorder is not None:
            recorder.close()
        executor.shutdown(timeout_sec=2.0)
        if spinner.is_alive():
            spinner.join(timeout=2.0)  # never destroy the node under a spinning thread
        node.destroy_node()
        rclpy.try_shutdown()
        nodes.stop()
        reader.close()
    summary = replayer.stats.as_dict()
    _log(f"published {summary['published']} messages in {summary['wall_s']:.2f} s; "
         f"median lateness {summary['median_late_ms']:.2f} ms, "
         f"{summary['late_over_10ms']} over 10 ms")
    return status, summary


def main(args: list[str] | None = None) -> int:
    """``python -m mario_tools.bag.replay_node BAG ...`` — the options of ``mario replay``."""
    import argparse

    from mario_tools.bag.replay import add_arguments, run

    argv = list(sys.argv[1:] if args is None else args)
    ros_args: list[str] = []
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        argv, ros_args = argv[:i], argv[i:]
    parser = argparse.ArgumentParser(prog="replay_node")
    add_arguments(parser)
    ns = parser.parse_args(argv)
    ns.ros_args = ros_args
    return run(ns)


if __name__ == "__main__":
    sys.exit(main())
