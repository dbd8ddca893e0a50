"""Datasets from aligned drives (eq 7.6, per-increment ratio), model files, the corrector."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mario_drift.anfis import Anfis
from mario_drift.corrector import DriftCorrector, correct_trajectory
from mario_drift.dataset import (
    InputRanges,
    Samples,
    align_drive,
    increment_targets,
    split_by_drive,
    thesis_targets,
)
from mario_drift.errors import DatasetError, ModelFileError
from mario_drift.model import DEFAULT_MODEL_PATH, DriftModel, load_model
from mario_drift.rbf import Rbf, train_rbf
from mario_drift.training import TrainOptions, train_model


def _drive(scale: float = 1.05, n: int = 200, name: str = "d"):
    """A straight drive at 0.05 m/frame whose VO overestimates distance by ``scale``;
    quality stamps equal the pose stamps, one failed frame at k = 100."""
    t = np.arange(n) * 0.1
    gt = np.column_stack([0.05 * np.arange(n), np.zeros(n), np.zeros(n)])
    vo = gt * scale
    rng = np.random.default_rng(1)
    q = {"inlier_pct": rng.uniform(60, 95, n), "reprojection_error_px": rng.uniform(0.2, 0.6, n)}
    failed = np.zeros(n, dtype=bool)
    failed[100] = True
    return align_drive(name, t, vo, t, q, failed, t, gt)


def test_align_drops_failed_frames_and_marks_the_gap():
    fr = _drive()
    assert len(fr) == 199
    k = int(np.flatnonzero(fr.after_gap)[0])
    assert fr.after_gap.sum() == 1 and fr.t_s[k] == pytest.approx(10.1)


def test_align_refuses_inputs_without_the_quality_values():
    t = np.arange(5) * 0.1
    with pytest.raises(DatasetError, match="quality lacks"):
        align_drive("x", t, np.zeros((5, 3)), t, {"inlier_pct": t}, np.zeros(5, bool), t,
                    np.zeros((5, 3)))


def test_thesis_ratio_is_eq_7_6_on_xy():
    s = thesis_targets(_drive(scale=1.05))
    # ‖GPS‖ / ‖C‖ = 1 / 1.05 everywhere beyond the 1 m floor
    np.testing.assert_allclose(s["xy"].y, 1 / 1.05, rtol=1e-12)
    assert len(s["xy"]) == 199 - 20  # frames with ‖C‖ < 1 m (k < 20 at 0.0525 m/frame) dropped
    assert len(s["z"]) == 0          # flat: no Z samples


def test_increment_ratio_skips_the_step_across_a_failed_frame():
    s = increment_targets(_drive(scale=0.9))["scale"]
    np.testing.assert_allclose(s.y, 1 / 0.9, rtol=1e-12)
    assert len(s) == 199 - 1 - 1


def test_split_is_by_whole_drive():
    tr, va = split_by_drive(["b", "a", "c", "d"])
    assert set(tr).isdisjoint(va) and sorted(tr + va) == ["a", "b", "c", "d"] and va


def test_input_ranges_clip_and_flag():
    r = InputRanges(np.array([0.0, 0.0]), np.array([100.0, 2.0]))
    u, out = r.normalise(np.array([[50.0, 1.0], [120.0, 1.0]]))
    np.testing.assert_allclose(u, [[0.5, 0.5], [1.0, 0.5]])
    assert out.tolist() == [False, True]


_CACHE: dict[tuple[str, str], DriftModel] = {}


def _model(kind: str = "anfis", target: str = "increment") -> DriftModel:
    if (kind, target) not in _CACHE:
        _CACHE[kind, target] = _train(kind, target)
    return DriftModel.from_dict(_CACHE[kind, target].to_dict())


def _train(kind: str, target: str) -> DriftModel:
    rng = np.random.default_rng(2)
    x = np.column_stack([rng.uniform(60, 95, 300), rng.uniform(0.2, 0.6, 300)])
    y = 1.0 + 0.1 * (x[:, 0] - 80) / 20
    keys = ("xy", "z") if target == "thesis" else ("scale",)
    s = {k: Samples(x, y, np.full(300, "a")) for k in keys}
    opts = TrainOptions(epochs=30)
    return train_model(kind, target, ("inlier_pct", "reprojection_error_px"), s, {}, opts).model


@pytest.mark.parametrize("kind", ["anfis", "rbf"])
def test_model_file_round_trip(tmp_path, kind):
    m = _model(kind, "thesis")
    path = m.save(tmp_path / "m.json")
    back = load_model(path)
    x = np.array([[70.0, 0.3], [90.0, 0.5], [10.0, 5.0]])
    for key in ("xy", "z"):
        np.testing.assert_array_equal(back.ratios(x)[0][key], m.ratios(x)[0][key])
    assert back.kind == kind and back.target == "thesis" and back.inputs == m.inputs
    assert back.ratios(x)[1].tolist() == [False, False, True]


@pytest.mark.parametrize(("mutate", "match"), [
    (lambda d: d.update(format="something-else"), "not a drift model"),
    (lambda d: d.update(version=99), "version 99"),
    (lambda d: d["outputs"].pop("scale"), "outputs"),
    (lambda d: d["outputs"]["scale"].update(consequents=[[1.0]]), "corrupt drift model"),
    (lambda d: d.update(input_lo=[1.0, 1.0], input_hi=[0.0, 0.0]), "hi > lo"),
])
def test_bad_model_files_are_refused_with_a_clear_message(tmp_path, mutate, match):
    doc = _model().to_dict()
    mutate(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ModelFileError, match=match):
        load_model(path)


def test_missing_and_non_json_model_files(tmp_path):
    with pytest.raises(ModelFileError, match="does not exist"):
        load_model(tmp_path / "nope.json")
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(ModelFileError, match="invalid JSON"):
        load_model(tmp_path / "x.json")


def test_the_shipped_default_model_loads():
    m = load_model(None)
    assert DEFAULT_MODEL_PATH.is_file() and m.kind in ("anfis", "rbf")
    assert m.provenance.get("command"), "the default model must say how it was made"


def test_corrector_removes_a_known_scale_bias():
    """VO overestimating every step by 5 %: a model that learnt ratio 1/1.05 brings the
    corrected track back onto the ground truth; orientation-free, frame by frame."""
    fr = _drive(scale=1.05)
    s = increment_targets(fr)
    res = train_model("anfis", "increment", fr.names, s, {})
    out = correct_trajectory(res.model, fr.vo_xyz, fr.features)
    raw_err = np.abs(fr.vo_xyz[-1, 0] - fr.gt_xyz[-1, 0])
    corr_err = np.abs(out[-1, 0] - fr.gt_xyz[-1, 0])
    assert raw_err == pytest.approx(0.05 * 0.05 * 198, rel=0.02)
    assert corr_err < 1e-6


def test_corrector_does_not_scale_frames_without_quality_and_flags_clipping():
    m = _model()
    c = DriftCorrector(m)
    a = c.step(np.zeros(3), None)
    b = c.step(np.array([1.0, 0.0, 0.0]), None)
    assert a.uncorrected and b.uncorrected and b.xyz[0] == 1.0
    d = c.step(np.array([2.0, 0.0, 0.0]), np.array([500.0, 0.3]))  # inlier % far outside
    assert d.clipped and c.clipped_frames == 1
    lo, hi = m.output_clip["scale"]
    assert lo <= d.ratio_xy <= hi


def test_rbf_fits_a_smooth_surface():
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 1, (400, 2))
    y = 1 + 0.2 * np.sin(3 * x[:, 0]) * x[:, 1]
    net, hist = train_rbf(x, y, spread=0.2, max_neurons=30)
    assert hist.train_rmse[-1] < 0.1 * hist.train_rmse[0]
    assert isinstance(net, Rbf) and net.centres.shape[0] <= 30


def test_single_frame_paths_equal_the_batched_ones():
    rng = np.random.default_rng(4)
    a = Anfis.initial(2, 5)
    a.consequents = rng.normal(size=a.consequents.shape)
    x = rng.uniform(0, 1, (20, 2))
    np.testing.assert_allclose([a.predict_one(u) for u in x], a.predict(x), rtol=1e-12)
    m = _model("rbf")
    xr = np.column_stack([rng.uniform(50, 100, 20), rng.uniform(0.1, 0.8, 20)])
    one = [m.ratios_one(v)[0]["scale"] for v in xr]
    np.testing.assert_allclose(one, m.ratios(xr)[0]["scale"], rtol=1e-12)
