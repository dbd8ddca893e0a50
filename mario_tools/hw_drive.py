"""``mario drive --driver hw-fake``: a route driven by the hardware graph on emulated devices.

Starts ``launch_files/robot_fake.yaml`` (the robot's graph: hw, joy, teleop, base, fusion,
with every serial device and the pad emulated on ptys) with the route follower on wheel
odometry and a recorder of /joint_commands and /joint_states; when the route is done it
reports what reached the devices (mario_hw.fake_devices' state.json) and how well
/joint_states followed /joint_commands, from the recorded bag. No ground truth exists on
a robot, so no drift figures: this shows the bytes' round trip, not the localisation.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import shutil
import statistics
import tempfile
import time
from bisect import bisect_right
from pathlib import Path
from typing import Any

from mario_tools.output import emit, progress

#: candidate lags between a command and the state that shows it (transport, servo travel)
_LAGS_S = tuple(k * 0.02 for k in range(11))


def run_hw_fake(args: argparse.Namespace) -> int:
    """Drive ``args.route`` at ``args.speed`` on the emulated robot; figures as JSON or text."""
    from mario_tools import launcher as lch

    log_dir = Path(args.log_dir) if args.log_dir else Path(tempfile.mkdtemp(prefix="mario-hw-"))
    overrides: dict[str, Any] = {"route.route": args.route, "route.speed_m_s": float(args.speed)}
    try:
        overrides.update(lch.parse_set(item) for item in getattr(args, "sets", []))
        spec = lch.LaunchSpec.from_yaml(lch.resolve_launch_file("robot_fake"), overrides,
                                        enable=["route", "recorder"])
    except lch.LaunchError as err:
        progress(f"mario drive: {err}; nothing started")
        return 2
    progress(f"mario drive: {args.route} at {args.speed} m/s on the emulated robot "
             f"(hw + fake devices); logs in {log_dir}")
    launcher = lch.Launcher(spec, log_dir)
    wall0 = time.monotonic()
    done = None
    try:
        launcher.start()
        limit = args.timeout or 120.0 + 10.0 * _route_length(args.route) / max(args.speed, 0.05)
        done = launcher.wait_any_required(timeout_s=limit)
        wall_s = time.monotonic() - wall0
    finally:
        launcher.shutdown()
    result = summarise_hw_drive(log_dir)
    result.update(route=args.route, driver="hw-fake", wall_s=round(wall_s, 1),
                  route_done=done is not None and done[1] == 0)
    emit(result, args.json, _human)
    ok = result["route_done"] and result.get("devices_reached", False)
    if not args.log_dir and ok:
        shutil.rmtree(log_dir, ignore_errors=True)
    return 0 if ok else 1


def _route_length(route: str) -> float:
    try:
        from mario_teleop.routes import parse_route

        return float(getattr(parse_route(route), "distance_m", 20.0))
    except Exception:  # the route node reports a bad route itself
        return 20.0


def summarise_hw_drive(log_dir: Path) -> dict[str, Any]:
    """What the devices were told (state.json) and the command → state tracking (the bag)."""
    out: dict[str, Any] = {"log_dir": str(log_dir)}
    state_path = log_dir / "fake-devices" / "state.json"
    if state_path.is_file():
        state = json.loads(state_path.read_text())
        servos = state["servos"]["servos"]
        ctrls = state["motors"]["controllers"]
        out["devices"] = {
            "servo_jogs": {i: s["jogs"] for i, s in servos.items()},
            "servo_torque_after_shutdown": {i: s["torque"] for i, s in servos.items()},
            "speed_commands": {a: c["speed_commands"] for a, c in ctrls.items()},
            "encoder_counts": {a: c["encoder_counts"] for a, c in ctrls.items()},
            "speed_after_shutdown_counts_s": {a: c["command_counts_s"] for a, c in ctrls.items()},
            "imu_lines": state["imu"]["lines"],
        }
        out["devices_reached"] = (all(s["jogs"] > 0 for s in servos.values())
                                  and all(c["speed_commands"] > 0 for c in ctrls.values())
                                  and any(e != 0 for c in ctrls.values()
                                          for e in c["encoder_counts"]))
    bag = log_dir / "drive-bag"
    if bag.is_dir():
        out.update(tracking_from_bag(bag))
    return out


def tracking_from_bag(bag: Path) -> dict[str, Any]:
    """Steering and wheel-rate tracking of /joint_states against /joint_commands."""
    from mario_tools.bag.reader import BagReader

    cmds: list[tuple[float, list[float], list[float]]] = []
    states: list[tuple[float, list[float], list[float]]] = []
    odom: list[tuple[float, float]] = []
    with BagReader(bag) as reader:
        for m, msg in reader.decoded(["/joint_commands", "/joint_states", "/wheel/odom"]):
            t = m.t_ns * 1e-9
            if m.topic == "/wheel/odom":
                p = msg.pose.pose.position
                odom.append((p.x, p.y))
                continue
            index = {n: k for k, n in enumerate(msg.name)}
            steer = [float(msg.position[index[f"servo{i}"]]) for i in range(1, 5)]
            wheel = [float(msg.velocity[index[f"motor{i}"]]) for i in range(1, 5)]
            (cmds if m.topic == "/joint_commands" else states).append((t, steer, wheel))
    out: dict[str, Any] = {"joint_commands": len(cmds), "joint_states": len(states)}
    if len(states) > 1:
        span = states[-1][0] - states[0][0]
        out["joint_states_rate_hz"] = round((len(states) - 1) / span, 1) if span > 0 else None
    if odom:
        out["wheel_odom_distance_m"] = round(sum(
            math.dist(a, b) for a, b in itertools.pairwise(odom)), 2)
    times = [c[0] for c in cmds]
    best: tuple[float, float, list[float], list[float]] | None = None
    best_steer: tuple[float, list[float]] | None = None
    for lag_s in _LAGS_S:  # the lag at which the states match the commands best
        steer_err, wheel_err = _errors(cmds, times, states, lag_s)
        if wheel_err and (best is None or statistics.median(wheel_err) < best[0]):
            best = (statistics.median(wheel_err), lag_s, steer_err, wheel_err)
        if steer_err and (best_steer is None or statistics.median(steer_err) < best_steer[0]):
            best_steer = (statistics.median(steer_err), steer_err)
    if best is not None and best_steer is not None:
        _, lag_s, _, wheel_err = best
        out["command_to_state_lag_s"] = lag_s
        out["steer_error_rad"] = _stats(best_steer[1])
        out["wheel_rate_error_rad_s"] = _stats(wheel_err)
    if cmds and states:
        # at rest after the route (the same steering command for the last 0.5 s): the
        # steering sits where it was told to be
        t_end, end_steer, _ = states[-1]
        recent = [c for c in cmds if t_end - 0.5 <= c[0] <= t_end]
        if recent and all(c[1] == recent[0][1] for c in recent):
            out["final_steer_error_rad"] = round(max(
                abs(a - b) for a, b in zip(end_steer, recent[0][1], strict=True)), 4)
    return out


def _errors(cmds: list, times: list[float], states: list, lag_s: float,
            ) -> tuple[list[float], list[float]]:
    steer_err: list[float] = []
    wheel_err: list[float] = []
    for t, steer, wheel in states:
        k = bisect_right(times, t - lag_s) - 1
        if k < 0:
            continue
        _, c_steer, c_wheel = cmds[k]
        steer_err += [abs(a - b) for a, b in zip(steer, c_steer, strict=True)]
        wheel_err += [abs(a - b) for a, b in zip(wheel, c_wheel, strict=True) if abs(b) > 0.5]
    return steer_err, wheel_err


def _stats(values: list[float]) -> dict[str, float]:
    return {"median": round(statistics.median(values), 4),
            "p95": round(sorted(values)[int(0.95 * len(values))], 4)}


def _human(r: dict[str, Any]) -> str:
    lines = [f"MARIO (emulated hardware) drove {r['route']}: route done {r['route_done']}, "
             f"{r.get('wheel_odom_distance_m', float('nan'))} m of wheel odometry in "
             f"{r['wall_s']} s"]
    if "devices" in r:
        d = r["devices"]
        lines.append(f"  devices reached: {r['devices_reached']} (S_JOG per servo "
                     f"{d['servo_jogs']}, speed commands {d['speed_commands']})")
        lines.append(f"  after shutdown: torque {d['servo_torque_after_shutdown']}, speeds "
                     f"{d['speed_after_shutdown_counts_s']}")
    if "steer_error_rad" in r:
        lines.append(f"  /joint_states vs /joint_commands {r['command_to_state_lag_s']:.2f} s "
                     f"earlier: steering "
                     f"median {r['steer_error_rad']['median']} rad, wheel rate median "
                     f"{r.get('wheel_rate_error_rad_s', {}).get('median')} rad/s; "
                     f"/joint_states at {r.get('joint_states_rate_hz')} Hz")
    return "\n".join(lines)
