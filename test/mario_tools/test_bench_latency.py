"""mario bench latency's arithmetic: which sample answers a command step, and the summary."""

from __future__ import annotations

import numpy as np

from mario_tools.bench.latency import Step, first_response_s, latency_stats


def test_the_first_sample_past_the_fraction_answers_a_rising_step() -> None:
    step = Step(published_s=1.0, before_rad_s=0.0, after_rad_s=4.0)
    t = np.array([0.99, 1.005, 1.012, 1.02, 1.03])
    v = np.array([0.0, 0.0, 1.9, 2.1, 4.0])  # 1.9 is short of half way, 2.1 is past it
    assert first_response_s(step, t, v, 0.5, until_s=2.0) == 1.02 - 1.0


def test_a_falling_step_is_answered_by_a_drop_not_by_a_rise() -> None:
    step = Step(published_s=1.0, before_rad_s=4.0, after_rad_s=0.0)
    t = np.array([1.01, 1.02, 1.03])
    v = np.array([4.5, 3.3, 3.1])  # a rise answers nothing; 3.1 has fallen 22 %
    assert first_response_s(step, t, v, 0.2, until_s=2.0) == 1.03 - 1.0


def test_samples_before_the_step_or_after_the_next_one_do_not_count() -> None:
    step = Step(published_s=1.0, before_rad_s=0.0, after_rad_s=4.0)
    t = np.array([0.9, 1.5])
    v = np.array([4.0, 4.0])
    assert first_response_s(step, t, v, 0.5, until_s=1.4) is None


def test_stats_count_the_steps_never_answered() -> None:
    s = latency_stats([0.002, None, 0.004, 0.010])
    assert (s["n"], s["missed"]) == (3, 1)
    assert s["median_ms"] == 4.0 and s["max_ms"] == 10.0 and s["min_ms"] == 2.0
    assert latency_stats([None]) == {"n": 0, "missed": 1}
