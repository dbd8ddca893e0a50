"""The recorder on an rclpy node: raw subscriptions written to a :class:`BagWriter`.

:func:`attach_recorder` adds the recording to an existing node (``mario drive --record``
uses it); :func:`main` is the standalone node (``mario record``,
``python -m mario_tools.bag.record_node``). Messages are stamped with the node clock at
receipt (sim time under ``use_sim_time``), as ``ros2 bag record`` does.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter

from mario_tools.bag.errors import BagError
from mario_tools.bag.qos import default_reliability, qos_profile
from mario_tools.bag.ros_conversions import message_class, subscription_qos
from mario_tools.bag.writer import BagWriter

#: Topics never recorded when discovering everything (rosbag2 records them only on request).
_SKIP_BY_DEFAULT = frozenset({"/rosout", "/parameter_events"})
#: Subscription queue depth: deep, so bursts (replay at --rate 10) queue instead of drop.
DEFAULT_DEPTH = 1000
#: Large messages queue less deep: 1000 VGA frames would hold ~1 GB.
_HEAVY_TYPES = frozenset({"sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage",
                          "sensor_msgs/msg/PointCloud2"})
_HEAVY_DEPTH = 50
#: Seconds between topic discovery passes.
DEFAULT_DISCOVERY_PERIOD_S = 0.5


def _log(text: str) -> None:
    print(f"mario record: {text}", file=sys.stderr, flush=True)


class Recorder:
    """Subscriptions on ``node`` writing into ``writer``; :meth:`close` ends the bag.

    ``topics``: name -> type ('sensor_msgs/msg/Imu'); a type of ``None`` is taken from
    the graph. ``topics=None`` records every topic found (re-discovered every
    ``discovery_period_s``). Thread-safe (one lock around the writer).
    """

    def __init__(self, node: Node, writer: BagWriter, topics: dict[str, str | None] | None,
                 discovery_period_s: float = DEFAULT_DISCOVERY_PERIOD_S,
                 exclude: Sequence[str] = (), depth: int = DEFAULT_DEPTH) -> None:
        self.node = node
        self.depth = depth
        self.writer = writer
        self._wanted = None if topics is None else dict(topics)
        self._exclude = set(exclude) | (_SKIP_BY_DEFAULT if topics is None else set())
        self._lock = threading.Lock()
        self._subs: dict[str, Any] = {}
        self._closed = False
        self.received = 0
        self.errors: list[str] = []
        if self._wanted:
            for name, msgtype in self._wanted.items():
                if msgtype:
                    self._subscribe(name, msgtype)
        self._timer = node.create_timer(discovery_period_s, self._discover)
        self._discover()

    @property
    def topics(self) -> list[str]:
        """Topics subscribed so far."""
        return sorted(self._subs)

    def _discover(self) -> None:
        if self._closed:
            return
        try:
            graph = self.node.get_topic_names_and_types()
        except Exception:  # the context is shutting down
            return
        for name, types in graph:
            if name in self._subs or name in self._exclude or not types:
                continue
            if self._wanted is not None and name not in self._wanted:
                continue
            self._subscribe(name, types[0], refresh_qos=True)

    def _subscribe(self, name: str, msgtype: str, refresh_qos: bool = False) -> None:
        try:
            cls = message_class(msgtype)
        except BagError as err:
            if name not in self.errors:
                self.errors.append(name)
                _log(f"not recording {name}: {err}")
            return
        default = default_reliability(name, msgtype)
        endpoints = self.node.get_publishers_info_by_topic(name)
        depth = min(self.depth, _HEAVY_DEPTH) if msgtype in _HEAVY_TYPES else self.depth
        profile, reliability = subscription_qos(endpoints, default, depth)
        with self._lock:
            try:
                self.writer.add_topic(name, msgtype, qos=qos_profile(reliability))
            except BagError as err:
                _log(f"not recording {name}: {err}")
                self.errors.append(name)
                return

        def on_message(data: bytes, _name: str = name) -> None:
            t_ns = self.node.get_clock().now().nanoseconds
            with self._lock:
                if self._closed:
                    return
                self.writer.write(_name, t_ns, data)
                self.received += 1

        self._subs[name] = self.node.create_subscription(cls, name, on_message, profile,
                                                         raw=True)
        _log(f"subscribed {name} [{msgtype}, {reliability}]")

    def close(self) -> None:
        """Stop the subscriptions and close the bag (metadata.yaml); idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        try:
            self._timer.cancel()
            self.node.destroy_timer(self._timer)
            for sub in self._subs.values():
                self.node.destroy_subscription(sub)
        except Exception:  # the node may be gone already at shutdown
            pass
        with self._lock:
            self.writer.close()


def attach_recorder(node: Node, writer: BagWriter, topics: dict[str, str] | None = None
                    ) -> Recorder:
    """Record ``topics`` (name -> type; None = every topic, discovered) from ``node``."""
    return Recorder(node, writer, dict(topics) if topics is not None else None)


# --------------------------------------------------------------------------- standalone


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def run_recorder(out: str, topics: list[str], record_all: bool, storage: str = "mcap",
                 max_bag_size: int | None = None, max_bag_duration_s: float | None = None,
                 compress_images: bool = False, use_sim_time: bool = False,
                 duration_s: float | None = None, ros_args: list[str] | None = None) -> int:
    """Record until Ctrl-C / SIGTERM (or ``duration_s``); the exit status."""
    if not topics and not record_all:
        _log("name topics to record, or --all")
        return 2
    try:
        writer = BagWriter(out, storage=storage,  # type: ignore[arg-type]
                           max_bag_size_bytes=max_bag_size,
                           max_bag_duration_s=max_bag_duration_s,
                           compress_images=compress_images)
    except BagError as err:
        _log(str(err))
        return 2
    rclpy.init(args=["mario_record", *(ros_args or [])])
    signal.signal(signal.SIGTERM, _raise_interrupt)
    overrides = [Parameter("use_sim_time", value=True)] if use_sim_time else []
    node = Node("mario_record", parameter_overrides=overrides)
    recorder = Recorder(node, writer, None if record_all else dict.fromkeys(topics))
    _log(f"recording {'all topics' if record_all else ', '.join(topics)} into {out}")
    deadline = None if duration_s is None else time.monotonic() + duration_s
    try:
        while rclpy.ok() and (deadline is None or time.monotonic() < deadline):
            rclpy.spin_once(node, timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:  # the signal handler shut the context down mid-wait (rclpy's race)
        if node.context.ok():
            raise
    finally:
        recorder.close()
        node.destroy_node()
        rclpy.try_shutdown()
        _log(f"wrote {out} ({recorder.received} messages)")
    return 0


def main(args: list[str] | None = None) -> int:
    """``python -m mario_tools.bag.record_node`` — the same options as ``mario record``."""
    import argparse

    from mario_tools.bag.record import add_arguments, run

    argv = list(sys.argv[1:] if args is None else args)
    ros_args: list[str] = []
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        argv, ros_args = argv[:i], argv[i:]
    parser = argparse.ArgumentParser(prog="record_node")
    add_arguments(parser)
    ns = parser.parse_args(argv)
    ns.ros_args = ros_args
    return run(ns)


if __name__ == "__main__":
    sys.exit(main())
