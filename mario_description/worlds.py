"""Worlds as data: a flat field and an orchard, generated from a few parameters and a seed.

A world here is MuJoCo-agnostic: ground extent, texture seed, trees (trunk and
canopy), posts and, for field conditions, a :class:`Terrain` (height grid and
friction map). mario_sim turns it into MJCF. The default orchard matches the
`orchard-loop` route: tree rows along +x, 3 m apart, with the robot starting at
the origin in the alley between the rows at y = ±1.5 m.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from mario_description.errors import WorldSpecError


@dataclass(frozen=True)
class Tree:
    """One tree: trunk base position (m), trunk radius and height (m), canopy radius (m)."""

    x_m: float
    y_m: float
    trunk_radius_m: float
    trunk_height_m: float
    canopy_radius_m: float


@dataclass(frozen=True)
class World:
    """A generated world. ``ground_half_m`` is the half extent of the ground (x, y)."""

    name: str
    ground_center_m: tuple[float, float]
    ground_half_m: tuple[float, float]
    texture_seed: int
    trees: tuple[Tree, ...] = field(default_factory=tuple)
    posts: tuple[tuple[float, float], ...] = field(default_factory=tuple)
    #: row centre lines (y, m) and alley centre lines (y, m) along +x
    rows_y_m: tuple[float, ...] = field(default_factory=tuple)
    alleys_y_m: tuple[float, ...] = field(default_factory=tuple)
    #: rough ground and friction patches; None: a flat plane of uniform friction
    terrain: Terrain | None = field(default=None, compare=False)


@dataclass(frozen=True)
class OrchardParams:
    """Orchard layout: rows along +x from x = 0; row k at y = (k − (rows−1)/2)·spacing."""

    rows: int = 4
    row_length_m: float = 78.0
    row_spacing_m: float = 3.0
    tree_spacing_m: float = 2.0
    headland_m: float = 8.0
    seed: int = 0
    #: steel trellis posts in the rows every this many metres (0: none, as the ideal orchard)
    steel_post_spacing_m: float = 0.0

    def __post_init__(self) -> None:
        if self.rows < 2:
            msg = f"an orchard needs at least 2 rows, got rows={self.rows}"
            raise WorldSpecError(msg)
        for name in ("row_length_m", "row_spacing_m", "tree_spacing_m", "headland_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                msg = f"{name} must be positive, got {value}"
                raise WorldSpecError(msg)
        if self.row_spacing_m < 2.0:
            msg = f"rows {self.row_spacing_m} m apart leave no alley for a 0.55 m wide robot"
            raise WorldSpecError(msg)


#: Where the test routes drive (rectangles up to 25 x 15 m from the origin): kept clear.
_FIELD_CLEAR_M = (-4.0, 29.0, -4.0, 19.0)


def flat_field(size_m: float = 80.0, seed: int = 0) -> World:
    """An open textured field, ``size_m`` square about the origin, with posts and bushes
    scattered around (not on) the area the routes drive in.

    Objects at many depths matter to stereo VO: with the ground alone every feature sits
    at a similar depth and a small yaw is confused with a sideways shift (it drifted
    0.1-0.3 deg/m in a field of 40 posts).
    """
    if not size_m > 40:
        msg = f"field size must exceed 40 m (routes drive in 25 x 15 m), got {size_m}"
        raise WorldSpecError(msg)
    rng = np.random.default_rng(seed)
    half = size_m / 2
    x0, x1, y0, y1 = _FIELD_CLEAR_M

    def outside(xy: np.ndarray) -> np.ndarray:
        return xy[(xy[:, 0] < x0) | (xy[:, 0] > x1) | (xy[:, 1] < y0) | (xy[:, 1] > y1)]

    posts = tuple((float(x), float(y)) for x, y in outside(rng.uniform(-half + 1, half - 1,
                                                                         (260, 2))))
    bushes = tuple(Tree(float(x), float(y), 0.04, float(rng.uniform(0.2, 0.5)),
                        float(rng.uniform(0.3, 0.7)))
                   for x, y in outside(rng.uniform(-half + 2, half - 2, (120, 2))))
    return World("flat", (0.0, 0.0), (half, half), seed, bushes, posts)


def orchard(params: OrchardParams | None = None) -> World:
    """Tree rows ``row_spacing_m`` apart, trees every ``tree_spacing_m`` with seeded jitter."""
    p = params or OrchardParams()
    rng = np.random.default_rng(p.seed)
    trees = []
    n_per_row = int(p.row_length_m // p.tree_spacing_m) + 1
    for k in range(p.rows):
        y_row = (k - (p.rows - 1) / 2) * p.row_spacing_m
        for j in range(n_per_row):
            if rng.random() < 0.05:  # a missing tree now and then, as in real rows
                continue
            trees.append(Tree(
                x_m=float(j * p.tree_spacing_m + rng.normal(0, 0.08)),
                y_m=float(y_row + rng.normal(0, 0.06)),
                trunk_radius_m=float(rng.uniform(0.05, 0.10)),
                trunk_height_m=float(rng.uniform(0.9, 1.4)),
                canopy_radius_m=float(rng.uniform(0.6, 0.9)),
            ))
    y_half = (p.rows - 1) / 2 * p.row_spacing_m + p.row_spacing_m
    center = (p.row_length_m / 2, 0.0)
    half = (p.row_length_m / 2 + p.headland_m, y_half + 2.0)
    rows_y = tuple((k - (p.rows - 1) / 2) * p.row_spacing_m for k in range(p.rows))
    alleys_y = tuple((a + b) / 2 for a, b in itertools.pairwise(rows_y))
    posts: tuple[tuple[float, float], ...] = ()
    if p.steel_post_spacing_m > 0:  # between two trees, so no trunk is hit (no rng: trees keep)
        n_posts = int(p.row_length_m // p.steel_post_spacing_m) + 1
        posts = tuple((k * p.steel_post_spacing_m + p.tree_spacing_m / 2, y)
                      for y in rows_y for k in range(n_posts)
                      if k * p.steel_post_spacing_m + p.tree_spacing_m / 2 < p.row_length_m)
    return World("orchard", center, half, p.seed, tuple(trees), posts, rows_y, alleys_y)


def make_world(name: str, seed: int = 0, terrain: TerrainParams | None = None,
               **orchard_kwargs: float) -> World:
    """A world by name: ``flat`` or ``orchard`` (orchard parameters as keyword arguments),
    with rough ground and friction patches when ``terrain`` asks for them."""
    if name == "flat":
        world = flat_field(seed=seed)
    elif name == "orchard":
        world = orchard(OrchardParams(seed=seed, **orchard_kwargs))  # type: ignore[arg-type]
    else:
        msg = f"unknown world {name!r}; choose 'flat' or 'orchard'"
        raise WorldSpecError(msg)
    return with_terrain(world, terrain, seed)


# --- rough ground and friction patches ------------------------------------------------------

@dataclass(frozen=True)
class TerrainParams:
    """What the ground of a field looks like (all zero: the ideal flat, uniform plane).

    Heights (m) are the sum of: bumps and hollows (random plane waves with wavelengths
    log-uniform in [min, max], amplitude ∝ wavelength, scaled to ``bump_rms_m``), two tyre
    ruts along every alley (``rut_gauge_m`` apart, Gaussian profile), a raised ridge under
    every tree row, and a cross slope across the rows (sign by seed). Friction: smooth
    seeded patches of dry grass, wet grass and mud covering the given area fractions, each
    cell's μ drawn inside its surface's range.
    """

    bump_rms_m: float = 0.0
    bump_wavelength_min_m: float = 0.3
    bump_wavelength_max_m: float = 3.0
    rut_depth_m: float = 0.0
    rut_width_m: float = 0.3
    rut_gauge_m: float = 1.3
    ridge_height_m: float = 0.0
    ridge_width_m: float = 1.2
    cross_slope_rad: float = 0.0
    tramline_spacing_m: float = 3.0     # flat field: tractor tramlines every this many metres
    wet_fraction: float = 0.0
    mud_fraction: float = 0.0
    patch_size_m: float = 4.0
    mu_dry_min: float = 0.55
    mu_dry_max: float = 0.75
    mu_wet_min: float = 0.35
    mu_wet_max: float = 0.50
    mu_mud_min: float = 0.15
    mu_mud_max: float = 0.30
    grid_m: float = 0.1
    friction_cell_m: float = 0.25

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (np.isfinite(value) and value >= 0):
                msg = f"terrain {name} must be finite and >= 0, got {value}"
                raise WorldSpecError(msg)
        for name in ("bump_wavelength_min_m", "rut_width_m", "ridge_width_m", "patch_size_m",
                     "grid_m", "friction_cell_m", "tramline_spacing_m"):
            if getattr(self, name) <= 0:
                msg = f"terrain {name} must be positive, got {getattr(self, name)}"
                raise WorldSpecError(msg)
        if self.bump_wavelength_max_m < self.bump_wavelength_min_m:
            msg = "terrain bump_wavelength_max_m must be >= bump_wavelength_min_m"
            raise WorldSpecError(msg)
        if self.wet_fraction + self.mud_fraction > 1:
            msg = (f"wet_fraction + mud_fraction must not exceed 1, got "
                   f"{self.wet_fraction} + {self.mud_fraction}")
            raise WorldSpecError(msg)
        for surface in ("dry", "wet", "mud"):
            lo, hi = getattr(self, f"mu_{surface}_min"), getattr(self, f"mu_{surface}_max")
            if not 0 < lo <= hi <= 2:
                msg = f"mu_{surface} range must satisfy 0 < min <= max <= 2, got [{lo}, {hi}]"
                raise WorldSpecError(msg)
        if self.grid_m > 0.25:
            msg = f"terrain grid_m {self.grid_m} m is too coarse for 0.3 m bumps (max 0.25)"
            raise WorldSpecError(msg)

    @property
    def rough(self) -> bool:
        """True when the ground is not a flat plane."""
        return (self.bump_rms_m > 0 or self.rut_depth_m > 0 or self.ridge_height_m > 0
                or self.cross_slope_rad > 0)

    @property
    def patchy(self) -> bool:
        """True when the friction is not uniform."""
        return self.wet_fraction > 0 or self.mud_fraction > 0 or self.rough

    @property
    def active(self) -> bool:
        """True when this terrain differs from the ideal plane."""
        return self.rough or self.patchy


#: Surface labels of the friction map.
DRY_GRASS, WET_GRASS, MUD = 0, 1, 2
SURFACE_NAMES = ("dry grass", "wet grass", "mud")


@dataclass(frozen=True, eq=False)
class _Waves:
    """Plane waves h = Σ a·cos(kx·x + ky·y + φ) (m, rad/m, rad)."""

    amp_m: NDArray[np.float64]
    kx: NDArray[np.float64]
    ky: NDArray[np.float64]
    phase: NDArray[np.float64]

    @classmethod
    def random(cls, rng: np.random.Generator, n: int, lam_min_m: float, lam_max_m: float,
               rms: float) -> _Waves:
        lam = np.exp(rng.uniform(np.log(lam_min_m), np.log(lam_max_m), n))
        direction = rng.uniform(0, np.pi, n)
        amp = lam.copy()  # slope about equal per octave
        amp *= rms / np.sqrt(np.sum(amp ** 2) / 2) if rms > 0 else 0.0
        k = 2 * np.pi / lam
        return cls(amp, k * np.cos(direction), k * np.sin(direction), rng.uniform(0, 2 * np.pi, n))

    def at(self, x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
        """Heights at points (any matching shapes)."""
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        out = np.zeros(np.broadcast(x, y).shape)
        for a, kx, ky, ph in zip(self.amp_m, self.kx, self.ky, self.phase, strict=True):
            out += a * np.cos(kx * x + ky * y + ph)
        return out

    def grid(self, xs: NDArray[np.float64], ys: NDArray[np.float64]) -> NDArray[np.float64]:
        """Heights on the grid ys × xs (rows along y), by separable complex exponentials."""
        out = np.zeros((len(ys), len(xs)))
        for a, kx, ky, ph in zip(self.amp_m, self.kx, self.ky, self.phase, strict=True):
            if a != 0:  # (no bumps: nothing to sum)
                out += a * np.real(np.outer(np.exp(1j * (ky * ys + ph)), np.exp(1j * kx * xs)))
        return out


@dataclass(frozen=True, eq=False)
class Terrain:
    """A height grid and a friction map over the ground rectangle.

    ``heights_m[r, c]`` is the ground height at (x0 + c·grid, y0 + r·grid) (row index
    along y, as MuJoCo's height field). ``mu[r, c]`` and ``surface[r, c]`` hold the
    friction coefficient and the surface label of the cell whose lower-left corner is
    (x0 + c·cell, y0 + r·cell).
    """

    params: TerrainParams
    x0_m: float
    y0_m: float
    grid_m: float
    heights_m: NDArray[np.float64]
    friction_cell_m: float
    mu: NDArray[np.float64]
    surface: NDArray[np.int8]
    _waves: _Waves
    _rows_y_m: tuple[float, ...]
    _ruts_y_m: tuple[float, ...]
    _slope: float

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """(x0, x1, y0, y1) of the height grid."""
        nr, nc = self.heights_m.shape
        return (self.x0_m, self.x0_m + (nc - 1) * self.grid_m,
                self.y0_m, self.y0_m + (nr - 1) * self.grid_m)

    def height_at(self, x_m: NDArray[np.float64] | float,
                  y_m: NDArray[np.float64] | float) -> NDArray[np.float64]:
        """The generator's height (m) at any points: the exact sum the grid samples."""
        return _height(np.asarray(x_m, dtype=np.float64), np.asarray(y_m, dtype=np.float64),
                       self.params, self._waves, self._rows_y_m, self._ruts_y_m, self._slope)

    def friction_at(self, x_m: NDArray[np.float64] | float,
                    y_m: NDArray[np.float64] | float) -> NDArray[np.float64]:
        """μ at points (nearest cell; outside the map: the edge cells)."""
        c, r = self._cell(x_m, y_m)
        return self.mu[r, c]

    def surface_at(self, x_m: NDArray[np.float64] | float,
                   y_m: NDArray[np.float64] | float) -> NDArray[np.int8]:
        """Surface label (DRY_GRASS, WET_GRASS, MUD) at points."""
        c, r = self._cell(x_m, y_m)
        return self.surface[r, c]

    def _cell(self, x_m: NDArray[np.float64] | float,
              y_m: NDArray[np.float64] | float) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        nr, nc = self.mu.shape
        c = np.clip(((np.asarray(x_m) - self.x0_m) // self.friction_cell_m).astype(np.intp),
                    0, nc - 1)
        r = np.clip(((np.asarray(y_m) - self.y0_m) // self.friction_cell_m).astype(np.intp),
                    0, nr - 1)
        return c, r


def _height(x: NDArray[np.float64], y: NDArray[np.float64], p: TerrainParams, waves: _Waves,
            rows_y: tuple[float, ...], ruts_y: tuple[float, ...],
            slope: float) -> NDArray[np.float64]:
    h = waves.at(x, y) + slope * y + np.zeros_like(x)
    for yr in ruts_y:
        h -= p.rut_depth_m * np.exp(-0.5 * ((y - yr) / (p.rut_width_m / 2.355)) ** 2)
    for yr in rows_y:
        h += p.ridge_height_m * np.exp(-0.5 * ((y - yr) / (p.ridge_width_m / 2.355)) ** 2)
    return h


def _height_grid(xs: NDArray[np.float64], ys: NDArray[np.float64], p: TerrainParams,
                 waves: _Waves, rows_y: tuple[float, ...], ruts_y: tuple[float, ...],
                 slope: float) -> NDArray[np.float64]:
    """:func:`_height` on the grid ys × xs; the across-row profile is computed once."""
    zero_x = np.zeros(1)
    profile = _height(zero_x[None, :], ys[:, None], p, _Waves(*(np.zeros(0),) * 4),
                      rows_y, ruts_y, slope)
    return waves.grid(xs, ys) + profile


def make_terrain(world: World, params: TerrainParams, seed: int) -> Terrain:
    """Generate the terrain of ``world`` (seeded: same seed, same ground and friction)."""
    rng = np.random.default_rng([seed, 0x7E44A1])
    cx, cy = world.ground_center_m
    hx, hy = world.ground_half_m
    g = params.grid_m
    nc, nr = int(np.ceil(2 * hx / g)) + 1, int(np.ceil(2 * hy / g)) + 1
    x0, y0 = cx - (nc - 1) * g / 2, cy - (nr - 1) * g / 2
    xs, ys = x0 + g * np.arange(nc), y0 + g * np.arange(nr)
    waves = _Waves.random(rng, 64, params.bump_wavelength_min_m, params.bump_wavelength_max_m,
                          params.bump_rms_m)
    slope = float(np.tan(params.cross_slope_rad)) * float(rng.choice([-1.0, 1.0]))
    if world.alleys_y_m:
        lanes = world.alleys_y_m
    else:  # an open field: tractor tramlines at a seeded offset
        s = params.tramline_spacing_m
        off = rng.uniform(0, s)
        lanes = tuple(float(v) for v in np.arange(y0 + off, y0 + 2 * hy, s))
    ruts = tuple(y + side * params.rut_gauge_m / 2 for y in lanes for side in (-1, 1))
    rows = world.rows_y_m
    heights = _height_grid(xs, ys, params, waves, rows, ruts, slope)
    # friction: two smooth fields, one picks the surface (by area fraction), one μ inside it
    fc = params.friction_cell_m
    fnc, fnr = int(np.ceil(2 * hx / fc)), int(np.ceil(2 * hy / fc))
    fxs, fys = x0 + fc * (np.arange(fnc) + 0.5), y0 + fc * (np.arange(fnr) + 0.5)
    lam = params.patch_size_m
    pick = _Waves.random(rng, 24, lam, 4 * lam, 1.0).grid(fxs, fys)
    within = _Waves.random(rng, 24, lam / 2, 2 * lam, 1.0).grid(fxs, fys)
    rank = np.argsort(np.argsort(pick, axis=None)).reshape(pick.shape) / pick.size
    surface = np.full(pick.shape, DRY_GRASS, dtype=np.int8)
    surface[rank >= 1 - params.mud_fraction - params.wet_fraction] = WET_GRASS
    surface[rank >= 1 - params.mud_fraction] = MUD
    u = np.argsort(np.argsort(within, axis=None)).reshape(within.shape) / within.size
    lo = np.choose(surface, [params.mu_dry_min, params.mu_wet_min, params.mu_mud_min])
    hi = np.choose(surface, [params.mu_dry_max, params.mu_wet_max, params.mu_mud_max])
    mu = lo + (hi - lo) * u
    return Terrain(params, float(x0), float(y0), g, heights, fc, mu, surface, waves, rows,
                   ruts, slope)


def with_terrain(world: World, params: TerrainParams | None, seed: int) -> World:
    """``world`` with its terrain generated (unchanged when ``params`` asks for none)."""
    if params is None or not params.active:
        return world
    return replace(world, terrain=make_terrain(world, params, seed))
