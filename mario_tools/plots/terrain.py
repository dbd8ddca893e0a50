"""The ground a drive ran on: terrain height and friction map under the route (a drive
report figure), regenerated from the twin's parameters (worlds are seeded data)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from numpy.typing import NDArray

from mario_description.worlds import SURFACE_NAMES, World

_MARGIN_M = 3.0


def twin_world(overrides: dict[str, Any]) -> tuple[World, str, int]:
    """The world a drive's twin built, from its ``twin.*`` launch overrides."""
    from mario_sim.conditions import CONDITION_FIELDS
    from mario_sim.twin import TwinParams

    values = {k[5:]: v for k, v in overrides.items() if k.startswith("twin.")}
    known = {f for f in TwinParams.__dataclass_fields__ if f != "condition_overrides"}
    params = TwinParams.from_mapping({k: v for k, v in values.items()
                                      if k in known or k in CONDITION_FIELDS})
    return params.make_world(), params.conditions, params.seed


def _crop(world: World, path_xy: NDArray[np.float64]) -> tuple[float, float, float, float]:
    if len(path_xy):
        x0, y0 = path_xy.min(axis=0) - _MARGIN_M
        x1, y1 = path_xy.max(axis=0) + _MARGIN_M
    else:
        (cx, cy), (hx, hy) = world.ground_center_m, world.ground_half_m
        x0, x1, y0, y1 = cx - hx, cx + hx, cy - hy, cy + hy
    return float(x0), float(x1), float(y0), float(y1)


def write_terrain_plot(out: Path, world: World, path_xy: NDArray[np.float64],
                       conditions: str, seed: int) -> Path:
    """Height map and friction map around the driven path, and both along the path."""
    x0, x1, y0, y1 = _crop(world, path_xy)
    fig, axes = plt.subplots(3, 1, figsize=(9, 10),
                             gridspec_kw={"height_ratios": [1, 1, 0.7]})
    t = world.terrain
    trees = np.array([(tr.x_m, tr.y_m) for tr in world.trees]).reshape(-1, 2)
    posts = np.array(world.posts).reshape(-1, 2)
    for ax in axes[:2]:
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_ylabel("y (m)")
    if t is not None and t.params.rough:
        xs = np.arange(x0, x1, t.grid_m)
        ys = np.arange(y0, y1, t.grid_m)
        h = t.height_at(xs[None, :], ys[:, None])
        im = axes[0].imshow(100 * h, origin="lower", extent=(x0, x1, y0, y1), cmap="terrain")
        fig.colorbar(im, ax=axes[0], label="height (cm)", shrink=0.8)
    else:
        axes[0].text(0.5, 0.5, "flat plane", transform=axes[0].transAxes, ha="center")
    if t is not None and t.params.patchy:
        xs = np.arange(x0, x1, t.friction_cell_m / 2)
        ys = np.arange(y0, y1, t.friction_cell_m / 2)
        mu = t.friction_at(xs[None, :], ys[:, None])
        im = axes[1].imshow(mu, origin="lower", extent=(x0, x1, y0, y1), cmap="YlGn",
                            vmin=0.1, vmax=0.8)
        fig.colorbar(im, ax=axes[1], label="μ", shrink=0.8)
        mud = (t.surface_at(xs[None, :], ys[:, None]) == 2).astype(float)
        axes[1].contour(xs, ys, mud, levels=[0.5], colors="saddlebrown", linewidths=0.8)
        axes[1].set_title("friction (brown outline: mud)", fontsize=9)
    else:
        axes[1].imshow([[0.9]], origin="lower", extent=(x0, x1, y0, y1),
                       cmap=ListedColormap(["#cfe8b0"]))
        axes[1].set_title("uniform friction μ 0.9", fontsize=9)
    for ax in axes[:2]:
        if len(trees):
            ax.plot(trees[:, 0], trees[:, 1], "o", ms=3, color="#3b2a1a", label="trees")
        if len(posts):
            ax.plot(posts[:, 0], posts[:, 1], "s", ms=2, color="0.3", label="posts")
        if len(path_xy):
            ax.plot(path_xy[:, 0], path_xy[:, 1], "r-", lw=1.2, label="driven (ground truth)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"terrain height, {conditions} conditions, seed {seed}", fontsize=10)
    axes[1].set_xlabel("x (m)")
    # along the path
    if len(path_xy) > 1:
        dist = np.r_[0, np.cumsum(np.hypot(*np.diff(path_xy, axis=0).T))]
        ax = axes[2]
        if t is not None and t.params.rough:
            ax.plot(dist, 100 * t.height_at(path_xy[:, 0], path_xy[:, 1]), "k-", lw=1)
        ax.set_ylabel("height under base (cm)")
        ax.set_xlabel("distance driven (m)")
        ax.grid(True, alpha=0.3)
        if t is not None and t.params.patchy:
            ax2 = ax.twinx()
            ax2.plot(dist, t.friction_at(path_xy[:, 0], path_xy[:, 1]), "g-", lw=1)
            ax2.set_ylabel("μ under base", color="g")
            names = ", ".join(f"{n} {100 * np.mean(t.surface_at(*path_xy.T) == k):.0f} %"
                              for k, n in enumerate(SURFACE_NAMES))
            ax.set_title(f"along the path: {names}", fontsize=9)
    else:
        axes[2].axis("off")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out


def write_drive_terrain(out_dir: Path, overrides: dict[str, Any],
                        path_xy: NDArray[np.float64]) -> list[Path]:
    """The drive report's terrain figure, ``terrain_<conditions>.png``."""
    world, conditions, seed = twin_world(overrides)
    return [write_terrain_plot(out_dir / f"terrain_{conditions}.png", world,
                               np.asarray(path_xy, dtype=np.float64).reshape(-1, 2),
                               conditions, seed)]
