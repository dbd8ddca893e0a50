"""Train a drift model from samples of whole drives (pure): ranges, regressors, RMSE table."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mario_drift.anfis import Anfis, TrainingHistory, rmse, train_hybrid
from mario_drift.dataset import InputRanges, Samples
from mario_drift.errors import TrainingError
from mario_drift.model import OUTPUTS, DriftModel, Regressor
from mario_drift.rbf import train_rbf

#: An output with fewer training samples than this gets no regressor (ratio 1).
MIN_SAMPLES = 20


@dataclass(frozen=True)
class TrainOptions:
    """Training knobs: ANFIS 5 MFs per input (thesis 7.4.2), epochs, patience, RBF spread."""

    n_mfs: int = 5
    epochs: int = 150
    patience: int = 25
    rbf_spread: float = 0.15
    rbf_max_neurons: int = 60
    #: λ of the consequents' least squares: rules the data hardly fire stay near 0 instead of
    #: fitting noise (validation RMSE 0.20 -> 0.04 on the ideal-twin drives, docs/drift.md)
    anfis_ridge: float = 1e-3


@dataclass
class TrainResult:
    """The model and, per output, its history, initial ANFIS, and Table 7.2-style RMSE."""

    model: DriftModel
    histories: dict[str, TrainingHistory] = field(default_factory=dict)
    initial: dict[str, Anfis] = field(default_factory=dict)
    rmse: dict[str, dict[str, float]] = field(default_factory=dict)


def train_model(kind: str, target: str, inputs: tuple[str, ...], train: dict[str, Samples],
                val: dict[str, Samples], options: TrainOptions | None = None,
                provenance: dict[str, Any] | None = None,
                on_progress: Callable[[str, int, float, float | None], None] | None = None
                ) -> TrainResult:
    """One regressor per output of ``target`` (thesis: XY and Z; increment: scale)."""
    opt = options or TrainOptions()
    keys = OUTPUTS.get(target)
    if keys is None:
        msg = f"unknown target {target!r}"
        raise TrainingError(msg)
    all_x = [train[k].x for k in keys if k in train and len(train[k])]
    if not all_x:
        msg = "no training samples (drives too short, or VO failed on every frame?)"
        raise TrainingError(msg)
    ranges = InputRanges.of(np.vstack(all_x))
    outputs: dict[str, Regressor | None] = {}
    clip: dict[str, tuple[float, float]] = {}
    res = TrainResult(model=None)  # type: ignore[arg-type]
    for key in keys:
        tr = train.get(key)
        if tr is None or len(tr) < MIN_SAMPLES:
            outputs[key] = None
            continue
        u, _ = ranges.normalise(tr.x)
        va = val.get(key)
        uv, yv = (ranges.normalise(va.x)[0], va.y) if va is not None and len(va) else (None, None)

        def cb(i: int, e: float, v: float | None, _key: str = key) -> None:
            if on_progress is not None:
                on_progress(_key, i, e, v)

        if kind == "anfis":
            init = Anfis.initial(len(inputs), opt.n_mfs)
            reg, hist = train_hybrid(init, u, tr.y, uv, yv, epochs=opt.epochs,
                                     patience=opt.patience, ridge=opt.anfis_ridge,
                                     on_epoch=cb)
            res.initial[key] = init
        elif kind == "rbf":
            reg, hist = train_rbf(u, tr.y, uv, yv, spread=opt.rbf_spread,
                                  max_neurons=opt.rbf_max_neurons, on_neuron=cb)
        else:
            msg = f"unknown model kind {kind!r}; expected anfis or rbf"
            raise TrainingError(msg)
        outputs[key] = reg
        clip[key] = (float(np.min(tr.y)), float(np.max(tr.y)))
        res.histories[key] = hist
        row = {"train_rmse": rmse(reg.predict(u), tr.y), "train_samples": float(len(tr)),
               "constant_rmse": float(np.std(tr.y))}
        if uv is not None and yv is not None:
            row["val_rmse"] = rmse(reg.predict(uv), yv)
            row["val_samples"] = float(len(yv))
        res.rmse[key] = row
    prov = dict(provenance or {})
    prov["rmse"] = res.rmse
    res.model = DriftModel(kind, target, tuple(inputs), ranges, outputs, clip, prov)
    return res
