"""The Filtered stage's file (svo_filtered.yaml, the vo_smoother node): what a filter fed
/vo/odom_filtered reads from it (docs/drift.md, *The Filtered stage states VO's rate*)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mario_fusion.config import load_params_file, parse_params
from mario_fusion.geometry import quaternion_from_rpy
from mario_fusion.measurements import OdometryMeasurement
from mario_fusion.offline import output_records, run_filter

CONFIG = Path(__file__).resolve().parents[2] / "mario_fusion" / "config" / "svo_filtered.yaml"
FRAME_S = 0.1  # the twin's VO frame period
RATE_SIGMA = 0.004  # rad/s, what VO's frames state for their yaw rate


def _vo_frames(seconds: float, late_every: int = 0, late_s: float = 0.0,
               hiccup_at_s: float | None = None, seed: int = 0
               ) -> tuple[list[OdometryMeasurement], np.ndarray]:
    """VO frames of a drive at 0.5 m/s whose yaw rate swings ±0.3 rad/s over 8 s: exact
    poses at mm covariance, the mean rate since the previous frame with RATE_SIGMA noise
    (as the VO node publishes it); every ``late_every``-th frame arrives ``late_s`` late,
    and at ``hiccup_at_s`` VO falls behind: that frame and the next arrive together 90 ms
    after the second's stamp (a 25x15 rectangle's bag has one). Returns the records and each
    frame's true mean rate."""
    rng = np.random.default_rng(seed)
    step = 0.001
    t = np.arange(0.0, seconds + step / 2, step)
    yaw = np.cumsum(0.3 * np.sin(2 * math.pi * t / 8.0)) * step
    x = np.cumsum(0.5 * np.cos(yaw)) * step
    y = np.cumsum(0.5 * np.sin(yaw)) * step
    pose_cov = np.diag([1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6])
    twist_cov = np.diag([1e-4, 1e-4, 1e-4, RATE_SIGMA**2, RATE_SIGMA**2, RATE_SIGMA**2])
    out, rates = [], []
    per = round(FRAME_S / step)
    for k, i in enumerate(range(per, len(t), per)):
        rate = (yaw[i] - yaw[i - per]) / FRAME_S
        rates.append(rate)
        stamp = round(float(t[i]), 6)
        late = late_s if late_every and k % late_every == late_every - 1 else 0.0
        if hiccup_at_s is not None and 0.0 <= stamp - hiccup_at_s < 2 * FRAME_S - 1e-6:
            late = hiccup_at_s + FRAME_S + 0.09 - stamp
        out.append(OdometryMeasurement(
            "odom0", stamp, "odom", "base_link", np.array([x[i], y[i], 0.0]),
            quaternion_from_rpy(0.0, 0.0, yaw[i]), pose_cov, np.array([0.5, 0.0, 0.0]),
            np.array([0.0, 0.0, rate + rng.normal(0.0, RATE_SIGMA)]), twist_cov,
            received_s=stamp + late))
    return out, np.array(rates)


def _smoothed(records: list[OdometryMeasurement]) -> list[OdometryMeasurement]:
    cfg = parse_params(load_params_file(CONFIG))
    return output_records(cfg, "odom0", *run_filter(cfg, records))


def test_the_smoothed_messages_state_vos_yaw_rate_at_vos_variance() -> None:
    """A filter fed /vo/odom_filtered takes each message's yaw rate at its stated variance.
    From the poses alone the smoother's rate lags VO's through every swing and is stated at
    about 0.2 rad/s, so the fed filter's heading had nothing from VO (the file until 25 Dec)."""
    frames, true_rate = _vo_frames(24.0)
    out = {r.stamp_s: r for r in _smoothed(frames)}  # the last message of each stamp
    stamps = [f.stamp_s for f in frames[20:]]  # after the start-up second
    rate = np.array([out[s].angular_velocity_radps[2] for s in stamps])
    sigma = np.sqrt([out[s].twist_covariance[5, 5] for s in stamps])
    err = rate - true_rate[20:]
    assert np.sqrt(np.mean(err**2)) < 1.5 * RATE_SIGMA, "the smoothed rate is not VO's"
    assert np.all(sigma < 1.2 * RATE_SIGMA), f"stated at {sigma.max():.4f} rad/s"
    assert np.all(sigma > 0.3 * RATE_SIGMA), "stated tighter than VO can know it"


def test_a_late_frame_does_not_make_the_smoother_publish_a_prediction() -> None:
    """Every fifth frame 40 ms late and one VO hiccup: the smoother publishes only frames'
    states. When it predicted across a gap (sensor_timeout at VO's frame period, or 0.25 s
    for the hiccup) and published that, a filter fed the topic read the prediction and the
    frame 17 ms after it as a confident 1 m/s step."""
    frames, _ = _vo_frames(10.0, late_every=5, late_s=0.04, hiccup_at_s=5.0)
    assert max(f.received_s - f.stamp_s for f in frames) > 0.18
    stamps = {f.stamp_s for f in frames}
    published = {r.stamp_s for r in _smoothed(frames)}
    assert published <= stamps, sorted(published - stamps)[:5]
    assert len(published) >= len(stamps) - 1
