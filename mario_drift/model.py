"""The drift model file: regressors, input ranges, target definition, provenance (JSON).

Format (``format: mario-drift-model``, ``version: 1``)::

    {"format": "mario-drift-model", "version": 1,
     "kind": "anfis" | "rbf", "target": "thesis" | "increment",
     "inputs": ["inlier_pct", "reprojection_error_px"],
     "input_lo": [...], "input_hi": [...],      # raw units, map to [0, 1]
     "output_clip": {"xy": [lo, hi], ...},       # per output: the training targets' range
     "outputs": {"xy": {...}, "z": {...} | null} # thesis; {"scale": {...}} for increment
     "provenance": {...}}                        # bags, samples, RMSE, command, date

An output of ``null`` means "no correction on that axis" (e.g. Z on flat drives).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mario_drift.anfis import Anfis
from mario_drift.dataset import TARGETS, InputRanges
from mario_drift.errors import ModelFileError
from mario_drift.rbf import Rbf

FORMAT = "mario-drift-model"
VERSION = 1
KINDS = ("anfis", "rbf")
#: Which outputs each target definition has.
OUTPUTS: dict[str, tuple[str, ...]] = {"thesis": ("xy", "z"), "increment": ("scale",)}
#: The model shipped in the package (reproduce: scripts/train_default_drift_model.py).
DEFAULT_MODEL_PATH = Path(__file__).resolve().parent / "models" / "default.json"

Regressor = Anfis | Rbf


@dataclass
class DriftModel:
    """Drift-ratio regressors on normalised VO-quality inputs (thesis 7.3)."""

    kind: str
    target: str
    inputs: tuple[str, ...]
    ranges: InputRanges
    outputs: dict[str, Regressor | None]
    output_clip: dict[str, tuple[float, float]] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            msg = f"model kind {self.kind!r} is not one of {KINDS}"
            raise ModelFileError(msg)
        if self.target not in TARGETS:
            msg = f"target {self.target!r} is not one of {TARGETS}"
            raise ModelFileError(msg)
        if set(self.outputs) != set(OUTPUTS[self.target]):
            msg = (f"a {self.target!r} model has outputs {OUTPUTS[self.target]}, "
                   f"got {sorted(self.outputs)}")
            raise ModelFileError(msg)
        if len(self.inputs) != len(self.ranges.lo):
            msg = f"{len(self.inputs)} inputs but {len(self.ranges.lo)} input ranges"
            raise ModelFileError(msg)
        for key, (lo, hi) in self.output_clip.items():
            if key not in self.outputs or not (math.isfinite(lo) and math.isfinite(hi)
                                               and 0.0 <= lo <= hi):
                msg = f"output_clip[{key!r}] must be 0 <= lo <= hi of an output, got {lo, hi}"
                raise ModelFileError(msg)
        for key, reg in self.outputs.items():
            if reg is not None and reg.n_inputs != len(self.inputs):
                msg = f"output {key!r} takes {reg.n_inputs} inputs, the model has {self.inputs}"
                raise ModelFileError(msg)

    def ratios(self, x_raw: NDArray[np.float64]) -> tuple[dict[str, NDArray[np.float64]],
                                                           NDArray[np.bool_]]:
        """({output: (N,) ratio}, (N,) True where an input was outside the training range).

        Inputs are clipped to the training range (never extrapolated) and each output to
        its ``output_clip`` (the training targets' range); an output without a regressor
        is 1 (no correction).
        """
        x = np.asarray(x_raw, dtype=np.float64)
        x = x.reshape(1, -1) if x.ndim == 1 else x
        u, outside = self.ranges.normalise(x)
        out: dict[str, NDArray[np.float64]] = {}
        for key, reg in self.outputs.items():
            r = np.ones(x.shape[0]) if reg is None else reg.predict(u)
            if reg is not None and key in self.output_clip:
                r = np.clip(np.nan_to_num(r, nan=1.0), *self.output_clip[key])
            out[key] = r
        return out, outside

    def ratios_one(self, x_raw: NDArray[np.float64]) -> tuple[dict[str, float], bool]:
        """:meth:`ratios` for one frame's inputs (F,): the node's per-frame path."""
        u = (x_raw - self.ranges.lo) / (self.ranges.hi - self.ranges.lo)
        outside = bool(np.any(u < 0.0) or np.any(u > 1.0))
        u = np.clip(u, 0.0, 1.0)
        out: dict[str, float] = {}
        for key, reg in self.outputs.items():
            if reg is None:
                out[key] = 1.0
                continue
            r = reg.predict_one(u)
            if not math.isfinite(r):
                r = 1.0
            lo, hi = self.output_clip.get(key, (-math.inf, math.inf))
            out[key] = min(max(r, lo), hi)
        return out, outside

    # ----------------------------------------------------------------------- file
    def to_dict(self) -> dict[str, Any]:
        """The JSON document."""
        return {
            "format": FORMAT, "version": VERSION, "kind": self.kind, "target": self.target,
            "inputs": list(self.inputs), "input_lo": self.ranges.lo.tolist(),
            "input_hi": self.ranges.hi.tolist(),
            "output_clip": {k: list(v) for k, v in self.output_clip.items()},
            "outputs": {k: None if r is None else _regressor_to_dict(r)
                        for k, r in self.outputs.items()},
            "provenance": self.provenance,
        }

    def save(self, path: str | Path) -> Path:
        """Write the model file (JSON, parents created)."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(self.to_dict(), indent=1) + "\n", encoding="utf8")
        return p

    @classmethod
    def from_dict(cls, doc: Any, source: str = "model") -> DriftModel:
        """Parse and validate a model document; :class:`ModelFileError` names what is wrong."""
        if not isinstance(doc, dict):
            msg = f"{source}: not a drift model (a JSON object is expected)"
            raise ModelFileError(msg)
        if doc.get("format") != FORMAT:
            msg = f"{source}: not a drift model (format {doc.get('format')!r}, expected {FORMAT!r})"
            raise ModelFileError(msg)
        if doc.get("version") != VERSION:
            msg = f"{source}: model version {doc.get('version')!r} is not supported ({VERSION})"
            raise ModelFileError(msg)
        try:
            kind = str(doc["kind"])
            outputs = {str(k): None if v is None else _regressor_from_dict(kind, v)
                       for k, v in dict(doc["outputs"]).items()}
            clip = {str(k): (float(v[0]), float(v[1]))
                    for k, v in dict(doc.get("output_clip") or {}).items()}
            return cls(kind=kind, target=str(doc["target"]),
                       inputs=tuple(str(n) for n in doc["inputs"]),
                       ranges=InputRanges(np.array(doc["input_lo"], dtype=np.float64),
                                          np.array(doc["input_hi"], dtype=np.float64)),
                       outputs=outputs, output_clip=clip,
                       provenance=dict(doc.get("provenance") or {}))
        except ModelFileError as err:
            msg = f"{source}: {err}"
            raise ModelFileError(msg) from None
        except (KeyError, TypeError, ValueError, IndexError) as err:
            msg = f"{source}: corrupt drift model ({type(err).__name__}: {err})"
            raise ModelFileError(msg) from None


def load_model(path: str | Path | None = None) -> DriftModel:
    """Read a model file (the shipped default when ``path`` is None or empty)."""
    p = Path(path) if path else DEFAULT_MODEL_PATH
    try:
        text = p.read_text(encoding="utf8")
    except FileNotFoundError:
        msg = f"drift model file {p} does not exist"
        raise ModelFileError(msg) from None
    except OSError as err:
        msg = f"drift model file {p} cannot be read: {err}"
        raise ModelFileError(msg) from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        msg = f"{p}: not a drift model (invalid JSON: {err})"
        raise ModelFileError(msg) from None
    return DriftModel.from_dict(doc, str(p))


def _regressor_to_dict(r: Regressor) -> dict[str, Any]:
    if isinstance(r, Anfis):
        return {"centres": r.centres.tolist(), "sigmas": r.sigmas.tolist(),
                "consequents": r.consequents.tolist()}
    return {"centres": r.centres.tolist(), "sigmas": r.sigmas.tolist(),
            "weights": r.weights.tolist(), "bias": r.bias, "n_inputs": r.n_inputs}


def _regressor_from_dict(kind: str, d: Any) -> Regressor:
    if kind == "anfis":
        return Anfis(np.array(d["centres"], dtype=np.float64),
                     np.array(d["sigmas"], dtype=np.float64),
                     np.array(d["consequents"], dtype=np.float64))
    if kind == "rbf":
        c = np.array(d["centres"], dtype=np.float64)
        return Rbf(c if c.ndim == 2 else c.reshape(0, int(d.get("n_inputs", 2))),
                   np.array(d["sigmas"], dtype=np.float64),
                   np.array(d["weights"], dtype=np.float64), float(d["bias"]))
    msg = f"model kind {kind!r} is not one of {KINDS}"
    raise ModelFileError(msg)
