"""`mario replay --pipeline vo,fusion` gives VO and fusion the drive's default set-up; a fusion node
with nothing to fuse refuses to start instead of publishing a filter of nothing."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

from mario_tools.bag.replay_node import with_default_configs
from mario_tools.evaluate import evaluate_trajectories, trajectories_from_bag
from mario_tools.launcher import read_params_file
from mario_tools.ros_env import graph_env

_CONFIG = Path(__file__).resolve().parents[2] / "mario_fusion" / "config"


def test_a_bare_fusion_gets_svo_wo_imu_with_stereo_and_wo_imu_without():
    stereo = {"/stereo/left/image_rect", "/stereo/right/image_rect", "/wheel/odom", "/imu/data"}
    # a bare vo runs the robot's settings, as the drive's VO does (not the library's)
    vo_yaml = _CONFIG.parents[1] / "mario_vo" / "config" / "vo.yaml"
    assert with_default_configs(["vo", "fusion"], stereo) == [
        f"vo={vo_yaml}", f"fusion={_CONFIG / 'svo_wo_imu.yaml'}"]
    assert with_default_configs(["fusion"], {"/wheel/odom", "/imu/data"}) == [
        f"fusion={_CONFIG / 'wo_imu.yaml'}"]
    # stereo in the bag but no VO run and none recorded: nothing would publish /vo/odom
    assert with_default_configs(["fusion"], stereo) == [f"fusion={_CONFIG / 'wo_imu.yaml'}"]
    assert with_default_configs([f"fusion={_CONFIG / 'svo_imu.yaml'}"], set()) == [
        f"fusion={_CONFIG / 'svo_imu.yaml'}"]  # an explicit one is kept
    # the default names the same sources the drive fuses
    svo = read_params_file(_CONFIG / "svo_wo_imu.yaml")
    assert {svo["odom0"], svo["odom1"], svo["imu0"]} == {"/wheel/odom", "/vo/odom", "/imu/data"}


def test_fusion_node_with_no_sources_refuses_to_start(ros_domain):
    proc = subprocess.run([sys.executable, "-m", "mario_fusion.fusion_node", "--ros-args",
                           "-p", "use_sim_time:=true"], env=graph_env(ros_domain),
                          capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 2
    assert "nothing to fuse" in proc.stderr


def test_replay_with_a_bare_fusion_pipeline_records_a_fused_estimate(tmp_path, ros_domain):
    spec = importlib.util.spec_from_file_location("eval_bags", Path(__file__).with_name(
        "test_eval.py"))
    assert spec is not None and spec.loader is not None
    eval_bags = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(eval_bags)
    bag, out = tmp_path / "drive", tmp_path / "out"
    eval_bags._synthetic_bag(bag)
    rep = subprocess.run([sys.executable, "-m", "mario_tools.bag.replay_node", str(bag),
                          "--rate", "5", "--pipeline", "fusion", "--record", str(out),
                          "--delay", "2"], env=graph_env(ros_domain), text=True,
                         capture_output=True, timeout=90, check=False)
    assert rep.returncode == 0, rep.stderr[-2000:]
    gt, estimates, names = trajectories_from_bag(out)
    assert names["fused"] == "/odometry/filtered"
    assert evaluate_trajectories(gt, estimates)["fused"]["samples"] > 20
