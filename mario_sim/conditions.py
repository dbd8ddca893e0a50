"""Field-condition presets of the twin: rough ground, friction patches, an imperfect robot,
magnetic disturbance and camera effects, as one flat bundle of numbers (pure).

``ideal`` is the twin as it was before conditions existed (a flat uniform plane with
μ 0.9, a perfectly built robot, constant light); ``field`` is a plausible orchard floor
and a hand-built MARIO; ``harsh`` a wet, rutted orchard and a worn robot. Every field of
:class:`Conditions` can be overridden one by one (twin YAML: the same names). Everything
random is drawn from the twin's seed (see :func:`draw_imperfections`), so a seed gives the
same ground, friction map and robot every time. docs/sim.md documents the numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np
from numpy.typing import NDArray

from mario_description.worlds import TerrainParams
from mario_sim.errors import SimConfigError

_TERRAIN_FIELDS = tuple(f.name for f in fields(TerrainParams))
_GROUND = TerrainParams()  # the ideal ground: Conditions' ground defaults are its own


@dataclass(frozen=True)
class Conditions:
    """One preset: every number the twin's field conditions use (ideal values by default).

    Terrain fields have the names and meaning of :class:`mario_description.worlds.
    TerrainParams`. Robot imperfections are unknown to the base controller, which keeps
    its nominal wheel radius, zero steering offsets and perfect motors (as the real one did).
    """

    # --- ground (TerrainParams: the same names, its defaults) ---------------------------------
    bump_rms_m: float = _GROUND.bump_rms_m
    bump_wavelength_min_m: float = _GROUND.bump_wavelength_min_m
    bump_wavelength_max_m: float = _GROUND.bump_wavelength_max_m
    rut_depth_m: float = _GROUND.rut_depth_m
    rut_width_m: float = _GROUND.rut_width_m
    rut_gauge_m: float = _GROUND.rut_gauge_m
    ridge_height_m: float = _GROUND.ridge_height_m
    ridge_width_m: float = _GROUND.ridge_width_m
    cross_slope_rad: float = _GROUND.cross_slope_rad
    tramline_spacing_m: float = _GROUND.tramline_spacing_m
    wet_fraction: float = _GROUND.wet_fraction
    mud_fraction: float = _GROUND.mud_fraction
    patch_size_m: float = _GROUND.patch_size_m
    mu_dry_min: float = _GROUND.mu_dry_min
    mu_dry_max: float = _GROUND.mu_dry_max
    mu_wet_min: float = _GROUND.mu_wet_min
    mu_wet_max: float = _GROUND.mu_wet_max
    mu_mud_min: float = _GROUND.mu_mud_min
    mu_mud_max: float = _GROUND.mu_mud_max
    grid_m: float = _GROUND.grid_m
    friction_cell_m: float = _GROUND.friction_cell_m
    # --- the robot as built -----------------------------------------------------------------
    wheel_radius_error_max_frac: float = 0.0  # each wheel's true radius r·(1 + U(±max))
    servo_zero_offset_max_deg: float = 0.0    # each steering zero off by U(±max)
    servo_backlash_deg: float = 0.0           # play between servo horn and wheel
    motor_lag_s: float = 0.0                  # first-order lag of each wheel's speed loop
    command_delay_s: float = 0.0              # serial latency: commands act this much later
    encoder_rate_from_counts: float = 0.0     # 1: wheel rates are Δcounts/Δt, as the firmware
    # --- magnetic disturbance of the AHRS heading -------------------------------------------
    steel_post_spacing_m: float = 0.0         # orchard: steel trellis posts in the rows
    magnetic_heading_error_deg: float = 0.0   # heading error at magnetic_radius_m from a post
    magnetic_radius_m: float = 1.0            # beyond it the error falls off as (r0/d)³
    # --- light and camera -------------------------------------------------------------------
    sun_shadows: float = 0.0                  # 1: the sun casts canopy shadows
    light_variation: float = 0.0              # sun strength varies ±this fraction along x
    light_variation_wavelength_m: float = 20.0
    exposure_time_s: float = 0.0              # motion blur: streak = image speed × exposure
    auto_exposure_tau_s: float = 0.0          # exposure gain follows brightness with this lag
    dark_noise_std: float = 0.0               # extra noise std (grey levels) at full darkness
    lens_distortion_k1: float = 0.0           # radial distortion left after rectification

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                msg = f"conditions {f.name} must be finite and >= 0, got {value!r}"
                raise SimConfigError(msg)
        if self.wheel_radius_error_max_frac > 0.05:
            msg = (f"wheel_radius_error_max_frac {self.wheel_radius_error_max_frac} is over 5 %: "
                   "not a build tolerance")
            raise SimConfigError(msg)
        if self.servo_zero_offset_max_deg > 10 or self.servo_backlash_deg > 10:
            msg = "servo zero offsets and backlash over 10 deg are not an assembly error"
            raise SimConfigError(msg)
        if self.lens_distortion_k1 > 0.02:
            msg = (f"lens_distortion_k1 {self.lens_distortion_k1} is over 0.02: not what a "
                   "calibration leaves (0.002 moves a VGA corner by about 1 px)")
            raise SimConfigError(msg)
        if self.light_variation >= 1:
            msg = f"light_variation must be < 1 (a fraction), got {self.light_variation}"
            raise SimConfigError(msg)
        self.terrain()  # validate the ground numbers too

    def terrain(self) -> TerrainParams:
        """The ground part, for :func:`mario_description.worlds.make_world`."""
        try:
            return TerrainParams(**{name: float(getattr(self, name)) for name in _TERRAIN_FIELDS})
        except Exception as err:  # WorldSpecError: reported as a twin configuration error
            raise SimConfigError(str(err)) from err

    @property
    def camera_effects(self) -> bool:
        """True when any light or camera effect is on."""
        return (self.sun_shadows > 0 or self.light_variation > 0 or self.exposure_time_s > 0
                or self.auto_exposure_tau_s > 0 or self.dark_noise_std > 0
                or self.lens_distortion_k1 > 0)


#: What each preset changes from the ideal defaults (docs/sim.md gives the reasons).
PRESET_CHANGES: dict[str, dict[str, float]] = {
    "ideal": {},
    "field": {
        "bump_rms_m": 0.012, "rut_depth_m": 0.03, "ridge_height_m": 0.05,
        "cross_slope_rad": 0.015, "wet_fraction": 0.25, "mud_fraction": 0.08,
        "wheel_radius_error_max_frac": 0.01, "servo_zero_offset_max_deg": 0.65,
        "servo_backlash_deg": 0.325, "motor_lag_s": 0.04, "command_delay_s": 0.15,
        "encoder_rate_from_counts": 1.0,
        "steel_post_spacing_m": 10.0, "magnetic_heading_error_deg": 3.0,
        "sun_shadows": 1.0, "light_variation": 0.3, "exposure_time_s": 0.008,
        "auto_exposure_tau_s": 0.5, "dark_noise_std": 4.0,
    },
    "harsh": {
        "bump_rms_m": 0.025, "rut_depth_m": 0.06, "ridge_height_m": 0.08,
        "cross_slope_rad": 0.03, "wet_fraction": 0.35, "mud_fraction": 0.20,
        "wheel_radius_error_max_frac": 0.015, "servo_zero_offset_max_deg": 1.3,
        "servo_backlash_deg": 0.65, "motor_lag_s": 0.08, "command_delay_s": 0.2,
        "encoder_rate_from_counts": 1.0,
        "steel_post_spacing_m": 6.0, "magnetic_heading_error_deg": 6.0,
        "sun_shadows": 1.0, "light_variation": 0.5, "exposure_time_s": 0.016,
        "auto_exposure_tau_s": 1.0, "dark_noise_std": 8.0,
    },
}
PRESETS = tuple(PRESET_CHANGES)
CONDITION_FIELDS = tuple(f.name for f in fields(Conditions))


def resolve(name: str, overrides: dict[str, float] | None = None) -> Conditions:
    """Preset ``name`` with ``overrides`` (field name → value) applied one by one."""
    if name not in PRESET_CHANGES:
        msg = f"unknown conditions {name!r}; choose one of {list(PRESETS)}"
        raise SimConfigError(msg)
    values = dict(PRESET_CHANGES[name])
    for key, value in (overrides or {}).items():
        if key not in CONDITION_FIELDS:
            msg = f"unknown conditions field {key!r}; known: {sorted(CONDITION_FIELDS)}"
            raise SimConfigError(msg)
        values[key] = float(value)
    return replace(Conditions(), **values)


@dataclass(frozen=True)
class Imperfections:
    """The robot as built, drawn from the seed: per-wheel radius scale (4,), steering zero
    offsets (4,) rad, backlash rad, motor lag s."""

    wheel_radius_scale: NDArray[np.float64]
    steer_zero_offset_rad: NDArray[np.float64]
    steer_backlash_rad: float
    motor_lag_s: float

    def as_dict(self) -> dict[str, object]:
        """JSON-friendly summary (for drive reports)."""
        return {"wheel_radius_error_pct": [round(100 * (float(s) - 1), 4)
                                           for s in self.wheel_radius_scale],
                "steer_zero_offset_deg": [round(math.degrees(float(o)), 4)
                                          for o in self.steer_zero_offset_rad],
                "steer_backlash_deg": round(math.degrees(self.steer_backlash_rad), 4),
                "motor_lag_s": self.motor_lag_s}


def draw_imperfections(c: Conditions, seed: int) -> Imperfections:
    """Per-wheel radius errors and steering zero offsets, uniform within the preset's bounds."""
    rng = np.random.default_rng([seed, 0x1A9E])
    radius = 1 + rng.uniform(-1, 1, 4) * c.wheel_radius_error_max_frac
    offsets = rng.uniform(-1, 1, 4) * math.radians(c.servo_zero_offset_max_deg)
    return Imperfections(radius, offsets, math.radians(c.servo_backlash_deg), c.motor_lag_s)
