"""The Dynamixel backend: dynamixel-sdk's bytes on a real pty are the e-manual's packets, and
the driver steers emulated X-series servos with group sync write / read."""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
import tty

import pytest

from mario_hw.driver import HwDriver
from mario_hw.params import HwParams


def _read_all(fd: int, timeout_s: float = 0.5) -> bytes:
    out = b""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        ready, _, _ = select.select([fd], [], [], 0.05)
        if ready:
            out += os.read(fd, 4096)
        elif out:
            break
    return out


def test_sdk_group_packets_on_the_wire_are_the_emanual_vectors(shared_data):
    import dynamixel_sdk as sdk

    vectors = {e["name"]: bytes.fromhex(e["hex"]) for e in json.loads(
        (shared_data / "protocol_vectors" / "vectors.json").read_text())["dynamixel2"]}
    master, slave = os.openpty()
    tty.setraw(slave)
    port = sdk.PortHandler(os.ttyname(slave))
    assert port.openPort() and port.setBaudRate(1_000_000)
    packet = sdk.PacketHandler(2.0)
    try:
        write = sdk.GroupSyncWrite(port, packet, 116, 4)
        write.addParam(1, list((150).to_bytes(4, "little")))
        write.addParam(2, list((170).to_bytes(4, "little")))
        assert write.txPacket() == sdk.COMM_SUCCESS
        assert _read_all(master) == vectors["SyncWrite addr116 len4 id1=150 id2=170"]
        read = sdk.GroupSyncRead(port, packet, 132, 4)
        read.addParam(1)
        read.addParam(2)
        assert read.txPacket() == sdk.COMM_SUCCESS
        assert _read_all(master) == vectors["SyncRead addr132 len4 ids 1,2"]
        port.is_using = False  # the sync read above waits for replies that never come
        packet.readTx(port, 1, 132, 4)
        assert _read_all(master) == vectors["Read id1 addr132 len4"]
    finally:
        port.closePort()
        os.close(master)
        os.close(slave)


def test_driver_steers_dynamixel_servos(tmp_path):
    # the emulators in a process of their own: the SDK polls the port in a busy loop, which
    # in one process starves an emulator thread of the GIL
    folder = tmp_path / "dev"
    proc = subprocess.Popen([sys.executable, "-m", "mario_hw.fake_devices", "--dir", str(folder),
                             "--servo-backend", "dynamixel", "--state-period-s", "0.1",
                             "--linger-s", "0"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    params = HwParams(servo_port=str(folder / "servos"), motor_port=str(folder / "motors"),
                      servo_backend="dynamixel", servo_baud=1_000_000, imu_enabled=False,
                      reply_timeout_s=0.03)
    logs: list[tuple[str, str]] = []
    driver = HwDriver(params, log=lambda level, text: logs.append((level, text)))
    steer = (0.2, -0.2, 0.4, -0.4)
    try:
        deadline = time.monotonic() + 20.0
        while not (folder / "state.json").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        good, deadline = 0, time.monotonic() + 30.0
        while good < 30 and time.monotonic() < deadline:  # cycles, not seconds: CI load varies
            driver.command(steer, (1.0,) * 4)
            sample = driver.cycle()
            good += sample.fresh
            time.sleep(0.01)
        time.sleep(0.3)
        state = json.loads((folder / "state.json").read_text())["servos"]
        cal = params.dynamixel_calibrations()
        assert [state["servos"][str(i)]["goal_ticks"] for i in (1, 2, 3, 4)] == [
            cal[k].rad_to_ticks(steer[k])[0] for k in range(4)]
        assert all(state["servos"][str(i)]["torque"] == 1 for i in (1, 2, 3, 4))
        for k in range(4):
            assert sample.steer_rad[k] == pytest.approx(steer[k], abs=2 * 3.1416 / 4096)
        assert state["requests"]["SYNC_WRITE"] > 10, logs[:5]
        assert state["requests"]["SYNC_READ"] > 10
        assert driver.last_targets.reason == "command"
    finally:
        driver.shutdown()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10)
