"""Golden bytes: HerkuleX and Dynamixel packets of ../shared/data/protocol_vectors, CRCs."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mario_hw import dynamixel2 as dxl
from mario_hw import herkulex as hx
from mario_hw import roboclaw as rc
from mario_hw.errors import ChecksumError, FrameError, HwConfigError


@pytest.fixture(scope="module")
def vectors(shared_data):
    path = shared_data / "protocol_vectors" / "vectors.json"
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    return json.loads(path.read_text())


# --------------------------------------------------------------------------- HerkuleX


def test_every_herkulex_vector_decodes_and_encodes_back(vectors):
    assert len(vectors["herkulex"]) == 11
    for entry in vectors["herkulex"]:
        raw = bytes.fromhex(entry["hex"])
        assert hx.encode(hx.decode(raw)) == raw, entry["name"]


def _by_name(vectors, group, prefix):
    (entry,) = [e for e in vectors[group] if e["name"].startswith(prefix)]
    return bytes.fromhex(entry["hex"])


def test_herkulex_requests_built_from_their_meaning(vectors):
    v = lambda p: _by_name(vectors, "herkulex", p)  # noqa: E731
    assert hx.encode(hx.reboot(0xFD)) == v("REBOOT")
    assert hx.encode(hx.ram_write(0xFD, hx.Ram.LED_CONTROL, b"\x01")) == v("RAM_WRITE")
    assert hx.encode(hx.ram_read(0xFD, hx.Ram.LED_CONTROL, 1)) == v("RAM_READ id")
    assert hx.encode(hx.stat(0xFD)) == v("STAT request")
    green_pos = hx.Jog(0xFD, 512, hx.JogSet.GREEN, playtime=0x3C)
    assert hx.encode(hx.i_jog([green_pos])) == v("I_JOG id=253 pos=512")
    blue_speed = hx.Jog(0xFD, 320, hx.JogSet.BLUE | hx.JogSet.SPEED_MODE, playtime=0x3C)
    assert hx.encode(hx.i_jog([blue_speed])) == v("I_JOG id=253 speed=320")
    s_pos = hx.s_jog(0x3C, [hx.Jog(0xFD, 512, hx.JogSet.GREEN)])
    assert hx.encode(s_pos) == v("S_JOG playtime=0x3C pos")
    assert hx.encode(hx.s_jog(0x3C, [hx.Jog(0xFD, 704, 0x0A)])) == v("S_JOG playtime=0x3C speed")


def test_herkulex_replies_parse_into_values_and_named_flags(vectors):
    ack = hx.decode(_by_name(vectors, "herkulex", "RAM_READ ACK data=0x01"))
    reply = hx.parse_read_ack(ack, 0xFD, hx.Ram.LED_CONTROL, 1)
    assert reply.data == b"\x01"
    assert reply.status.flags() == ["inposition", "motor_on"]  # detail 0x42
    emu = hx.decode(_by_name(vectors, "herkulex", "RAM_READ ACK from gimbal"))
    assert hx.parse_read_ack(emu, 0xFD, 0x35, 1).data == b"\xca"
    stat = hx.parse_stat_ack(hx.decode(_by_name(vectors, "herkulex", "STAT ACK")), 0xFD)
    assert hx.StatusError.EXCEED_INPUT_VOLTAGE_LIMIT in stat.error
    assert stat.flags() == ["exceed_input_voltage_limit", "motor_on"]
    assert stat.faulted
    # the emulator's side builds the same ACK bytes
    assert hx.encode(hx.read_ack(0xFD, 0x35, b"\x01", hx.Status.from_bytes(0, 0x42))) == \
        _by_name(vectors, "herkulex", "RAM_READ ACK data=0x01")
    # a reply to another request is refused
    with pytest.raises(FrameError):
        hx.parse_read_ack(ack, 0xFD, hx.Ram.CALIBRATED_POSITION, 2)


def test_herkulex_jog_entries_round_trip_through_the_emulator_parser():
    jogs = [hx.Jog(i, 100 * i, hx.JogSet.GREEN) for i in range(1, 5)]
    playtime, back = hx.parse_jogs(hx.decode(hx.encode(hx.s_jog(7, jogs))))
    assert playtime == 7 and [(j.pid, j.value) for j in back] == [(1, 100), (2, 200), (3, 300),
                                                                   (4, 400)]
    neg = hx.Jog(3, -250, hx.JogSet.SPEED_MODE)
    assert hx.parse_jogs(hx.i_jog([neg]))[1][0].value == -250


def test_herkulex_stream_split_resyncs_after_garbage_and_bad_checksums(vectors):
    good = _by_name(vectors, "herkulex", "STAT ACK")
    bad = bytearray(good)
    bad[5] ^= 0x02  # cs1 corrupted
    stream = b"\x00\x13" + bytes(bad) + good + good[:4]
    found = hx.split(stream)
    assert [hx.encode(p) for p in found.packets] == [good]
    assert found.rest == good[:4]
    assert any("garbage" in e for e in found.errors)
    assert any("checksum" in e for e in found.errors)
    with pytest.raises(ChecksumError):
        hx.decode(bytes(bad))
    with pytest.raises(FrameError):
        hx.decode(good[:-1])


def test_herkulex_checksums_follow_the_manual_formula():
    # REBOOT id=0xFD by hand: 07 ^ FD ^ 09 = F3, & FE = F2; ~F2 & FE = 0C
    assert hx.checksums(7, 0xFD, 0x09, b"") == (0xF2, 0x0C)


def test_servo_calibration_ticks_radians_offset_direction_and_clipping():
    cal = hx.ServoCalibration(1)
    assert cal.ticks_to_rad(512) == 0.0
    assert cal.ticks_to_rad(512 + 100) == pytest.approx(math.radians(32.5))
    mirrored = hx.ServoCalibration(2, offset_rad=math.radians(3.25), direction=-1)
    assert mirrored.rad_to_ticks(math.radians(3.25)) == (512, False)
    assert mirrored.rad_to_ticks(math.radians(3.25 + 32.5)) == (412, False)
    assert cal.rad_to_ticks(math.radians(170.0)) == (hx.MAX_TICKS, True)  # beyond ±159.6°
    assert cal.rad_to_ticks(-math.radians(170.0)) == (hx.MIN_TICKS, True)
    with pytest.raises(HwConfigError):
        cal.rad_to_ticks(math.nan)
    with pytest.raises(HwConfigError):
        hx.ServoCalibration(1, direction=0)
    # DIFFERENTIAL_POSITION: ticks per 11.2 ms
    assert cal.rate_to_rad_s(1) == pytest.approx(math.radians(0.325) / 0.0112)


@given(st.floats(-2.7, 2.7), st.floats(-0.3, 0.3), st.sampled_from([1, -1]))
def test_servo_calibration_round_trip_within_half_a_tick(angle, offset, direction):
    cal = hx.ServoCalibration(1, offset_rad=offset, direction=direction)
    ticks, clipped = cal.rad_to_ticks(angle)
    if not clipped:
        assert abs(cal.ticks_to_rad(ticks) - angle) <= hx.TICK_RAD / 2 + 1e-12


def test_playtime_respects_the_rate_limit():
    # 60° at 60°/0.166 s takes 0.166 s = 15 units of 11.2 ms
    assert hx.playtime_for(math.radians(60.0)) == 15
    assert hx.playtime_for(0.0) == 1
    assert hx.playtime_for(100.0) == 255


# --------------------------------------------------------------------------- Dynamixel 2.0


def test_every_dynamixel_vector_decodes_and_encodes_back(vectors):
    assert len(vectors["dynamixel2"]) == 20
    for entry in vectors["dynamixel2"]:
        raw = bytes.fromhex(entry["hex"])
        assert dxl.encode(dxl.decode(raw)) == raw, entry["name"]


def test_dynamixel_crc_matches_the_sdk_on_every_vector(vectors):
    from dynamixel_sdk import Protocol2PacketHandler

    sdk = Protocol2PacketHandler()
    for entry in vectors["dynamixel2"]:
        raw = bytes.fromhex(entry["hex"])
        assert dxl.crc16(raw[:-2]) == int.from_bytes(raw[-2:], "little"), entry["name"]
        assert sdk.updateCRC(0, list(raw), len(raw) - 2) == dxl.crc16(raw[:-2])


def test_dynamixel_instructions_built_from_their_meaning(vectors):
    v = lambda p: _by_name(vectors, "dynamixel2", p)  # noqa: E731
    le32 = lambda x: x.to_bytes(4, "little")  # noqa: E731
    assert dxl.encode(dxl.ping(1)) == v("Ping id1")
    assert dxl.encode(dxl.ping(dxl.BROADCAST_ID)) == v("Ping broadcast")
    assert dxl.encode(dxl.read(1, 132, 4)) == v("Read id1")
    assert dxl.encode(dxl.write(1, 116, le32(512))) == v("Write id1")
    assert dxl.encode(dxl.reboot(1)) == v("Reboot id1")
    assert dxl.encode(dxl.sync_read(132, 4, [1, 2])) == v("SyncRead addr132")
    assert dxl.encode(dxl.sync_write(116, 4, {1: le32(150), 2: le32(170)})) == v("SyncWrite")
    assert dxl.encode(dxl.status(1, 0, le32(166))) == v("Read status id1")
    assert dxl.encode(dxl.status(2, 0, le32(2079))) == v("SyncRead status id2")
    ping = dxl.decode(v("Ping status id1"))
    assert ping.params == bytes([0, 0x06, 0x04, 0x26])  # error 0, model 1030, firmware 38


def test_dynamixel_byte_stuffing_round_trips_and_split_skips_noise():
    pkt = dxl.write(1, 116, b"\xff\xff\xfd\x01")
    raw = dxl.encode(pkt)
    assert b"\xff\xff\xfd\xfd" in raw[7:]
    assert dxl.decode(raw) == pkt
    found = dxl.split(b"\x01\x02" + raw + raw[:5])
    assert found.packets == [pkt] and found.rest == raw[:5] and found.errors


# --------------------------------------------------------------------------- RoboClaw


def test_crc16_xmodem_matches_the_catalogue_checks(vectors):
    for entry in vectors["crc16_xmodem_checks"]:
        assert rc.crc16_xmodem(bytes.fromhex(entry["hex"])) == int(entry["crc"], 16), \
            entry["name"]


def test_roboclaw_packets_layout_and_crc_residue():
    pkt = rc.mixed_speed(0x81, 1000, -1000)
    assert pkt[:2] == b"\x81\x25"                       # address 0x81, command 37
    assert pkt[2:6] == b"\x00\x00\x03\xe8"              # +1000 counts/s, big-endian
    assert pkt[6:10] == b"\xff\xff\xfc\x18"             # -1000
    assert rc.crc16_xmodem(pkt) == 0                    # a message + its CRC leaves no residue
    assert rc.set_serial_timeout(0x80, 0.5)[:3] == b"\x80\x0e\x05"  # 0.1 s units
    data = b"\x00\x00\x01\x00\xff\xff\xff\x00"
    wire = rc.reply(0x80, rc.Cmd.READ_ENCODERS, data)
    assert rc.parse_encoders(rc.parse_reply(0x80, rc.Cmd.READ_ENCODERS, wire)) == (256, -256)
    with pytest.raises(ChecksumError):  # the reply to another address's request
        rc.parse_reply(0x81, rc.Cmd.READ_ENCODERS, rc.reply(0x80, rc.Cmd.READ_ENCODERS, data))
    with pytest.raises(HwConfigError):
        rc.speed(0x7F, 1, 0)


def test_wheel_encoder_conversion():
    enc = rc.WheelEncoder(counts_per_rev=2000.0)
    assert enc.counts_s(2 * math.pi) == 2000
    assert enc.rad(1000) == pytest.approx(math.pi)
    assert rc.WheelEncoder(2000.0, direction=-1).counts_s(math.pi) == -1000
    with pytest.raises(HwConfigError):
        enc.counts_s(math.inf)


def test_herkulex_eep_requests_by_the_manual_formula():
    # EEP_READ id=0xFD, model number (address 0, 2 bytes): size 9; 09^FD^02^00^02 = F4
    assert hx.encode(hx.eep_read(0xFD, hx.Eep.MODEL_NO1, 2)) == bytes.fromhex(
        "ffff09fd02" "f40a" "0002")
    # EEP_WRITE id=0xFD, ACK policy (address 7) = 1: 0A^FD^01^07^01^01 = F1 → F0; ~F0 & FE = 0E
    assert hx.encode(hx.eep_write(0xFD, hx.Eep.ACK_POLICY, b"\x01")) == bytes.fromhex(
        "ffff0afd01" "f00e" "070101")
    assert hx.decode(hx.encode(hx.torque(1, hx.Torque.ON))).data == b"\x34\x01\x60"
    assert hx.encode(hx.clear_errors(1))[7:] == b"\x30\x02\x00\x00"
