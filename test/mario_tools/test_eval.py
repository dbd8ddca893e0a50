"""mario eval on a synthetic bag written in tmp_path; numbers checked against hand values."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from mario_tools import report
from mario_tools.bag.writer import BagWriter
from mario_tools.evaluate import EvalError, score, trajectories_from_bag
from mario_tools.metrics import Trajectory

TS = get_typestore(Stores.ROS2_JAZZY)


def _odom(t_s: float, x: float, y: float, z: float) -> bytes:
    T = TS.types
    sec = int(t_s)
    stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=round((t_s - sec) * 1e9))
    header = T["std_msgs/msg/Header"](stamp=stamp, frame_id="odom")
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=x, y=y, z=z),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
    twist = T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0,
                                                                               z=0.0),
                                         angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0,
                                                                                z=0.0))
    msg = T["nav_msgs/msg/Odometry"](
        header=header, child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))
    return bytes(TS.serialize_cdr(msg, "nav_msgs/msg/Odometry"))


def _synthetic_bag(path: Path) -> None:
    """Ground truth: x = t m for t in 0..10 s at 10 Hz (a 10 m straight line).

    /wheel/odom at 20 Hz, offset (0, 0.3, 0.4) m: 2-D error 0.3 m, 3-D 0.5 m everywhere.
    /vo/odom at 10 Hz, 10 % long: x = 1.1 t, error 0.1 t.
    """
    msgs = []
    for k in range(101):
        t = 100.0 + 0.1 * k
        msgs.append((t, "/ground_truth/odom", _odom(t, 0.1 * k, 0.0, 0.0)))
        msgs.append((t, "/vo/odom", _odom(t, 1.1 * 0.1 * k, 0.0, 0.0)))
    for k in range(201):
        t = 100.0 + 0.05 * k
        msgs.append((t, "/wheel/odom", _odom(t, 0.05 * k, 0.3, 0.4)))
    with BagWriter(path) as w:
        for topic in ("/ground_truth/odom", "/wheel/odom", "/vo/odom"):
            w.add_topic(topic, "nav_msgs/msg/Odometry")
        for t, topic, data in sorted(msgs, key=lambda m: (m[0], m[1])):
            w.write(topic, round(t * 1e9) + 1000, data)


def test_eval_cli_writes_table_json_plots_with_hand_values(tmp_path: Path) -> None:
    bag = tmp_path / "drive"
    _synthetic_bag(bag)
    out = tmp_path / "report"
    res = subprocess.run([sys.executable, "-m", "mario_tools.cli", "eval", str(bag),
                          "--report", str(out), "--json"], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    r = json.loads(res.stdout)
    assert r["distance_m"] == pytest.approx(10.0)
    assert r["duration_s"] == pytest.approx(10.0)
    wo = r["wheel_odom"]
    assert wo["rmse_2d_m"] == pytest.approx(0.3)
    assert wo["rmse_3d_m"] == pytest.approx(0.5)
    assert wo["err_2d_pct"] == pytest.approx(3.0)      # 0.3 m / 10 m
    assert wo["err_3d_pct"] == pytest.approx(5.0)
    assert wo["max_m"] == pytest.approx(0.5)
    assert wo["ate_m"] == pytest.approx(0.5)
    assert wo["ate_aligned_m"] == pytest.approx(0.0, abs=1e-6)  # a pure translation
    assert wo["rpe_trans_m"] == pytest.approx(0.0, abs=1e-6)
    vo = r["vo"]
    # error 0.1 t at t = 0, 0.1 .. 10: RMSE = 0.1 sqrt(mean t²), mean t² = 0.01·Σk²/101
    mean_t2 = 0.01 * sum(k * k for k in range(101)) / 101
    assert vo["rmse_2d_m"] == pytest.approx(0.1 * math.sqrt(mean_t2))  # 0.5817 m
    assert vo["max_m"] == pytest.approx(1.0)
    assert vo["rpe_trans_m"] == pytest.approx(0.1, rel=1e-6)  # 1 s pairs: 1.1 m vs 1 m
    assert 10.0 < vo["kitti_trans_pct"] < 11.5            # 10 % plus the segment overshoot
    for name in ("report.md", "metrics.json", "ground_truth.tum", "wheel_odom.tum", "vo.tum",
                 "trajectory_2d.png", "trajectory_3d.png", "errors.png",
                 "drift_over_distance.png"):
        assert (out / name).stat().st_size > 0, name
    md = (out / "report.md").read_text()
    assert "| wheel_odom | 0.300 | 3.00 | 0.500 | 5.00 | 0.500 |" in md
    assert (out / "trajectory_2d.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    tum = np.loadtxt(out / "wheel_odom.tum")
    assert tum.shape == (201, 8)
    np.testing.assert_allclose(tum[1], [100.05, 0.05, 0.3, 0.4, 0, 0, 0, 1], atol=1e-9)


def test_eval_without_ground_truth_is_a_clear_error(tmp_path: Path) -> None:
    bag = tmp_path / "nogt"
    with BagWriter(bag) as w:
        w.add_topic("/wheel/odom", "nav_msgs/msg/Odometry")
        w.write("/wheel/odom", 10**9, _odom(1.0, 0, 0, 0))
    with pytest.raises(EvalError, match=r"no ground truth.*/wheel/odom"):
        trajectories_from_bag(bag)
    res = subprocess.run([sys.executable, "-m", "mario_tools.cli", "eval", str(bag)],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "no ground truth" in res.stderr
    assert "Traceback" not in res.stderr


def test_score_uses_only_the_overlap() -> None:
    gt = Trajectory.from_positions(np.arange(11.0), np.column_stack(
        [np.arange(11.0), np.zeros(11), np.zeros(11)]))
    # estimate runs past the end of the ground truth; those samples are ignored
    est = Trajectory.from_positions(np.arange(5.0, 20.0), np.column_stack(
        [np.arange(5.0, 20.0), np.ones(15), np.zeros(15)]))
    s = score(gt, est)
    assert s["samples"] == 6
    assert s["rmse_2d_m"] == pytest.approx(1.0)
    assert s["distance_m"] == pytest.approx(5.0)
    assert s["err_2d_pct"] == pytest.approx(20.0)


def test_write_report_reusable_with_extra_plot(tmp_path: Path) -> None:
    t = np.linspace(0, 10, 50)
    gt = Trajectory.from_positions(t, np.column_stack([np.cos(t), np.sin(t), 0 * t]))
    est = Trajectory.from_positions(t, np.column_stack([np.cos(t), np.sin(t), 0 * t + 0.1]))
    res = report.write_report(tmp_path / "r", gt, {"fused": est},
                              extra_plots={"speed": lambda fig: fig.gca().plot(t, t)})
    assert res["fused"]["rmse_3d_m"] == pytest.approx(0.1)
    assert res["fused"]["rmse_2d_m"] == pytest.approx(0.0, abs=1e-12)
    assert (tmp_path / "r" / "speed.png").exists()
    assert "![speed](speed.png)" in (tmp_path / "r" / "report.md").read_text()
    back = report.read_tum(tmp_path / "r" / "fused.tum")
    np.testing.assert_allclose(back.xyz, est.xyz, atol=1e-9)


def test_gps_fixes_come_out_of_a_bag_as_the_drive_monitor_keeps_them(tmp_path: Path) -> None:
    """t (header stamp, not the receive time), NavSatStatus status, east variance."""
    from mario_tools.evaluate import gps_fixes_from_bag

    T = TS.types
    bag = tmp_path / "fixes"
    sent = [(12.5, 2, 0.0004), (13.0, -1, 1e6), (13.5, 0, 4.0)]  # RTK-like, no fix, single
    with BagWriter(bag) as w:
        w.add_topic("/gps/fix", "sensor_msgs/msg/NavSatFix")
        for t, status, var in sent:
            stamp = T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=round((t % 1) * 1e9))
            cov = np.zeros(9)
            cov[[0, 4, 8]] = var, 2 * var, 3 * var
            msg = T["sensor_msgs/msg/NavSatFix"](
                header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="gps"),
                status=T["sensor_msgs/msg/NavSatStatus"](status=status, service=1),
                latitude=45.0, longitude=7.0, altitude=200.0, position_covariance=cov,
                position_covariance_type=2)
            w.write("/gps/fix", round((t + 0.3) * 1e9),
                    bytes(TS.serialize_cdr(msg, "sensor_msgs/msg/NavSatFix")))
    np.testing.assert_allclose(gps_fixes_from_bag(bag), np.array(sent, dtype=float))
