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
