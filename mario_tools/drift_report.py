"""Figures of drift-model training (thesis Figs 7.6-7.8) and the Table 7.2-style RMSE table."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from mario_drift.anfis import Anfis
from mario_drift.dataset import Samples
from mario_drift.training import TrainResult


def _mf_plot(ax: plt.Axes, model: Anfis, i: int, title: str) -> None:
    u = np.linspace(0, 1, 300)
    for j in range(model.n_mfs):
        ax.plot(u, np.exp(-0.5 * ((u - model.centres[i, j]) / model.sigmas[i, j]) ** 2),
                label=f"U{i + 1}{j + 1}")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.05)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("normalised input")


def write_training_report(out: Path, res: TrainResult, train: dict[str, Samples],
                          val: dict[str, Samples]) -> list[Path]:
    """Write PNG figures, rmse.md and model.json into ``out``; the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    model = res.model
    files: list[Path] = []
    names = list(model.inputs)
    for key, reg in model.outputs.items():
        if reg is None:
            continue
        hist = res.histories[key]
        if isinstance(reg, Anfis) and key in res.initial:  # Figs 7.6b, 7.7c-d
            fig, axes = plt.subplots(2, reg.n_inputs, figsize=(4 * reg.n_inputs, 6),
                                     squeeze=False)
            for i in range(reg.n_inputs):
                _mf_plot(axes[0, i], res.initial[key], i, f"initial MFs: {names[i]}")
                _mf_plot(axes[1, i], reg, i, f"tuned MFs: {names[i]}")
            fig.suptitle(f"ANFIS {key}: membership functions (Figs 7.6b, 7.7c-d)")
            fig.tight_layout()
            files.append(out / f"mfs_{key}.png")
            fig.savefig(files[-1], dpi=110)
            plt.close(fig)
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))  # Figs 7.7a-b / 7.8a
        axes[0].plot(hist.train_rmse, label="training")
        if hist.val_rmse:
            axes[0].plot(hist.val_rmse, label="validation")
        axes[0].axvline(hist.best_epoch, color="k", ls=":", label="kept")
        axes[0].set_xlabel("epoch" if isinstance(reg, Anfis) else "neurons")
        axes[0].set_ylabel("RMSE (ratio)")
        axes[0].legend()
        axes[0].set_title("training curve (Fig 7.7a / 7.8a)", fontsize=9)
        tr = train[key]
        u, _ = model.ranges.normalise(tr.x)
        axes[1].plot(tr.y, ".", ms=2, label="target")
        axes[1].plot(reg.predict(u), ".", ms=2, label="model")
        axes[1].set_xlabel("training sample")
        axes[1].set_ylabel("drift ratio")
        axes[1].legend()
        axes[1].set_title("training data and model (Fig 7.7b)", fontsize=9)
        fig.tight_layout()
        files.append(out / f"training_{key}.png")
        fig.savefig(files[-1], dpi=110)
        plt.close(fig)
        if reg.n_inputs == 2:  # Fig 7.7e
            g = np.linspace(0, 1, 41)
            a, b = np.meshgrid(g, g)
            z = reg.predict(np.column_stack([a.ravel(), b.ravel()])).reshape(a.shape)
            fig = plt.figure(figsize=(6, 5))
            ax = fig.add_subplot(projection="3d")
            ax.plot_surface(a, b, z, cmap="viridis", alpha=0.8)
            ax.scatter(u[:, 0], u[:, 1], tr.y, s=1, c="k")
            ax.set_xlabel(names[0])
            ax.set_ylabel(names[1])
            ax.set_zlabel("ratio")
            ax.set_title(f"{model.kind.upper()} {key}: input-output surface (Fig 7.7e)")
            files.append(out / f"surface_{key}.png")
            fig.savefig(files[-1], dpi=110)
            plt.close(fig)
    from mario_tools.train_drift import rmse_table

    md = [f"# Drift model training ({model.kind}, target {model.target})", "",
          "Table 7.2-style: RMSE of the drift ratio (m/m) on the training samples; "
          "`const RMSE` is the spread of the targets (what a constant model would score).",
          "", "```", rmse_table(res.rmse, model.kind), "```", "",
          f"Validation samples: {', '.join(f'{k} {len(v)}' for k, v in val.items()) or 'none'}"]
    files.append(out / "rmse.md")
    files[-1].write_text("\n".join(md) + "\n", encoding="utf8")
    files.append(out / "model.json")
    files[-1].write_text(json.dumps(model.to_dict(), indent=1) + "\n", encoding="utf8")
    return files
