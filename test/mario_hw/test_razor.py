"""Razor AHRS text lines → REP-103 IMU numbers; malformed lines counted, never fatal."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from mario_hw import razor
from mario_hw.errors import LineError

SAMPLE = Path(__file__).with_name("data") / "razor_sample.txt"


def test_sample_file_parses_good_lines_and_counts_the_malformed():
    stream = razor.RazorStream()
    samples = stream.feed(SAMPLE.read_bytes())
    assert stream.lines_ok == 6 and len(samples) == 6
    assert stream.lines_bad == 4                      # truncated, garbage, nan, non-number
    assert "not a number" in stream.last_error
    assert samples[4].accel_raw is None                # the #YPR= line


def test_flat_board_reads_gravity_up_and_yaw_turns_the_rep103_way():
    params = razor.RazorParams()
    flat = razor.to_reading(razor.parse_line("#YPRAG=-90.00,0,0,0,0,-256.00,0,0,0.50"), params)
    assert flat.accel_m_s2 == pytest.approx((0.0, 0.0, razor.G_M_S2))
    # firmware yaw −90° (z down: turned left) = +90° about z up
    w, _x, _y, z = flat.quat_wxyz
    assert 2 * math.atan2(z, w) == pytest.approx(math.pi / 2)
    assert flat.gyro_rad_s == pytest.approx((0.0, 0.0, -0.5))  # z down → z up
    assert flat.orientation_var == razor.DEFAULT_ORIENTATION_VAR


def test_nose_up_pitch_and_its_accelerometer_agree():
    # nose up 30°: the specific force (up) has +g·sin30 along the board's tilted-up x axis
    r = razor.to_reading(razor.parse_line("#YPRAG=0,30.00,0,128.00,0,-221.70,0,0,0"),
                         razor.RazorParams())
    w, x, y, z = r.quat_wxyz
    pitch = math.asin(2 * (w * y - z * x))
    assert pitch == pytest.approx(-math.radians(30.0))   # REP-103: nose up is negative pitch
    assert r.accel_m_s2[0] == pytest.approx(razor.G_M_S2 / 2, rel=1e-3)
    assert r.accel_m_s2[2] == pytest.approx(razor.G_M_S2 * math.cos(math.radians(30)), rel=1e-3)


def test_mounting_rotation_turns_vectors_into_imu_link():
    upside_down = razor.RazorParams(mounting_rpy_rad=(math.pi, 0.0, 0.0))
    r = razor.to_reading(razor.parse_line("#YPRAG=0,0,0,0,0,-256,0,0,0"), upside_down)
    assert r.accel_m_s2 == pytest.approx((0.0, 0.0, -razor.G_M_S2), abs=1e-9)


@pytest.mark.parametrize("line", ["#YPRAG=1,2", "#YPR=1,2,x", "YPRAG=1,2,3", "#YPR=999,0,0",
                                  "#YPRAG=1,2,3,4,5,6,7,8,inf"])
def test_malformed_lines_raise_line_errors(line):
    with pytest.raises(LineError):
        razor.parse_line(line)


def test_lines_split_across_reads_and_overlong_junk():
    stream = razor.RazorStream()
    assert stream.feed(b"#YPRAG=1.00,2.00,3.00,4.0") == []
    assert len(stream.feed(b"0,5.00,6.00,7.00,8.00,9.00\r\n")) == 1
    stream.feed(b"x" * 500)
    assert stream.lines_bad == 1 and "longer" in stream.last_error
    line = razor.format_line(razor.RazorSample(1.0, 2.0, 3.0, (4.0, 5.0, 6.0), (7.0, 8.0, 9.0)))
    assert razor.parse_line(line) == razor.RazorSample(1.0, 2.0, 3.0, (4.0, 5.0, 6.0),
                                                       (7.0, 8.0, 9.0))
