"""drift_corrector as a real process over real DDS: /vo/odom + /vo/quality in, corrected out."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mario_drift.anfis import Anfis
from mario_drift.dataset import InputRanges
from mario_drift.model import DriftModel
from mario_tools.ros_env import graph_env

pytestmark = pytest.mark.slow


def _start(domain: int, log: Path, model: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "mario_drift.drift_node", "--ros-args", "-p",
         f"model_file:={model}"], env=graph_env(domain), stdout=log.open("w"),
        stderr=subprocess.STDOUT)


def _stop(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            return proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            return -9
    return proc.returncode


@pytest.mark.parametrize(("content", "match"), [
    (None, "does not exist"),
    ("{\"format\": \"mario-drift-model\", \"version\": 1, \"kind\": \"anfis\"}",
     "corrupt drift model"),
])
def test_node_refuses_a_missing_or_bad_model_file_at_start(tmp_path, ros_domain, content,
                                                           match):
    model = tmp_path / "model.json"
    if content is not None:
        model.write_text(content)
    log = tmp_path / "node.log"
    proc = _start(ros_domain, log, model)
    try:
        code = proc.wait(timeout=60)
    finally:
        _stop(proc)
    text = log.read_text()
    assert code == 2, text
    assert "cannot start" in text and match in text and str(model) in text


def _half_scale_model(path: Path) -> Path:
    """A model whose ratio is 0.5 wherever the inputs are (constant consequents)."""
    a = Anfis.initial(2, 5)
    a.consequents[:, 2] = 0.5
    m = DriftModel("anfis", "increment", ("inlier_pct", "reprojection_error_px"),
                   InputRanges(np.array([0.0, 0.0]), np.array([100.0, 2.0])),
                   {"scale": a}, {"scale": (0.5, 0.5)}, {"command": "test"})
    return m.save(path)


def test_node_scales_each_frame_before_chaining_over_dds(tmp_path, ros_domain, dds_driver):
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    log = tmp_path / "node.log"
    proc = _start(ros_domain, log, _half_scale_model(tmp_path / "m.json"))
    node, ex = dds_driver
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    try:
        odom_pub = node.create_publisher(Odometry, "/vo/odom", qos)
        q_pub = node.create_publisher(DiagnosticStatus, "/vo/quality", qos)
        got: list[Odometry] = []
        status: list[DiagnosticStatus] = []
        node.create_subscription(Odometry, "/vo/odom_corrected", got.append, qos)
        node.create_subscription(DiagnosticStatus, "/vo/drift_status", status.append, qos)
        deadline = time.monotonic() + 60
        while (odom_pub.get_subscription_count() == 0 or q_pub.get_subscription_count() == 0
               or node.count_publishers("/vo/odom_corrected") == 0):
            assert proc.poll() is None, log.read_text()
            assert time.monotonic() < deadline, "node never subscribed"
            ex.spin_once(timeout_sec=0.1)

        def odom(k: int, x: float) -> Odometry:
            m = Odometry()
            m.header.stamp.sec, m.header.stamp.nanosec = 10 + k, 0
            m.header.frame_id, m.child_frame_id = "odom", "base_link"
            m.pose.pose.position.x = x
            m.pose.pose.orientation.w = 1.0
            return m

        def quality(k: int, inlier: float, failed: bool = False) -> DiagnosticStatus:
            q = DiagnosticStatus(name="stereo_vo")
            q.values = [KeyValue(key="inlier_pct", value=str(inlier)),
                        KeyValue(key="reprojection_error_px", value="0.3"),
                        KeyValue(key="failed", value=str(failed).lower()),
                        KeyValue(key="stamp_ns", value=str((10 + k) * 1_000_000_000))]
            return q

        # frame 0 starts the chain; 1 and 2 move 1 m each (quality after / before the pose);
        # frame 3's inlier % lies outside the training range: clipped and flagged
        odom_pub.publish(odom(0, 0.0))
        q_pub.publish(quality(0, 90.0))
        odom_pub.publish(odom(1, 1.0))
        q_pub.publish(quality(1, 90.0))
        q_pub.publish(quality(2, 80.0))
        odom_pub.publish(odom(2, 2.0))
        odom_pub.publish(odom(3, 3.0))
        q_pub.publish(quality(3, 150.0))
        # frame 4 failed: VO sends its quality and no pose; it is still answered
        q_pub.publish(quality(4, 0.0, failed=True))
        odom_pub.publish(odom(5, 4.0))
        q_pub.publish(quality(5, 90.0))
        deadline = time.monotonic() + 30
        while (len(got) < 5 or len(status) < 6) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        xs = [m.pose.pose.position.x for m in got]
        assert xs == pytest.approx([0.0, 0.5, 1.0, 1.5, 2.0]), xs
        assert got[2].header.stamp.sec == 12
        for _ in range(20):
            ex.spin_once(timeout_sec=0.05)
        answers = {int(kv["stamp_ns"]) // 1_000_000_000 - 10: kv for kv in (
            {k.key: k.value for k in st.values} for st in status)}
        assert sorted(answers) == [0, 1, 2, 3, 4, 5]  # one answer per frame, failed or not
        assert answers[3]["clipped"] == "true" and answers[3]["clipped_frames"] == "1"
        assert answers[4]["vo_failed"] == "true" and "ratio_xy" not in answers[4]
    finally:
        code = _stop(proc)
    assert code in (0, -2), log.read_text()
    assert json.loads((tmp_path / "m.json").read_text())["target"] == "increment"
