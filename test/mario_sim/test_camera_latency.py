"""camera_latency_s: a stereo pair rendered in a worker thread while the physics runs on, out
a fixed number of ticks after its capture and stamped with it. What comes out must not
depend on the worker: the same pairs, the same physics, only later."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from mario_sim.errors import SimConfigError
from mario_sim.twin import Twin, TwinParams


def _drive(latency_s: float, conditions: str, n_ticks: int = 44) -> tuple[list, list]:
    """(tick time, capture time, left, right) of each pair out, and every tick's true pose."""
    twin = Twin(TwinParams(world="orchard", conditions=conditions, camera="vga",
                           row_length_m=12.0, seed=3, camera_latency_s=latency_s))
    pairs, poses = [], []
    try:
        for k in range(n_ticks):
            twin.command(np.full(4, 0.1 * np.sin(k / 10)), np.full(4, 4.0))
            out = twin.tick()
            if out.stereo is not None:
                pairs.append((out.time_s, out.stereo_time_s, *out.stereo))
            poses.append(twin.ground_truth().position_m.copy())
    finally:
        twin.close()
    return pairs, poses


@pytest.mark.parametrize("conditions", ["ideal", "field"])
def test_a_late_pair_is_the_pair_captured_then(conditions: str) -> None:
    now, poses_now = _drive(0.0, conditions)
    late, poses_late = _drive(0.05, conditions)
    np.testing.assert_array_equal(np.array(poses_now), np.array(poses_late))
    # the last capture (t = 0.4) is still in flight when the drive stops at 0.44
    assert len(late) == len(now) - 1 >= 4
    for (t0, cap0, left0, right0), (t1, cap1, left1, right1) in zip(now, late, strict=False):
        assert cap0 == pytest.approx(t0)  # no latency: out in the tick it is taken
        assert cap1 == pytest.approx(cap0)
        assert t1 == pytest.approx(cap1 + 0.05)  # five 10 ms ticks later, every time
        np.testing.assert_array_equal(left0, left1)  # the effects' random draws included
        np.testing.assert_array_equal(right0, right1)


def test_the_pair_is_rendered_outside_the_physics_thread() -> None:
    seen: list[str] = []
    twin = Twin(TwinParams(world="flat", camera="vga", camera_latency_s=0.03))
    render = twin.physics.render_capture

    def spy(*args, **kwargs):
        seen.append(threading.current_thread().name)
        return render(*args, **kwargs)

    twin.physics.render_capture = spy  # type: ignore[method-assign]
    try:
        outs = [twin.tick() for _ in range(4)]
    finally:
        twin.close()
    assert [o.stereo is not None for o in outs] == [False, False, False, True]
    assert seen and all(name != threading.current_thread().name for name in seen)


def test_close_with_a_pair_in_flight_returns() -> None:
    twin = Twin(TwinParams(world="flat", camera="vga", camera_latency_s=0.05))
    assert twin.tick().stereo is None  # captured, rendering
    twin.close()
    assert twin.physics._renderer is None  # freed, in the worker's thread


@pytest.mark.parametrize("latency_s", [-0.01, 0.1, 0.2])
def test_a_latency_of_a_frame_period_or_more_is_refused(latency_s: float) -> None:
    with pytest.raises(SimConfigError, match="camera_latency_s"):
        TwinParams(camera="vga", camera_rate_hz=10.0, camera_latency_s=latency_s)
