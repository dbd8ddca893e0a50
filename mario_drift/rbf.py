"""RBF network: Gaussian hidden layer and a linear output (thesis eqs 7.12-7.13), pure numpy.

G_i(A) = exp(-‖A - c_i‖² / (2 σ_i²))   (7.12)
T(A)   = Σ_i β_i G_i(A) + β_0          (7.13, with the output bias MATLAB's newrb adds)

Training follows newrb's greedy design: start from no neurons, add one at the training
sample with the largest error, refit the output weights by least squares, and stop at
the error goal, at ``max_neurons`` or when validation RMSE stops improving (the network
with the best validation RMSE is kept).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from mario_drift.anfis import TRAINING_BLAS_THREADS, TrainingHistory, rmse
from mario_drift.errors import TrainingError


@dataclass
class Rbf:
    """``centres`` (m, n_inputs), ``sigmas`` (m,), ``weights`` (m,), ``bias`` (scalar)."""

    centres: NDArray[np.float64]
    sigmas: NDArray[np.float64]
    weights: NDArray[np.float64]
    bias: float = 0.0

    def __post_init__(self) -> None:
        self.centres = np.asarray(self.centres, dtype=np.float64)
        self.sigmas = np.asarray(self.sigmas, dtype=np.float64).reshape(-1)
        self.weights = np.asarray(self.weights, dtype=np.float64).reshape(-1)
        self.bias = float(self.bias)
        if self.centres.ndim != 2 or self.centres.shape[1] < 1:
            msg = f"RBF centres must be (m, n_inputs), got shape {self.centres.shape}"
            raise ValueError(msg)
        m = self.centres.shape[0]
        if self.sigmas.shape != (m,) or self.weights.shape != (m,):
            msg = (f"RBF with {m} centres needs {m} sigmas and weights, got "
                   f"{self.sigmas.shape}, {self.weights.shape}")
            raise ValueError(msg)
        ok = all(np.all(np.isfinite(a)) for a in (self.centres, self.sigmas, self.weights))
        if not ok or not math.isfinite(self.bias) or np.any(self.sigmas <= 0):
            msg = "RBF parameters must be finite with positive widths"
            raise ValueError(msg)

    @property
    def n_inputs(self) -> int:
        """Number of inputs."""
        return int(self.centres.shape[1])

    def hidden(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Eq 7.12: (N, m) activations of inputs ``x`` (N, n_inputs)."""
        d2 = np.sum((x[:, None, :] - self.centres[None]) ** 2, axis=2)
        return np.exp(-0.5 * d2 / self.sigmas[None] ** 2)

    def predict_one(self, u: NDArray[np.float64]) -> float:
        """Eqs 7.12-7.13 for one input vector ``u`` (n_inputs,)."""
        if self.centres.shape[0] == 0:
            return self.bias
        d2 = np.sum((self.centres - u) ** 2, axis=1)
        return float(np.exp(-0.5 * d2 / self.sigmas**2) @ self.weights) + self.bias

    def predict(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Eq 7.13: (N,) outputs."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim == 1:
            x = x.reshape(1, -1)
        if x.shape[1] != self.n_inputs:
            msg = f"RBF inputs must be (N, {self.n_inputs}), got shape {x.shape}"
            raise ValueError(msg)
        if self.centres.shape[0] == 0:
            return np.full(x.shape[0], self.bias)
        return self.hidden(x) @ self.weights + self.bias


def _fit_weights(g: NDArray[np.float64], y: NDArray[np.float64], ridge: float
                 ) -> tuple[NDArray[np.float64], float]:
    a = np.hstack([g, np.ones((g.shape[0], 1))])
    k = a.shape[1]
    a_r = np.vstack([a, math.sqrt(ridge) * np.eye(k)]) if ridge > 0 else a
    y_r = np.concatenate([y, np.zeros(k)]) if ridge > 0 else y
    theta, *_ = np.linalg.lstsq(a_r, y_r, rcond=None)
    return theta[:-1], float(theta[-1])


def train_rbf(x: NDArray[np.float64], y: NDArray[np.float64],
              x_val: NDArray[np.float64] | None = None,
              y_val: NDArray[np.float64] | None = None, spread: float = 0.15,
              max_neurons: int = 60, goal: float = 0.0, patience: int = 10,
              ridge: float = 1e-6,
              on_neuron: Callable[[int, float, float | None], None] | None = None
              ) -> tuple[Rbf, TrainingHistory]:
    """newrb-style greedy design (see the module docstring); ``spread`` is σ of every neuron
    in normalised input units."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64).reshape(-1)
    if x.ndim != 2 or x.shape[0] != y.shape[0] or x.shape[0] < 2:
        msg = f"RBF training needs x (N, n) and y (N,) with N >= 2; got {x.shape}, {y.shape}"
        raise TrainingError(msg)
    if spread <= 0 or max_neurons < 1:
        msg = f"RBF spread must be > 0 and max_neurons >= 1, got {spread}, {max_neurons}"
        raise TrainingError(msg)
    with threadpool_limits(limits=TRAINING_BLAS_THREADS, user_api="blas"):
        return _train_rbf(x, y, x_val, y_val, spread, max_neurons, goal, patience, ridge,
                          on_neuron)


def _train_rbf(x: NDArray[np.float64], y: NDArray[np.float64],
               x_val: NDArray[np.float64] | None, y_val: NDArray[np.float64] | None,
               spread: float, max_neurons: int, goal: float, patience: int, ridge: float,
               on_neuron: Callable[[int, float, float | None], None] | None
               ) -> tuple[Rbf, TrainingHistory]:
    has_val = x_val is not None and y_val is not None and len(y_val) > 0
    net = Rbf(np.zeros((0, x.shape[1])), np.zeros(0), np.zeros(0), float(np.mean(y)))
    hist = TrainingHistory()
    best, best_score = net, math.inf
    centres: list[NDArray[np.float64]] = []
    for k in range(max_neurons + 1):
        err = rmse(net.predict(x), y)
        val = rmse(net.predict(x_val), y_val) if has_val else None  # type: ignore[arg-type]
        hist.train_rmse.append(err)
        if val is not None:
            hist.val_rmse.append(val)
        score = val if val is not None else err
        if score < best_score:
            best, best_score, hist.best_epoch = net, score, k
        elif has_val and k - hist.best_epoch >= patience:
            hist.stopped_early = True
            break
        if on_neuron is not None:
            on_neuron(k, err, val)
        if err <= goal or k == max_neurons or k >= x.shape[0]:
            break
        resid = np.abs(net.predict(x) - y)
        if centres:  # never the same centre twice
            taken = np.any(np.all(np.isclose(x[:, None, :], np.array(centres)[None]), axis=2),
                           axis=1)
            resid[taken] = -1.0
        centres.append(x[int(np.argmax(resid))].copy())
        c = np.array(centres)
        s = np.full(len(centres), spread)
        g = Rbf(c, s, np.zeros(len(centres))).hidden(x)
        w, b = _fit_weights(g, y, ridge)
        net = Rbf(c, s, w, b)
    return best, hist
