"""The CI-sized field drive: a short orchard alley with the camera, in field conditions,
through the real graph (twin, base, route, VO, fusion over DDS)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow


@pytest.mark.timeout(900)  # 246 s on a quiet CI machine (21 Dec): the global 300 s is too close
def test_short_orchard_drive_in_field_conditions_reports_preset_seed_and_what_vo_saw(tmp_path):
    report = tmp_path / "report"
    proc = subprocess.run(
        [sys.executable, "-m", "mario_tools.cli", "drive", "--route", "orchard-loop:4x3",
         "--camera", "vga", "--camera-rate", "5", "--conditions", "field", "--seed", "3",
         "--timeout", "780", "--json", "--report", str(report)],
        capture_output=True, text=True, timeout=840, check=False)  # < the test's 900 s
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout)
    assert result["conditions"] == {"preset": "field", "seed": 3}
    # the loop's length on rough ground (the base follows ground truth: within 5 %)
    assert result["distance_m"] == pytest.approx(17.4, rel=0.05)
    assert set(result["vo"]) >= {"rmse_2d_m", "err_2d_pct"}
    assert result["vo_frames"]["failed"] <= 3
    for name in ("terrain_field.png", "stereo_field.png"):
        assert (report / name).stat().st_size > 10_000
