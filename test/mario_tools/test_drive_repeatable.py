"""Two same-seed drives give the same figures (issue: within 0.1 % without a camera).

The lockstep of docs/sim.md makes every node compute each tick from that tick's inputs,
whatever the scheduling; the pure parts of the rule are checked here, the end result by
two real drives on two DDS domains at once (a busy machine is the case that matters).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from mario_sim.errors import SimConfigError
from mario_sim.twin_node import lockstep_waiting_for, parse_lockstep_topics, parse_topic_counts

#: figures that are wall-clock measurements, not outcomes of the drive
_WALL = {"sim_rtf", "vo_ms_per_frame"}


def flatten(result: dict, prefix: str = "") -> dict[str, float]:
    """Every numeric figure of a drive's JSON as {dotted.key: value}."""
    out: dict[str, float] = {}
    for key, value in result.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, name + "."))
        elif isinstance(value, int | float) and not isinstance(value, bool):
            out[name] = float(value)
    return out


def test_stamped_streams_hold_until_they_answer_the_current_tick():
    leads = parse_lockstep_topics(["/joint_commands:0.01", "/route/cmd_vel_stamped:0.01",
                                   "/wheel/odom:0"])
    # the base's answer to the 1.00 s tick is stamped 1.00: go on; still 0.99: wait
    assert lockstep_waiting_for(1.00, {"/joint_commands": 1.00, "/route/cmd_vel_stamped": 1.0,
                                       "/wheel/odom": 0.5}, leads) == []
    assert lockstep_waiting_for(1.00, {"/joint_commands": 0.99, "/route/cmd_vel_stamped": 1.0,
                                       "/wheel/odom": 0.5}, leads) == ["/joint_commands"]
    # stamps converted from nanoseconds sit a hair off the tick: still "this tick"
    assert lockstep_waiting_for(0.03, {"/joint_commands": 0.029999999999, "/wheel/odom": None,
                                       "/route/cmd_vel_stamped": None}, leads) == []
    with pytest.raises(SimConfigError, match="lead 0"):
        parse_lockstep_topics(["/joint_commands:0"])  # nothing answers it before /clock
    assert parse_topic_counts(["/imu/data:2"]) == {"/imu/data": 2}
    with pytest.raises(SimConfigError, match="/TOPIC:COUNT"):
        parse_topic_counts(["imu:two"])


def test_spread_gives_median_min_max_beside_each_figure():
    from mario_tools.drive_metrics import spread

    runs = [{"route": "mixed", "distance_m": d, "vo": {"rmse_2d_m": v}, "tracking":
             {"vx_pct": 1.0, "vy_pct": None}} for d, v in ((20.0, 0.3), (21.0, 0.1), (19.0, 0.2))]
    out = spread(runs)
    assert out["route"] == "mixed"
    assert out["distance_m"] == {"median": 20.0, "min": 19.0, "max": 21.0}
    assert out["vo"]["rmse_2d_m"] == {"median": 0.2, "min": 0.1, "max": 0.3}
    assert out["tracking"]["vy_pct"] is None
    assert spread([{"fused": None}, {"fused": {"max_m": 2.0}}])["fused"]["max_m"]["max"] == 2.0


@pytest.mark.slow
@pytest.mark.timeout(600)  # two drives: 170 s on the 21 Dec CI machine, close to the 300 s
def test_two_same_seed_drives_agree_to_a_tenth_of_a_percent():
    """`mario drive --repeat 2 --same-seed --json`: min and max of every figure agree."""
    proc = subprocess.run([sys.executable, "-m", "mario_tools.cli", "drive", "--route",
                           "crab-square:0.75", "--seed", "3", "--repeat", "2", "--same-seed",
                           "--json", "--no-report"], capture_output=True, text=True,
                          timeout=560, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads(proc.stdout)
    assert summary["runs"] == 2 and summary["seeds"] == [3, 3]
    assert proc.stderr.count("mario drive: run ") == 2  # a progress line per run
    lapses = [r.get("lockstep_lapses") for r in summary["each"]]
    assert not any(lapses), (
        f"lockstep lapsed {lapses}: a node missed ticks for 10 s wall (a starved machine), "
        "so the two runs' figures are not comparable")
    a, b = (flatten(r) for r in summary["each"])
    assert a.keys() == b.keys()
    figures = [k for k in a if k.split(".")[0] not in _WALL]
    assert {"distance_m", "wheel_odom.rmse_2d_m", "fused.rmse_2d_m", "tracking.vy_pct"} <= set(
        figures)
    off = {k: (a[k], b[k]) for k in figures
           if not math.isclose(a[k], b[k], rel_tol=1e-3, abs_tol=1e-9)}
    assert not off, f"same seed, different figures: {off}"
    med = summary["wheel_odom"]["rmse_2d_m"]
    assert med["min"] <= med["median"] <= med["max"]


def test_joint_figures_from_sent_and_measured_samples():
    from mario_tools.drive_metrics import joint_figures

    t = np.arange(0.0, 1.0, 0.01)
    steer = np.where(t < 0.5, 0.0, 6.0 * (t - 0.5))          # 6 rad/s ramp from 0.5 s
    wheel = np.where(t < 0.2, 0.0, 2.0)                       # driving from 0.2 s
    wheel2 = np.where((t > 0.6) & (t < 0.7), 0.3, wheel)      # wheel 2 slows while it crosses
    joints = np.column_stack([t, steer, steer, steer, steer, wheel, wheel2, wheel, wheel])
    fig = joint_figures(joints, "measured", 0.1, 0.9)
    assert fig["max_measured_steer_rate_rad_s"] == pytest.approx(6.0)
    assert fig["min_measured_wheel_speed_rad_s"] == pytest.approx(0.3)
    assert joint_figures(joints[:1], "sent", 0.0, 1.0) == {}
