"""`mario drive --driver hw-fake`: the robot graph (hw, joy, teleop, base, fusion) drives a
route on emulated devices; the commands reach the devices and come back on /joint_states."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow


def test_hw_fake_drive_round_trips_commands_through_the_devices(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "mario_tools.cli", "drive", "--driver", "hw-fake", "--route",
         "rectangle:0.6x0.4:0.15", "--speed", "0.5", "--json", "--log-dir", str(tmp_path),
         "--timeout", "150"], capture_output=True, text=True, timeout=200)
    assert out.returncode == 0, out.stderr[-3000:]
    r = json.loads(out.stdout)
    assert r["route_done"] and r["devices_reached"]
    d = r["devices"]
    assert all(n > 50 for n in d["servo_jogs"].values())          # S_JOG every cycle
    assert all(n > 50 for n in d["speed_commands"].values())
    # clean shutdown reached the devices: torque free, zero speed
    assert set(d["servo_torque_after_shutdown"].values()) == {0}
    assert all(v == [0, 0] for v in d["speed_after_shutdown_counts_s"].values())
    # /joint_states follow /joint_commands a few cycles later (the servos at their rate
    # limit, the wheels at their acceleration); at rest the steering is where it was told to
    # be, within a servo tick (0.0057 rad)
    assert r["steer_error_rad"]["median"] < 0.05
    assert r["wheel_rate_error_rad_s"]["median"] < 0.05
    assert 0.0 <= r["command_to_state_lag_s"] <= 0.12  # 0 on a quiet machine: within a sample
    assert r["final_steer_error_rad"] < 0.006
    assert r["wheel_odom_distance_m"] > 1.0
    joy = (tmp_path / "joy.log").read_text()
    assert "Opened joystick: fake-devices/js0" in joy               # the emulated pad
