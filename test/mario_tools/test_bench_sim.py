"""mario bench sim's stereo-pair timing runs the twin's own capture-and-render path."""

from __future__ import annotations

from mario_tools.bench.sim import stereo_pair_ms


def test_the_pair_timing_renders_through_the_twins_capture_path() -> None:
    # broke unnoticed for a day when the twin split capture from rendering (camera latency)
    out = stereo_pair_ms("flat", ["ideal", "field"], "vga", frames=1, msaa=0)
    assert set(out) == {"ideal", "field"}
    for figures in out.values():
        assert 0.0 < figures["best"] <= figures["median"]
