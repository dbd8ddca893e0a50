"""`mario drive` end to end: real twin, base controller and route follower processes over DDS."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import yaml

from mario_tools.drive import fusion_config_path
from mario_tools.launcher import read_params_file

pytestmark = pytest.mark.slow


@pytest.mark.timeout(900)  # 280 s was too short on a slow CI machine (21 Dec)
def test_short_camera_drive_reports_the_issue_figures(tmp_path):
    """The CI drive: 12 m at 5 Hz VGA through VO and fusion (the issue's short drive), with
    the report's plots. One drive for the wheel-odometry, tracking, VO and fusion figures
    (a separate camera-off rectangle drive added three minutes to CI for the same figures)."""
    report = tmp_path / "report"
    proc = subprocess.run(
        [sys.executable, "-m", "mario_tools.cli", "drive", "--route", "rectangle:4x2",
         "--speed", "0.5", "--camera", "vga", "--camera-rate", "5", "--timeout", "780",
         "--json", "--report", str(report), "--log-dir", str(tmp_path / "logs")],
        capture_output=True, text=True, timeout=840, check=False)  # < the test's 900 s
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = [line for line in proc.stdout.splitlines() if line.strip()]
    assert len(lines) == 1, "--json prints exactly one object on stdout"
    result = json.loads(lines[0])
    # the perimeter of a 4 x 2 m rectangle is 12 m (issue floor: within 5 %)
    assert result["distance_m"] == pytest.approx(12.0, rel=0.05)
    for key in ("duration_s", "sim_rtf", "wheel_odom", "tracking"):
        assert key in result
    for key in ("wheel_odom", "vo", "fused"):
        assert set(result[key]) >= {"rmse_2d_m", "rmse_3d_m", "err_2d_pct", "err_3d_pct",
                                    "max_m"}
    assert result["wheel_odom"]["err_2d_pct"] < 3.0
    assert result["tracking"]["vx_pct"] < 10.0
    # the issue's floor is 2 % on long drives; a 12 m drive at 5 Hz is well inside it
    assert result["vo"]["err_2d_pct"] < 2.0
    assert result["vo_frames"]["failed"] <= 2
    assert result["vo_frames"]["total"] == result["vo_frames"]["pairs_rendered"] > 50
    assert result["vo_ms_per_frame"]["median"] > 0
    for name in ("trajectory.png", "tracking.png", "stereo_ideal.png"):
        assert (report / name).stat().st_size > 10_000  # a real plot, not an empty canvas
    assert json.loads((report / "drive.json").read_text())["distance_m"] == pytest.approx(
        result["distance_m"])
    # the fusion node ran svo_wo_imu.yaml as written, with only the drive's 50 Hz on top
    # (until 22 Dec the launch file's wo_imu.yaml leaked its differential / relative flags in)
    ran = yaml.safe_load((tmp_path / "logs" / "params" / "fusion.yaml").read_text())
    shipped = read_params_file(fusion_config_path("svo_wo_imu"))
    assert ran["/**"]["ros__parameters"] == {**shipped, "frequency": 50.0}


@pytest.mark.timeout(600)
def test_hd720_drive_gets_every_rendered_pair_to_vo():
    """The ZED's working resolution through the real graph (issue 12): 1280x720 stereo pairs
    are 900 KiB an image, beyond Fast DDS's default shared-memory segment, which lost one
    image of each pair and left lockstep waiting 10 s a frame; every pair reaches VO now."""
    proc = subprocess.run(
        [sys.executable, "-m", "mario_tools.cli", "drive", "--route", "crab-square:0.25",
         "--camera", "hd720", "--camera-rate", "5", "--timeout", "500", "--json",
         "--no-report"], capture_output=True, text=True, timeout=560, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout)
    assert result["distance_m"] == pytest.approx(1.0, rel=0.1)
    frames = result["vo_frames"]
    assert frames["total"] == frames["pairs_rendered"] > 10, frames
    assert frames["unanswered_s"] == []
    assert frames["failed"] <= 2
    assert result["vo"]["err_2d_pct"] < 3.0


def _icr_sweep(*extra: str) -> dict:
    """One drive of ``icr-sweep:2``: wheel W2 alone, the thesis Fig 5.7 case (11 s sim; the
    four-wheel sweep of the figures table is 44 s, 440 s of CI for the pair on 21 Dec)."""
    proc = subprocess.run(
        [sys.executable, "-m", "mario_tools.cli", "drive", "--route", "icr-sweep:2", "--json",
         "--no-report", *extra], capture_output=True, text=True, timeout=280,  # two in one test
        check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout)


@pytest.mark.timeout(600)  # two drives of 280 s at most
def test_icr_sweep_with_and_without_singularity_avoidance():
    """Thesis Fig 5.7 on the twin: without avoidance the wheel whose axis the ICR crosses
    stops; with it the wheel keeps turning, and the heading rate is still followed."""
    with_avoidance = _icr_sweep()
    without = _icr_sweep("--no-singularity-avoidance")
    on, off = with_avoidance["singularity"], without["singularity"]
    # without: the ICR sits on the axis and that wheel's speed goes to zero (θ̇·0); with: the
    # ICR stays ~0.45 q off it, 0.4 rad/s · 0.036 m / r ≈ 0.17 rad/s before the base's
    # alignment scaling while the steering catches up (0.045-0.12 rad/s seen)
    assert off["min_wheel_speed_rad_s"] < 0.01
    assert on["min_wheel_speed_rad_s"] > 0.02
    # the steering rate the motion asks for stays within the DRS-0101's 6.3 rad/s with it;
    # without it the base's own rate limit saturates (what it sent). The demanded rate
    # without avoidance is not asserted: along 10 ms samples it is v / d for whichever
    # sample lands nearest the axis, 0.44 or 157 rad/s on the same drive
    assert on["max_steer_rate_rad_s"] < 6.3
    assert off["max_sent_steer_rate_rad_s"] > 6.3 - 0.1
    # measured on the drive: what the servos and wheels did (/joint_states), beside what the
    # base sent (/joint_commands); the servo's own trajectory generator keeps to 6.3 rad/s
    # (+ one 0.325° encoder tick per 20 ms sample of finite-difference noise)
    assert on["min_measured_wheel_speed_rad_s"] > off["min_measured_wheel_speed_rad_s"]
    for result in (with_avoidance, without):
        assert result["tracking"]["wz_pct"] < 10.0
        assert result["singularity"]["max_sent_steer_rate_rad_s"] <= 6.31, \
            result["singularity"]  # the rate limit (120 rad/s once in CI: docs/base.md)
    if on["max_measured_steer_rate_rad_s"] >= 6.3 + 0.3:  # seen at 10-11 rad/s after the merge
        pytest.xfail(f"servo rate measured from /joint_states "
                     f"{on['max_measured_steer_rate_rad_s']:.1f} rad/s > 6.6: an open finding "
                     "(docs/sim.md, Steering servos)")


@pytest.mark.timeout(600)
def test_gps_drive_takes_the_fix_back_at_each_headland(tmp_path):
    """`--gps sky_view` through the real graph (issue 13): the canopy takes the fix away in
    the alleys, navsat answers every fix in lockstep, and the headland's RTK (1.5 cm)
    brings the fused estimate back after each alley without a jump."""
    logs = tmp_path / "logs"
    proc = subprocess.run(
        [sys.executable, "-m", "mario_tools.cli", "drive", "--route", "orchard-loop:20x3",
         "--gps", "sky_view", "--timeout", "500", "--json", "--no-report", "--log-dir",
         str(logs)], capture_output=True, text=True, timeout=560, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout)
    gps = result["gps"]
    assert gps["fixes"] > 100
    assert 0.0 < gps["rtk_fraction"] < gps["fix_fraction"] < 0.9  # the canopy is real
    ends = result["row_ends"]["per_row_end"]
    assert len(ends) == 2
    for end in ends:
        assert end["rtk_after_s"] is not None and end["rtk_after_s"] < 10.0
        assert end["rtk_error_m"] < 0.1, ends
    assert gps["largest_step_jump_m"] < 0.2  # the issue's floor for the return of the fix
    assert gps["fused_max_error_m"] < 0.5
    navsat = yaml.safe_load((logs / "params" / "navsat.yaml").read_text())
    assert navsat["/**"]["ros__parameters"]["lockstep"] is True
    twin_log = "".join(p.read_text() for p in logs.glob("twin*"))
    assert "/navsat/status silent" not in twin_log  # navsat answered every fix
