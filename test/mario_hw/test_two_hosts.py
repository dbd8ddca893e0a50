"""Two computers, one graph: the robot graph split across two network namespaces joined by a
veth pair (the thesis's NUC and Jetson), discovery limited to their static peers on that
link; a third namespace on the farm side can reach the NUC but not the graph.

Needs root and ``ip netns``; skips with the reason otherwise. Uses only addresses inside the
namespaces it creates (10.2xx.y.0/24 on their own veths) and deletes them afterwards.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mario_tools.ros_env import free_domain_id, release_domain_id

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[2]
PROFILE = REPO / "deploy" / "fastdds_robot.xml"
PEER = Path(__file__).with_name("dds_peer.py")


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=10)


@pytest.fixture
def hosts():
    """Namespaces nuc, jetson (internal link) and farm (on the NUC's second interface)."""
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("needs root and iproute2 (ip netns) to build network namespaces")
    tag = f"m{os.getpid() % 100000}"
    net = 200 + os.getpid() % 50
    ns = {k: f"{tag}{k}" for k in ("nuc", "jet", "farm")}
    made: list[str] = []
    try:
        for name in ns.values():
            _ip("netns", "add", name)
            made.append(name)
        links = (("nuc", f"{tag}ni", "jet", f"{tag}ji", 1, 1, 2),   # robot link
                 ("nuc", f"{tag}nf", "farm", f"{tag}ff", 2, 1, 3))  # farm network
        for a, ia, b, ib, subnet, ha, hb in links:
            _ip("link", "add", ia, "type", "veth", "peer", "name", ib)
            _ip("link", "set", ia, "netns", ns[a])
            _ip("link", "set", ib, "netns", ns[b])
            _ip("-n", ns[a], "addr", "add", f"10.{net}.{subnet}.{ha}/24", "dev", ia)
            _ip("-n", ns[b], "addr", "add", f"10.{net}.{subnet}.{hb}/24", "dev", ib)
            _ip("-n", ns[a], "link", "set", ia, "up")
            _ip("-n", ns[b], "link", "set", ib, "up")
        for name in ns.values():
            _ip("-n", name, "link", "set", "lo", "up")
        # the intruder knows where the robot link is: a route to it through the NUC
        _ip("-n", ns["farm"], "route", "add", f"10.{net}.1.0/24", "via", f"10.{net}.2.1")
    except (subprocess.CalledProcessError, OSError) as err:
        for name in made:
            subprocess.run(["ip", "netns", "del", name], check=False, capture_output=True)
        reason = getattr(err, "stderr", "") or str(err)
        pytest.skip(f"network namespaces not permitted here: {reason.strip()}")
    yield {"ns": ns, "nuc": f"10.{net}.1.1", "jet": f"10.{net}.1.2",
           "nuc_farm": f"10.{net}.2.1", "link_net": f"10.{net}.1.0/24",
           "iface": {"nuc": f"{tag}ni", "jet": f"{tag}ji", "nuc_farm": f"{tag}nf"}}
    for name in made:
        subprocess.run(["ip", "netns", "del", name], check=False, capture_output=True)


def _profile(tmp: Path, host: str, hosts: dict) -> Path:
    text = (PROFILE.read_text().replace("ROBOT_IFACE", hosts["iface"][host])
            .replace("SELF_ADDRESS", hosts[host]).replace("NUC_ADDRESS", hosts["nuc"])
            .replace("JETSON_ADDRESS", hosts["jet"]))
    path = tmp / f"fastdds_{host}.xml"
    path.write_text(text)
    return path


_ECHO = ("import socket, sys; s = socket.create_server((sys.argv[1], 7411)); s.settimeout(8); "
         "c, _ = s.accept(); c.sendall(b'ok'); c.close()")
_CONNECT = ("import socket, sys, time\n"
            "for _ in range(6):\n"
            "    try:\n"
            "        c = socket.create_connection((sys.argv[1], 7411), timeout=1)\n"
            "        print('reached' if c.recv(2) == b'ok' else 'odd'); break\n"
            "    except OSError as err: last = err; time.sleep(0.3)\n"
            "else: print(f'refused: {last}')\n")
#: the NUC's strong-host rule: robot-link addresses are not answered on the farm interface
ROBOT_LINK_ONLY = (("rule", "add", "pref", "100", "lookup", "local"),
                   ("rule", "del", "pref", "0", "lookup", "local"),
                   ("rule", "add", "pref", "50", "iif", "{farm}", "to", "{link}", "prohibit"))
NUC_GRAPH = """graph: nuc
discovery: system_default
nodes:
  devices: {module: mario_hw.fake_devices, args: [--dir, fake-devices]}
  hw:     {node: hw, params_file: mario_hw/config/hw.yaml,
           params: {servo_port: fake-devices/servos, motor_port: fake-devices/motors,
                    imu_port: fake-devices/imu}}
  joy:    {node: joy, name: joy_node, params_file: mario_teleop/config/teleop.yaml,
           params: {dev: fake-devices/js0}}
  base:   {node: base, params_file: mario_base/config/base.yaml}
  fusion: {node: fusion, params_file: mario_fusion/config/wo_imu.yaml}
"""
JETSON_GRAPH = """graph: jetson
discovery: system_default
nodes:
  teleop: {node: teleop, name: teleop_twist_joy_node, params_file: mario_teleop/config/teleop.yaml}
  route:  {node: route, required: true,
           params: {route: "rectangle:0.6x0.4:0.15", speed_m_s: 0.5, pose_topic: /wheel/odom,
                    anchor: start}}
"""


def test_graph_split_over_two_hosts_drives_and_a_third_cannot_join(hosts, tmp_path):
    domain = free_domain_id()
    ns = hosts["ns"]
    procs: list[subprocess.Popen] = []

    def start(where: str, argv: list[str], profile: Path | None, log: str,
              **env: str) -> subprocess.Popen:
        e = {**os.environ, "ROS_DOMAIN_ID": str(domain), "RMW_IMPLEMENTATION":
             "rmw_fastrtps_cpp", **env}
        if profile is not None:
            e.update(FASTRTPS_DEFAULT_PROFILES_FILE=str(profile),
                     ROS_AUTOMATIC_DISCOVERY_RANGE="SYSTEM_DEFAULT")
        p = subprocess.Popen(["ip", "netns", "exec", ns[where], *argv], env=e, cwd=REPO,
                             stdout=(tmp_path / log).open("wb"), stderr=subprocess.STDOUT,
                             start_new_session=True)
        procs.append(p)
        return p

    def stop(p: subprocess.Popen) -> int | None:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGINT)
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=5)
        return p.returncode

    def reach(src: str, dst: str, address: str) -> str:
        server = start(dst, [sys.executable, "-c", _ECHO, address], None, f"echo-{address}.out")
        time.sleep(0.8)
        out = subprocess.run(["ip", "netns", "exec", ns[src], sys.executable, "-c", _CONNECT,
                              address], capture_output=True, text=True, timeout=30)
        stop(server)
        return out.stdout.strip()

    (tmp_path / "nuc.yaml").write_text(NUC_GRAPH)
    (tmp_path / "jetson.yaml").write_text(JETSON_GRAPH)
    mario = [sys.executable, "-m", "mario_tools.cli", "launch"]
    try:
        # Linux accepts a packet for any of its addresses on any interface: the farm side
        # reaches the NUC's robot-link address, and so would reach its DDS ports ...
        assert reach("farm", "nuc", hosts["nuc"]) == "reached"
        # ... until the NUC refuses robot-link addresses on the farm interface (deploy/
        # mario-robot-net.sh does this on the robot; iproute2 only, no firewall needed)
        for cmd in ROBOT_LINK_ONLY:
            _ip("-n", ns["nuc"], *[a.format(farm=hosts["iface"]["nuc_farm"],
                                             link=hosts["link_net"]) for a in cmd])
        assert reach("farm", "nuc", hosts["nuc"]) != "reached"
        assert reach("farm", "nuc", hosts["nuc_farm"]) == "reached"   # the farm side still works
        nuc_profile = _profile(tmp_path, "nuc", hosts)
        start("nuc", [*mario, str(tmp_path / "nuc.yaml"), "--domain-id", str(domain),
                      "--log-dir", str(tmp_path / "nuc"), "--quiet"], nuc_profile, "nuc.out")
        start("nuc", [sys.executable, str(PEER), "watch", str(tmp_path / "watch.json")],
              nuc_profile, "watch.out")
        intruder = start("farm", [sys.executable, str(PEER), "intrude",
                                  str(tmp_path / "intrude.json")], None, "intrude.out",
                         ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET",
                         ROS_STATIC_PEERS=f"{hosts['nuc_farm']};{hosts['nuc']};{hosts['jet']}")
        jetson = start("jet", [*mario, str(tmp_path / "jetson.yaml"), "--domain-id",
                               str(domain), "--log-dir", str(tmp_path / "jet"), "--quiet"],
                       _profile(tmp_path, "jet", hosts), "jet.out")
        code = jetson.wait(timeout=240)   # the route node exits 0 when the route is done
        assert code == 0, (tmp_path / "jet.out").read_text()[-2000:]
        for p in procs:
            stop(p)
    finally:
        for p in procs:
            stop(p)
        release_domain_id(domain)
    assert intruder.returncode == 0
    state = json.loads((tmp_path / "nuc" / "fake-devices" / "state.json").read_text())
    assert all(c["speed_commands"] > 50 for c in state["motors"]["controllers"].values())
    assert any(e != 0 for c in state["motors"]["controllers"].values()
               for e in c["encoder_counts"])
    watch = json.loads((tmp_path / "watch.json").read_text())
    # the NUC hears /cmd_vel from the Jetson's nodes, never from the farm side
    assert {"route_follower", "teleop_twist_joy_node"} <= set(watch["cmd_vel_publishers"])
    assert "intruder" not in watch["cmd_vel_publishers"]
    seen = json.loads((tmp_path / "intrude.json").read_text())
    assert seen["joint_states"] == 0 and seen["joint_states_publishers"] == 0
    assert seen["nodes"] == []                                  # it sees no node of the graph
    assert not {"/wheel/odom", "/joint_commands", "/joy"} & set(seen["topics"])
