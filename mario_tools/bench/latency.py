"""Command latency: wall time from a /cmd_vel to the wheel commands and to the wheels moving.

The graph is the one `mario launch sim` runs and the robot mirrors: the twin on the wall
clock (real_time_factor 1, its 50 Hz /clock), the base controller on sim time, no lockstep.
A probe node publishes /cmd_vel at a joystick's 20 Hz and, at random moments, steps it
between standstill and ``--speed`` straight ahead (no steering change, so nothing but the
graph's own delays sits between the step and the wheels). For each step it takes

- ``to_joint_commands_ms``: from the step's publish to the first /joint_commands whose
  mean wheel rate has gone half way to the new one (what reaches the motor controllers'
  driver: the base's wait for its control tick plus two DDS hops), and
- ``to_wheels_ms``: to the first /joint_states whose mean wheel velocity has gone a fifth
  of the way (the twin applies a command at its next 10 ms physics tick and reports the
  wheels at 50 Hz, so this adds up to 30 ms of sampling to the command's own path).

Both are measured for the base stepping only on its 50 Hz timer (``command_on_cmd_vel:
false``, the base's old default) and stepping on each new /cmd_vel as well (``true``).
Drives (`mario drive`) run in lockstep and have no such latency in sim time: the command
the route computes for a tick is the one the twin applies over that tick (docs/base.md).
"""

from __future__ import annotations

import argparse
import random
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mario_tools.output import emit, progress

#: The base's two ways to answer /cmd_vel (BaseParams.command_on_cmd_vel).
MODES = {"timer": False, "on_cmd_vel": True}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``mario bench latency``."""
    parser.add_argument("--steps", type=int, default=40,
                        help="command steps per mode (default 40)")
    parser.add_argument("--speed", type=float, default=0.3,
                        help="the step's forward speed, m/s (default 0.3)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the steps' timing")
    parser.add_argument("--modes", default=",".join(MODES),
                        help=f"comma-separated base modes to measure ({', '.join(MODES)})")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


@dataclass(frozen=True)
class Step:
    """One command step: when it was published (monotonic s) and the wheel rates around it."""

    published_s: float
    before_rad_s: float
    after_rad_s: float


def first_response_s(step: Step, t_s: NDArray[np.float64], value: NDArray[np.float64],
                     fraction: float, until_s: float) -> float | None:
    """Seconds from ``step`` to the first sample in (published, until) that has moved
    ``fraction`` of the way from the step's old value to its new one; None if none did."""
    span = step.after_rad_s - step.before_rad_s
    after = (t_s > step.published_s) & (t_s < until_s)
    moved = after & ((value - step.before_rad_s) * np.sign(span) >= fraction * abs(span))
    hits = np.flatnonzero(moved)
    return None if hits.size == 0 else float(t_s[hits[0]] - step.published_s)


def latency_stats(latencies_s: list[float | None]) -> dict[str, Any]:
    """Median, p95 and max in ms of the answered steps, and how many never answered."""
    got = np.array([x for x in latencies_s if x is not None]) * 1e3
    if got.size == 0:
        return {"n": 0, "missed": len(latencies_s)}
    return {"n": int(got.size), "missed": len(latencies_s) - int(got.size),
            "median_ms": float(np.median(got)), "p95_ms": float(np.percentile(got, 95)),
            "min_ms": float(got.min()), "max_ms": float(got.max())}


def measure(on_cmd_vel: bool, steps: int, speed_m_s: float, seed: int) -> dict[str, Any]:
    """Launch the sim graph with the base in one mode and time ``steps`` command steps."""
    from geometry_msgs.msg import Twist
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from mario_base.params import BaseParams
    from mario_tools.bench.graph import sim_graph

    rate_per_speed = 1.0 / BaseParams().wheel_radius_m  # straight ahead: φ̇ = v / r
    overrides = {"twin.world": "flat", "twin.real_time_factor": 1.0,
                 "twin.wait_for_commands_s": 30.0, "base.command_on_cmd_vel": on_cmd_vel}
    commands: list[tuple[float, float]] = []
    wheels: list[tuple[float, float]] = []
    rng = random.Random(seed)
    done: list[Step] = []
    with sim_graph("bench-latency", overrides, disable=["drift"]) as (launcher, node, executor):
        node.create_subscription(
            JointState, "/joint_commands",
            lambda m: commands.append((time.monotonic(), float(np.mean(m.velocity[4:8])))),
            QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
        node.create_subscription(
            JointState, "/joint_states",
            lambda m: wheels.append((time.monotonic(), float(np.mean(m.velocity[4:8])))),
            qos_profile_sensor_data)
        pub = node.create_publisher(Twist, "/cmd_vel", QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE))

        def hold(vx: float, seconds: float) -> None:
            """Publish ``vx`` at 20 Hz for ``seconds`` (wall), spinning the probe in between."""
            msg = Twist()
            msg.linear.x = vx
            end = time.monotonic() + seconds
            next_pub = time.monotonic()
            while time.monotonic() < end:
                if time.monotonic() >= next_pub:
                    pub.publish(msg)
                    next_pub += 0.05
                executor.spin_once(timeout_sec=max(0.0, min(next_pub, end) - time.monotonic()))

        launcher.start()
        deadline = time.monotonic() + 90.0
        while time.monotonic() < deadline and (len(wheels) < 20 or not commands):
            hold(0.0, 0.1)  # the twin holds sim time until the base's publisher is up
        if len(wheels) < 20:
            msg = "bench latency: the twin's /joint_states did not start within 90 s"
            raise SystemExit(msg)
        hold(0.0, 1.0)
        for k in range(steps):
            v_before, v_after = (0.0, speed_m_s) if k % 2 == 0 else (speed_m_s, 0.0)
            # a random phase against the 50 Hz clock and the base's timer
            hold(v_before, 0.7 + rng.random() * 0.05)
            step = Twist()
            step.linear.x = v_after
            t_pub = time.monotonic()
            pub.publish(step)
            done.append(Step(t_pub, v_before * rate_per_speed, v_after * rate_per_speed))
        hold(speed_m_s if steps % 2 else 0.0, 0.7)  # the last step's answers
    tc, vc = (np.array(a) for a in zip(*commands, strict=True))
    tw, vw = (np.array(a) for a in zip(*wheels, strict=True))
    ends = [s.published_s for s in done[1:]] + [float("inf")]
    to_cmd = [first_response_s(s, tc, vc, 0.5, e) for s, e in zip(done, ends, strict=True)]
    to_wheels = [first_response_s(s, tw, vw, 0.2, e) for s, e in zip(done, ends, strict=True)]
    return {"to_joint_commands": latency_stats(to_cmd), "to_wheels": latency_stats(to_wheels),
            "per_step_ms": [[None if x is None else round(x * 1e3, 2) for x in pair]
                            for pair in zip(to_cmd, to_wheels, strict=True)]}


def run(args: argparse.Namespace) -> int:
    """Measure each mode and print."""
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    bad = [m for m in modes if m not in MODES]
    if bad or not modes:
        msg = f"bench latency: unknown modes {bad}; choose from {list(MODES)}"
        raise SystemExit(msg)
    result: dict[str, Any] = {"steps": args.steps, "speed_m_s": args.speed}
    for mode in modes:
        progress(f"bench latency: base command_on_cmd_vel {MODES[mode]}, {args.steps} steps")
        result[mode] = measure(MODES[mode], args.steps, args.speed, args.seed)
    emit(result, args.json)
    return 0
