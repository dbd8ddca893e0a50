"""The sample bags in bags/: they open, evaluate, and replay through the VO pipeline."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from mario_tools.bag.reader import BagReader

BAGS = Path(__file__).resolve().parents[2] / "bags"


@pytest.mark.parametrize("name", ["mixed", "crab_vga"])
def test_sample_bag_opens_with_our_reader_and_the_mcap_library(name):
    reader = BagReader(BAGS / name)
    for topic in ("/ground_truth/odom", "/wheel/odom", "/imu/data", "/joint_states", "/cmd_vel"):
        assert reader.topics[topic].count > 50, topic
    with (BAGS / name / f"{name}_0.mcap").open("rb") as f:
        summary = make_reader(f).get_summary()
    schemas = {s.name for s in summary.schemas.values()}
    assert "nav_msgs/msg/Odometry" in schemas  # definitions embedded: other tools decode it


def test_mario_eval_on_the_mixed_bag(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "mario_tools.cli", "eval", str(BAGS / "mixed"),
                           "--json", "--report", str(tmp_path)],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout)
    assert result["wheel_odom"]["err_2d_pct"] < 1.0
    assert any(p.suffix == ".png" for p in tmp_path.iterdir())


@pytest.mark.slow
def test_recorded_stereo_replays_through_vo(tmp_path):
    out = tmp_path / "replayed"
    proc = subprocess.run([sys.executable, "-m", "mario_tools.cli", "replay",
                           str(BAGS / "crab_vga"), "--rate", "0.5", "--clock", "--pipeline", "vo",
                           "--record", str(out)],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    reader = BagReader(out)
    # PNG images came back as raw images, VO ran on them and published its estimate: at
    # half speed, VO keeps up with most of the 37 pairs (19 at full speed on a slow CI
    # machine, 21 Dec: a live VO drops the pairs it is too busy for, by design)
    assert reader.topics["/vo/odom"].count >= 20
    proc = subprocess.run([sys.executable, "-m", "mario_tools.cli", "eval", str(out), "--json"],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    vo = json.loads(proc.stdout)["vo"]
    # VO starts at the first pair it hears (after the replay began), so compare shapes:
    # SE(3)-aligned ATE over the 4 m crab square is cm-level
    assert vo["ate_aligned_m"] < 0.05
