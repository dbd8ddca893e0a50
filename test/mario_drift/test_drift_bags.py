"""Drift datasets and evaluation on a real recorded drive (bags/crab_vga: VO, quality, GT)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mario_drift.anfis import Anfis
from mario_drift.dataset import InputRanges
from mario_drift.model import DriftModel, load_model

BAG = Path(__file__).resolve().parents[2] / "bags" / "crab_vga"

pytestmark = pytest.mark.skipif(not BAG.is_dir(), reason=f"sample bag {BAG} is absent")


def _constant(ratio: float) -> DriftModel:
    a = Anfis.initial(2, 5)
    a.consequents[:, 2] = ratio
    return DriftModel("anfis", "increment", ("inlier_pct", "reprojection_error_px"),
                      InputRanges(np.array([0.0, 0.0]), np.array([100.0, 2.0])),
                      {"scale": a}, {"scale": (ratio, ratio)})


def test_a_recorded_drive_aligns_vo_quality_and_ground_truth():
    from mario_tools.drift_data import read_drive

    log = read_drive(str(BAG))
    fr = log.frames()
    assert len(fr) >= 10 and fr.features.shape == (len(fr), 2)
    assert np.all((fr.features[:, 0] >= 0) & (fr.features[:, 0] <= 100))
    # ground truth at the image stamps: VO on the ideal twin is within a few cm of it
    assert np.max(np.linalg.norm(fr.vo_xyz - fr.gt_xyz, axis=1)) < 0.2


def test_unit_ratio_leaves_vo_unchanged_and_half_ratio_halves_the_path():
    from mario_tools.drift_data import corrected_trajectory, read_drive

    log = read_drive(str(BAG))
    same = corrected_trajectory(log, _constant(1.0))
    np.testing.assert_allclose(same.xyz, log.vo.xyz, atol=1e-12)
    half = corrected_trajectory(log, _constant(0.5))
    raw_len = np.sum(np.linalg.norm(np.diff(log.vo.xyz, axis=0), axis=1))
    half_len = np.sum(np.linalg.norm(np.diff(half.xyz, axis=0), axis=1))
    assert half_len == pytest.approx(0.5 * raw_len, rel=1e-9)


@pytest.mark.slow
def test_eval_drift_scores_raw_corrected_and_filtered_with_the_default_model():
    from mario_tools.drift_eval import evaluate_bag

    r = evaluate_bag(load_model(None), BAG, filtered=True)
    for key in ("vo", "vo_corrected", "vo_corrected_filtered"):
        assert np.isfinite(r[key]["rmse_3d_m"]) and r[key]["rmse_3d_m"] < 0.5
    assert r["distance_m"] == pytest.approx(4.0, rel=0.15)  # a 1 m crab square


def test_the_vo_track_given_back_to_the_fusion_chain_keeps_its_place_in_arrival_order():
    """Table 8.1's chains swap the bag's /vo/odom for another track. Given VO's own track,
    every record must be where it was: the heading filter takes a late VO sample differently
    before and after the AHRS sample of its tick, and appending the swapped records after
    their tick's others made one field drive's chain 2.13 % instead of 0.23 %."""
    from mario_tools.drift_data import (
        _bag_records,
        _sorted,
        _vo_replaced,
        fused_trajectory,
        read_drive,
    )

    log = read_drive(str(BAG))
    records = _sorted(list(_bag_records(str(BAG), "svo_wo_imu")))
    swapped = _sorted(_vo_replaced(records, "odom0", log.vo))
    key = [(getattr(r, "sensor", None), r.stamp_s, r.received_s) for r in records]
    assert [(getattr(r, "sensor", None), r.stamp_s, r.received_s) for r in swapped] == key
    raw, again = fused_trajectory(BAG, None), fused_trajectory(BAG, log.vo)
    np.testing.assert_allclose(again.xyz, raw.xyz, atol=1e-3)
