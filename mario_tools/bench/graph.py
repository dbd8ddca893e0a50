"""The `mario launch sim` graph with a probe node on its domain, for benches that time it."""

from __future__ import annotations

import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import Any


@contextmanager
def sim_graph(name: str, overrides: dict[str, Any], *, enable: Iterable[str] = (),
              disable: Iterable[str] = ()) -> Iterator[tuple[Any, Any, Any]]:
    """Yield (launcher, probe node, executor) for the sim graph with ``overrides``.

    The graph is not started: make the probe's subscriptions, then ``launcher.start()``.
    On exit the graph is stopped and rclpy shut down.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from mario_tools import launcher as lch
    from mario_tools.ros_env import apply_to_current_process

    spec = lch.LaunchSpec.from_yaml(lch.resolve_launch_file("sim"), overrides,
                                    enable=enable, disable=disable)
    launcher = lch.Launcher(spec, tempfile.mkdtemp(prefix=f"mario-{name}-"))
    apply_to_current_process(launcher.domain_id, spec.discovery)
    rclpy.init()
    node = rclpy.create_node(name.replace("-", "_"))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        yield launcher, node, executor
    finally:
        launcher.shutdown()
        node.destroy_node()
        rclpy.shutdown()
