"""mario bag export-stereo: KITTI layout, lossless images, calib and hand-computed poses."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from mario_tools.bag.export_stereo import camera_extrinsic, export_stereo
from mario_tools.bag.writer import BagWriter

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
FX, CX, CY, BASELINE = 400.0, 32.0, 24.0, 0.12


def _header(t: float, frame: str) -> object:
    sec = int(t)
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=round((t - sec) * 1e9)),
        frame_id=frame)


def _image(t: float, value: int, frame: str) -> bytes:
    data = np.full((48, 64), value, dtype=np.uint8)
    data[0, 0] = 255 - value
    msg = T["sensor_msgs/msg/Image"](header=_header(t, frame), height=48, width=64,
                                     encoding="mono8", is_bigendian=0, step=64,
                                     data=data.reshape(-1))
    return bytes(TS.serialize_cdr(msg, "sensor_msgs/msg/Image"))


def _info(t: float, tx: float) -> bytes:
    P = np.array([FX, 0, CX, tx, 0, FX, CY, 0, 0, 0, 1, 0], dtype=np.float64)
    roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                do_rectify=False)
    msg = T["sensor_msgs/msg/CameraInfo"](
        header=_header(t, "left_camera_optical_frame"), height=48, width=64,
        distortion_model="plumb_bob", d=np.zeros(5), k=np.zeros(9), r=np.eye(3).reshape(-1),
        p=P, binning_x=0, binning_y=0, roi=roi)
    return bytes(TS.serialize_cdr(msg, "sensor_msgs/msg/CameraInfo"))


def _odom(t: float, x: float) -> bytes:
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=x, y=0.0, z=0.0),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
    v = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    msg = T["nav_msgs/msg/Odometry"](
        header=_header(t, "odom"), child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=v, angular=v), covariance=np.zeros(36)))
    return bytes(TS.serialize_cdr(msg, "nav_msgs/msg/Odometry"))


def _drive(path: Path, compress: bool, resent: bool = False) -> None:
    """Ground truth along +x at 1 m/s for 1 s (100 Hz); stereo pairs at 0.1, 0.3, 0.5 s
    (``resent``: the first one sent twice, as the twin does when VO has not answered it)."""
    msgs = [(10.0 + 0.01 * k, "/ground_truth/odom", _odom(10.0 + 0.01 * k, 0.01 * k))
            for k in range(101)]
    for i, t in enumerate((10.1, 10.3, 10.5)):
        msgs.append((t, "/stereo/left/image_rect", _image(t, 10 * i, "left")))
        msgs.append((t + 1e-4, "/stereo/right/image_rect", _image(t, 10 * i + 5, "right")))
        if resent and i == 0:  # received a moment later, stamped as the first
            msgs.append((t + 2e-4, "/stereo/left/image_rect", _image(t, 10 * i, "left")))
            msgs.append((t + 3e-4, "/stereo/right/image_rect", _image(t, 10 * i + 5, "right")))
        msgs.append((t, "/stereo/left/camera_info", _info(t, 0.0)))
        msgs.append((t, "/stereo/right/camera_info", _info(t, -FX * BASELINE)))
    with BagWriter(path, compress_images=compress) as w:
        w.add_topic("/ground_truth/odom", "nav_msgs/msg/Odometry")
        for side in ("left", "right"):
            w.add_topic(f"/stereo/{side}/image_rect", "sensor_msgs/msg/Image")
            w.add_topic(f"/stereo/{side}/camera_info", "sensor_msgs/msg/CameraInfo")
        for t, topic, data in sorted(msgs, key=lambda m: m[0]):
            w.write(topic, round(t * 1e9), data)


@pytest.mark.parametrize("compress", [False, True])
def test_export_kitti_layout(tmp_path: Path, compress: bool) -> None:
    bag = tmp_path / "drive"
    _drive(bag, compress)
    out = tmp_path / "kitti"
    summary = export_stereo(bag, out)
    assert summary["pairs"] == 3 and summary["calib"] and summary["poses"]
    assert sorted(p.name for p in (out / "image_0").iterdir()) == \
        ["000000.png", "000001.png", "000002.png"]
    right = cv2.imread(str(out / "image_1" / "000002.png"), cv2.IMREAD_UNCHANGED)
    assert right.shape == (48, 64) and right[1, 1] == 25 and right[0, 0] == 230  # lossless
    times = np.loadtxt(out / "times.txt")
    np.testing.assert_allclose(times, [0.0, 0.2, 0.4], atol=1e-6)
    calib = (out / "calib.txt").read_text().splitlines()
    p1 = np.array(calib[1].split()[1:], dtype=float)
    assert calib[0].startswith("P0: ") and p1[3] == pytest.approx(-FX * BASELINE)
    poses = np.loadtxt(out / "poses.txt").reshape(-1, 3, 4)
    # base moves +x 0.2 m per frame = camera optical +z; rotation stays identity
    np.testing.assert_allclose(poses[:, :, :3], np.tile(np.eye(3), (3, 1, 1)), atol=1e-9)
    np.testing.assert_allclose(poses[:, :, 3], [[0, 0, 0], [0, 0, 0.2], [0, 0, 0.4]],
                               atol=1e-9)


def test_a_pair_sent_twice_is_exported_once(tmp_path: Path) -> None:
    """The twin sends a pair again when VO has not answered it (docs/sim.md, *Time*), and a
    recorder may hold both; the one-to-one stamp matching takes each stamp once."""
    bag = tmp_path / "drive"
    _drive(bag, compress=False, resent=True)
    out = tmp_path / "kitti"
    assert export_stereo(bag, out)["pairs"] == 3
    np.testing.assert_allclose(np.loadtxt(out / "times.txt"), [0.0, 0.2, 0.4], atol=1e-6)
    second = cv2.imread(str(out / "image_0" / "000001.png"), cv2.IMREAD_UNCHANGED)
    assert second[1, 1] == 10  # the pair at 0.3 s, not the repeat of the first


def test_body_axes_option_and_extrinsic() -> None:
    T_bc = camera_extrinsic()
    # the optical z axis looks along base x, optical x along base −y
    np.testing.assert_allclose(T_bc[:3, 2], [1, 0, 0])
    np.testing.assert_allclose(T_bc[:3, 0], [0, -1, 0])
    np.testing.assert_allclose(T_bc[:3, 3], [0.22, 0.06, 0.45])
    np.testing.assert_allclose(camera_extrinsic(optical=False)[:3, :3], np.eye(3))


def test_export_cli_without_images_fails_cleanly(tmp_path: Path) -> None:
    bag = tmp_path / "noimg"
    with BagWriter(bag) as w:
        w.add_topic("/ground_truth/odom", "nav_msgs/msg/Odometry")
        w.write("/ground_truth/odom", 10**9, _odom(1.0, 0.0))
    res = subprocess.run([sys.executable, "-m", "mario_tools.cli", "bag", "export-stereo",
                          str(bag), str(tmp_path / "o")], capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 2
    assert "no stereo images on /stereo/left/image_rect" in res.stderr
