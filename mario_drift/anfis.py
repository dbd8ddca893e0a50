"""ANFIS: first-order Takagi-Sugeno fuzzy system with Gaussian MFs and hybrid learning (ch. 7).

Pure numpy (no torch): inference is a few array operations, and Jang's hybrid rule is a
least-squares solve plus an analytic gradient, so training needs nothing more either.

Layers (thesis eqs 7.7-7.11, Jang 1993), ``n`` inputs with ``m`` MFs each, ``m**n`` rules
on the grid of MF combinations:

1. U_ij = exp(-(A_i - c_ij)² / (2 σ_ij²))                     (7.7)
2. α_r = Π_i U_{i, j_i(r)}                                     (7.8)
3. ᾱ_r = α_r / Σ_k α_k       (eq 7.9 is garbled in print; this is Jang's normalisation)
4. ᾱ_r Z_r = ᾱ_r (p_r A_1 + q_r A_2 + … + s_r)                  (7.10)
5. Z = Σ_r ᾱ_r Z_r                                             (7.11)
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from mario_drift.errors import TrainingError

#: MFs never get narrower than this (normalised input units): a collapsed MF fires nowhere.
MIN_SIGMA = 1e-3
#: BLAS threads while training: on shared or small CPUs (2 cores here, the robot's NUC)
#: multi-threaded OpenBLAS made one 1500x75 least-squares solve 50x slower under load.
TRAINING_BLAS_THREADS = 1
#: Firing strengths sum to at least this, so ᾱ is defined far outside every MF.
_TINY = 1e-300


@dataclass
class Anfis:
    """A first-order TSK ANFIS on inputs normalised to [0, 1].

    ``centres``, ``sigmas``: (n_inputs, n_mfs) premise parameters (normalised units).
    ``consequents``: (n_rules, n_inputs + 1) rows [p, q, …, s] of eq 7.10, rules in
    ``itertools.product(range(n_mfs), repeat=n_inputs)`` order (the last input varies fastest).
    """

    centres: NDArray[np.float64]
    sigmas: NDArray[np.float64]
    consequents: NDArray[np.float64]

    def __post_init__(self) -> None:
        self.centres = np.asarray(self.centres, dtype=np.float64)
        self.sigmas = np.asarray(self.sigmas, dtype=np.float64)
        self.consequents = np.asarray(self.consequents, dtype=np.float64)
        n, m = self.centres.shape if self.centres.ndim == 2 else (0, 0)
        if self.centres.ndim != 2 or n < 1 or m < 1:
            msg = f"ANFIS centres must be (n_inputs, n_mfs), got shape {self.centres.shape}"
            raise ValueError(msg)
        if self.sigmas.shape != self.centres.shape:
            msg = f"ANFIS sigmas {self.sigmas.shape} != centres {self.centres.shape}"
            raise ValueError(msg)
        if self.consequents.shape != (m**n, n + 1):
            msg = (f"ANFIS consequents must be ({m**n}, {n + 1}) for {n} inputs x {m} MFs, "
                   f"got {self.consequents.shape}")
            raise ValueError(msg)
        arrays = (self.centres, self.sigmas, self.consequents)
        if not all(np.all(np.isfinite(a)) for a in arrays) or np.any(self.sigmas <= 0):
            msg = "ANFIS parameters must be finite with positive widths"
            raise ValueError(msg)
        self._rule_mf = np.array(list(itertools.product(range(m), repeat=n)), dtype=np.intp)

    @classmethod
    def initial(cls, n_inputs: int = 2, n_mfs: int = 5) -> Anfis:
        """Evenly spaced MFs over [0, 1] crossing at half height, zero consequents."""
        if n_inputs < 1 or n_mfs < 2:
            msg = f"ANFIS needs >= 1 input and >= 2 MFs, got {n_inputs} x {n_mfs}"
            raise ValueError(msg)
        c = np.tile(np.linspace(0.0, 1.0, n_mfs), (n_inputs, 1))
        spacing = 1.0 / (n_mfs - 1)
        s = np.full_like(c, 0.5 * spacing / math.sqrt(2.0 * math.log(2.0)))
        return cls(c, s, np.zeros((n_mfs**n_inputs, n_inputs + 1)))

    @property
    def n_inputs(self) -> int:
        """Number of inputs."""
        return int(self.centres.shape[0])

    @property
    def n_mfs(self) -> int:
        """MFs per input."""
        return int(self.centres.shape[1])

    @property
    def n_rules(self) -> int:
        """Rules (MF combinations)."""
        return int(self._rule_mf.shape[0])

    def memberships(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Layer 1, eq 7.7: (N, n_inputs, n_mfs) grades of ``x`` (N, n_inputs)."""
        d = x[:, :, None] - self.centres[None]
        return np.exp(-0.5 * (d / self.sigmas[None]) ** 2)

    def firing(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Layer 2, eq 7.8: (N, n_rules) firing strengths α_r = Π_i U_{i, j_i(r)}."""
        u = self.memberships(x)
        alpha = np.ones((x.shape[0], self.n_rules))
        for i in range(self.n_inputs):
            alpha *= u[:, i, self._rule_mf[:, i]]
        return alpha

    def normalised_firing(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Layer 3 (eq 7.9 as Jang defines it): ᾱ_r = α_r / Σ_k α_k, (N, n_rules)."""
        alpha = self.firing(x)
        return alpha / np.maximum(alpha.sum(axis=1, keepdims=True), _TINY)

    def design_matrix(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, n_rules * (n_inputs+1)): Z is linear in the consequents, Z = Φ · vec(θ)."""
        nb = self.normalised_firing(x)
        xe = np.hstack([x, np.ones((x.shape[0], 1))])  # [A1, A2, ..., 1]
        return (nb[:, :, None] * xe[:, None, :]).reshape(x.shape[0], -1)

    def predict(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Layers 4-5, eqs 7.10-7.11: (N,) outputs for inputs ``x`` (N, n_inputs) or (n_inputs,)."""
        x = _as_inputs(x, self.n_inputs)
        nb = self.normalised_firing(x)
        xe = np.hstack([x, np.ones((x.shape[0], 1))])
        rule_out = xe @ self.consequents.T  # (N, n_rules) Z_r
        return np.sum(nb * rule_out, axis=1)

    def predict_one(self, u: NDArray[np.float64]) -> float:
        """Eqs 7.7-7.11 for one input vector ``u`` (n_inputs,): the node's per-frame path."""
        mf = np.exp(-0.5 * ((u[:, None] - self.centres) / self.sigmas) ** 2)
        alpha = mf[0]
        for i in range(1, self.n_inputs):  # rule order: the last input varies fastest
            alpha = np.multiply.outer(alpha, mf[i]).reshape(-1)
        total = float(alpha.sum())
        if total <= _TINY:
            return float(np.mean(self.consequents[:, :-1] @ u + self.consequents[:, -1]))
        return float(alpha @ (self.consequents[:, :-1] @ u + self.consequents[:, -1])) / total

    def fit_consequents(self, x: NDArray[np.float64], y: NDArray[np.float64],
                        ridge: float = 0.0) -> None:
        """Forward pass of the hybrid rule: least squares for the consequents, premises fixed.

        ``ridge`` > 0 adds λ‖θ‖² (for rules the data never fires); 0 is plain least squares.
        """
        with threadpool_limits(limits=TRAINING_BLAS_THREADS, user_api="blas"):
            self._fit_consequents(x, y, ridge)

    def _fit_consequents(self, x: NDArray[np.float64], y: NDArray[np.float64],
                         ridge: float) -> None:
        x = _as_inputs(x, self.n_inputs)
        phi = self.design_matrix(x)
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        if ridge > 0.0:
            k = phi.shape[1]
            phi = np.vstack([phi, math.sqrt(ridge) * np.eye(k)])
            y = np.concatenate([y, np.zeros(k)])
        theta, *_ = np.linalg.lstsq(phi, y, rcond=None)
        self.consequents = theta.reshape(self.n_rules, self.n_inputs + 1)

    def premise_gradient(self, x: NDArray[np.float64], y: NDArray[np.float64]
                         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Backward pass: ∂E/∂c and ∂E/∂σ (each (n_inputs, n_mfs)) of E = ½ mean (Z - y)².

        ∂Z/∂α_r = (Z_r - Z) / Σα; ∂α_r/∂c_ij = α_r (A_i - c_ij)/σ_ij² and
        ∂α_r/∂σ_ij = α_r (A_i - c_ij)²/σ_ij³ for the rules r that use MF j of input i.
        """
        x = _as_inputs(x, self.n_inputs)
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        nb = self.normalised_firing(x)
        xe = np.hstack([x, np.ones((x.shape[0], 1))])
        rule_out = xe @ self.consequents.T
        z = np.sum(nb * rule_out, axis=1)
        w = nb * (rule_out - z[:, None]) * ((z - y) / x.shape[0])[:, None]  # (N, R)
        g_c = np.zeros_like(self.centres)
        g_s = np.zeros_like(self.sigmas)
        grid = w.reshape((x.shape[0],) + (self.n_mfs,) * self.n_inputs)  # rules on the MF grid
        for i in range(self.n_inputs):
            # sum the rule terms onto the MF of input i each rule uses: (N, n_mfs)
            per_mf = grid.sum(axis=tuple(a + 1 for a in range(self.n_inputs) if a != i))
            d = x[:, i:i + 1] - self.centres[i][None]
            s = self.sigmas[i][None]
            g_c[i] = np.sum(per_mf * d / s**2, axis=0)
            g_s[i] = np.sum(per_mf * d**2 / s**3, axis=0)
        return g_c, g_s

    def copy(self) -> Anfis:
        """An independent copy."""
        return Anfis(self.centres.copy(), self.sigmas.copy(), self.consequents.copy())


def _as_inputs(x: NDArray[np.float64], n_inputs: int) -> NDArray[np.float64]:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x.reshape(1, -1)
    if x.ndim != 2 or x.shape[1] != n_inputs:
        msg = f"ANFIS inputs must be (N, {n_inputs}), got shape {x.shape}"
        raise ValueError(msg)
    return x


def rmse(pred: NDArray[np.float64], y: NDArray[np.float64]) -> float:
    """Root mean square error."""
    return float(np.sqrt(np.mean((np.asarray(pred) - np.asarray(y)) ** 2)))


@dataclass(frozen=True)
class StepSizeRule:
    """Jang's step-size rule (MATLAB anfis defaults): ×1.1 after 4 straight error decreases,
    ×0.9 after two oscillations (an increase then a decrease, twice, in the last 4 epochs)."""

    initial: float = 0.01
    increase: float = 1.1
    decrease: float = 0.9

    def next(self, step: float, errors: list[float]) -> float:
        """The step size after the epoch whose training error ended ``errors``."""
        if len(errors) < 5:
            return step
        d = np.sign(np.diff(errors[-5:]))  # 4 last changes
        if np.all(d < 0):
            return step * self.increase
        if d[0] > 0 > d[1] and d[2] > 0 > d[3]:
            return step * self.decrease
        return step


@dataclass
class TrainingHistory:
    """Per-epoch training / validation RMSE and step sizes; the epoch kept (best validation)."""

    train_rmse: list[float] = field(default_factory=list)
    val_rmse: list[float] = field(default_factory=list)
    step: list[float] = field(default_factory=list)
    best_epoch: int = 0
    stopped_early: bool = False


def train_hybrid(model: Anfis, x: NDArray[np.float64], y: NDArray[np.float64],
                 x_val: NDArray[np.float64] | None = None,
                 y_val: NDArray[np.float64] | None = None, epochs: int = 200,
                 patience: int = 25, rule: StepSizeRule | None = None, ridge: float = 1e-6,
                 on_epoch: Callable[[int, float, float | None], None] | None = None
                 ) -> tuple[Anfis, TrainingHistory]:
    """Jang's hybrid learning: per epoch, least squares for the consequents (forward pass),
    then one normalised gradient step on the MF centres and widths (backward pass):
    Δθ = -κ ∂E/∂θ / ‖∂E/∂θ‖ with κ from :class:`StepSizeRule`.

    Early stopping: the parameters of the epoch with the lowest validation RMSE are
    returned (MATLAB's checking data); training ends ``patience`` epochs after it.
    Without validation data the last epoch's parameters are returned.
    """
    x = _as_inputs(x, model.n_inputs)
    y = np.asarray(y, dtype=np.float64).reshape(-1)
    if x.shape[0] != y.shape[0] or x.shape[0] < model.n_inputs + 1:
        msg = f"ANFIS training needs matching x, y with enough samples; got {x.shape}, {y.shape}"
        raise TrainingError(msg)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        msg = "ANFIS training data contain NaN or inf"
        raise TrainingError(msg)
    with threadpool_limits(limits=TRAINING_BLAS_THREADS, user_api="blas"):
        return _train_hybrid(model, x, y, x_val, y_val, epochs, patience,
                             rule or StepSizeRule(), ridge, on_epoch)


def _train_hybrid(model: Anfis, x: NDArray[np.float64], y: NDArray[np.float64],
                  x_val: NDArray[np.float64] | None, y_val: NDArray[np.float64] | None,
                  epochs: int, patience: int, rule: StepSizeRule, ridge: float,
                  on_epoch: Callable[[int, float, float | None], None] | None
                  ) -> tuple[Anfis, TrainingHistory]:
    has_val = x_val is not None and y_val is not None and len(y_val) > 0
    m = model.copy()
    hist = TrainingHistory()
    best = m.copy()
    best_val = math.inf
    step = rule.initial
    for epoch in range(epochs):
        m._fit_consequents(x, y, ridge)
        err = rmse(m.predict(x), y)
        hist.train_rmse.append(err)
        hist.step.append(step)
        val = rmse(m.predict(x_val), y_val) if has_val else None  # type: ignore[arg-type]
        if val is not None:
            hist.val_rmse.append(val)
        score = val if val is not None else err
        if score < best_val:
            best_val, best, hist.best_epoch = score, m.copy(), epoch
        elif has_val and epoch - hist.best_epoch >= patience:
            hist.stopped_early = True
            break
        if on_epoch is not None:
            on_epoch(epoch, err, val)
        g_c, g_s = m.premise_gradient(x, y)
        norm = math.sqrt(float(np.sum(g_c**2) + np.sum(g_s**2)))
        if norm > 0.0:
            m.centres = m.centres - step * g_c / norm
            m.sigmas = np.maximum(m.sigmas - step * g_s / norm, MIN_SIGMA)
        step = rule.next(step, hist.train_rmse)
    if not has_val:
        best = m
        best._fit_consequents(x, y, ridge)
        hist.best_epoch = len(hist.train_rmse) - 1
    return best, hist
