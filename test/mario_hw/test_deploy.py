"""The deployment files agree with the driver: udev names = the default ports, the launch
files of the two-host split are valid, the Fast DDS profile parses with its placeholders."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

from mario_hw.params import HwParams
from mario_tools.launcher import LaunchSpec

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"


def test_udev_names_are_the_drivers_default_ports():
    rules = (DEPLOY / "99-mario.rules").read_text()
    links = {f"/dev/{m}" for m in re.findall(r'SYMLINK\+="([^"]+)"', rules)}
    p = HwParams()
    assert {p.servo_port, p.motor_port, p.imu_port} <= links


def test_two_host_launch_files_split_the_robot_graph():
    nuc = LaunchSpec.from_yaml(DEPLOY / "robot_nuc.yaml")
    jet = LaunchSpec.from_yaml(DEPLOY / "robot_jetson.yaml")
    assert nuc.problems() == [] and jet.problems() == []
    assert {n.key for n in nuc.nodes} == {"hw", "joy", "base", "fusion"}
    assert {n.key for n in jet.nodes} == {"vo", "teleop"}
    assert nuc.discovery == jet.discovery == "SYSTEM_DEFAULT"
    assert nuc.domain_id == jet.domain_id


def test_fastdds_profile_has_no_multicast_and_one_allowed_interface():
    root = ET.parse(DEPLOY / "fastdds_robot.xml").getroot()
    ns = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    assert root.find(".//d:metatrafficMulticastLocatorList", ns) is None
    assert len(root.findall(".//d:initialPeersList/d:locator", ns)) == 2
    assert [i.get("name") for i in root.findall(".//d:allowlist/d:interface", ns)] == \
        ["ROBOT_IFACE"]
    assert root.find(".//d:useBuiltinTransports", ns).text == "false"


def test_systemd_unit_stops_the_graph_with_sigint():
    unit = (DEPLOY / "mario-robot.service").read_text()
    assert "KillSignal=SIGINT" in unit and "mario launch robot" in unit


def test_mario_launch_robot_fake_devices_is_the_emulated_graph(tmp_path):
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "mario_tools.cli", "launch"]
    out = subprocess.run([*cmd, "robot", "--fake-devices", "--dry-run", "--log-dir",
                          str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "-m mario_hw.fake_devices --dir fake-devices" in out.stdout
    assert "-m mario_hw.hw_node" in out.stdout and "-m mario_teleop.joy_node" in out.stdout
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in out.stdout   # never on the network
    hw = (tmp_path / "params" / "hw.yaml").read_text()
    assert "servo_port: fake-devices/servos" in hw
    wrong = subprocess.run([*cmd, "sim", "--fake-devices", "--dry-run"], capture_output=True,
                           text=True, timeout=60)
    assert wrong.returncode == 2 and "robot graph only" in wrong.stderr
