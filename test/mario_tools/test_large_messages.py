"""HD720 stereo pairs cross the graph's DDS best-effort, both images of every pair.

Fast DDS's default shared-memory segment (512 KiB) held one 900 KiB image, not two: with
the built-in transports a publisher sending left and right back to back delivered 100 of
200 images (docs/vo.md). Every graph process gets mario_tools/fastdds_large_data.xml from
graph_env; this test runs a real publisher and subscriber process with that environment.
"""

from __future__ import annotations

import subprocess
import sys
import time

from mario_tools.ros_env import LARGE_DATA_PROFILE, free_domain_id, graph_env, release_domain_id

PAIRS = 30

_SCRIPT = r'''
import sys, time
import numpy as np
import rclpy
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image
role, pairs = sys.argv[1], int(sys.argv[2])
rclpy.init()
node = rclpy.create_node("big_" + role)
if role == "pub":
    pub = node.create_publisher(Image, "/stereo/left/image_rect", qos_profile_sensor_data)
    msg = Image(height=720, width=1280, encoding="mono8", step=1280)
    msg.data = np.random.default_rng(0).integers(0, 255, 720 * 1280, np.uint8).tobytes()
    deadline = time.monotonic() + 30
    while node.count_subscribers("/stereo/left/image_rect") == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    time.sleep(1.0)
    for _ in range(pairs):
        pub.publish(msg)
        pub.publish(msg)  # the right image, straight after, as the twin and a camera do
        time.sleep(0.05)
    time.sleep(2.0)
else:
    got = [0]
    node.create_subscription(Image, "/stereo/left/image_rect",
                             lambda m: got.__setitem__(0, got[0] + 1), qos_profile_sensor_data)
    deadline = time.monotonic() + float(sys.argv[3])
    while time.monotonic() < deadline and got[0] < 2 * pairs:
        rclpy.spin_once(node, timeout_sec=0.1)
    print(got[0], flush=True)
'''


def test_graph_env_names_the_large_data_profile_unless_the_user_did() -> None:
    assert LARGE_DATA_PROFILE.is_file()
    env = graph_env(7, base={})
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(LARGE_DATA_PROFILE)
    mine = graph_env(7, base={"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/mario/robot.xml"})
    assert mine["FASTRTPS_DEFAULT_PROFILES_FILE"] == "/etc/mario/robot.xml"
    other = graph_env(7, base={"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"})
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" not in other


def test_hd720_pairs_sent_back_to_back_all_arrive_best_effort() -> None:
    domain = free_domain_id()
    try:
        env = graph_env(domain)
        sub = subprocess.Popen([sys.executable, "-c", _SCRIPT, "sub", str(PAIRS), "60"],
                               env=env, stdout=subprocess.PIPE, text=True)
        time.sleep(1.0)
        pub = subprocess.run([sys.executable, "-c", _SCRIPT, "pub", str(PAIRS)], env=env,
                             timeout=120, check=False)
        out, _ = sub.communicate(timeout=90)
    finally:
        release_domain_id(domain)
    assert pub.returncode == 0
    assert int(out.strip()) == 2 * PAIRS
