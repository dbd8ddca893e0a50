"""Sky-view GPS: ray-cast geometry, solution by open sky, honest covariance, seeded."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mario_description.worlds import OrchardParams, Tree, orchard
from mario_sim.errors import SimConfigError
from mario_sim.gps_model import (
    COVARIANCE_TYPE_DIAGONAL_KNOWN,
    COVARIANCE_TYPE_UNKNOWN,
    STATUS_GBAS_FIX,
    STATUS_NO_FIX,
    SkyView,
    SkyViewGps,
    SkyViewParams,
    sky_view_receiver,
)
from mario_sim.sensor_models import GeodeticDatum

_ANTENNA = np.array([0.0, 0.0, 0.6])


def _tree(x: float, y: float, r: float, height: float = 1.2) -> Tree:
    return Tree(x, y, 0.08, height, r)


def test_a_canopy_overhead_blocks_its_cone_of_sky() -> None:
    """A canopy ellipsoid straight above the antenna hides the cone of directions that meet
    it; the rays are uniform in solid angle, so the blocked fraction is that cone's share."""
    params = SkyViewParams(foliage_margin_m=0.0, rays=2048)
    r = 0.5
    tree = _tree(0.0, 0.0, r, height=4.0)  # canopy centre 4.35 m up, semi-axes 0.5, 0.5, 0.55
    sky = SkyView((tree,), params)
    z_c = 4.0 + 0.7 * r - _ANTENNA[2]
    # Cone tangent to the ellipsoid (a, a, c) seen from its axis at distance z_c:
    # tan²θ = a² / (z_c² − c²).
    a, c = r, 1.1 * r
    cos_theta = 1.0 / math.sqrt(1.0 + a * a / (z_c * z_c - c * c))
    z0 = math.sin(math.radians(params.elevation_mask_deg))
    expected = (1.0 - cos_theta) / (1.0 - z0)
    blocked = 1.0 - sky.open_fraction(_ANTENNA)
    assert blocked == pytest.approx(expected, abs=2.0 / params.rays)
    # Beside the antenna, lower than the elevation mask: it hides nothing.
    low = SkyView((_tree(12.0, 0.0, 0.5, height=0.5),), params)
    assert low.open_fraction(_ANTENNA) == 1.0


def test_open_sky_gives_rtk_and_dense_canopy_no_fix() -> None:
    rng = np.random.default_rng(1)
    gps = SkyViewGps((), rng)
    readings = [gps.measure(0.2 * k, np.zeros(3)) for k in range(50)]
    # Float while the receiver resolves its ambiguities, then RTK fixed.
    assert readings[0].quality == "float"
    assert all(r.quality == "rtk" for r in readings[15:])
    rtk = readings[-1]
    assert rtk.status == STATUS_GBAS_FIX and rtk.covariance_type == COVARIANCE_TYPE_DIAGONAL_KNOWN
    assert rtk.horizontal_std_m == pytest.approx(0.015)
    err = np.array([r.enu_m[:2] for r in readings[15:]])
    assert np.abs(err).max() < 0.06  # cm-level
    # A dense canopy: trees every 1.5 m in every direction with 1 m canopies.
    grid = tuple(_tree(x, y, 1.0) for x in np.arange(-9, 9.1, 1.5) for y in np.arange(-9, 9.1, 1.5)
                 if math.hypot(x, y) > 0.9)
    dense = SkyViewGps(grid, np.random.default_rng(1))
    r = dense.measure(0.0, np.zeros(3))
    assert dense.sky.open_fraction(_ANTENNA) < 0.2
    assert r.quality == "none" and r.status == STATUS_NO_FIX
    assert r.covariance_type == COVARIANCE_TYPE_UNKNOWN and np.isnan(r.enu_m).all()


def test_orchard_rtk_at_the_headland_none_deep_in_the_row() -> None:
    world = orchard(OrchardParams())
    gps = SkyViewGps(world.trees, np.random.default_rng(2))
    sky = gps.sky
    p = gps.params
    # The headland turn (1.5 m beyond the row ends) and the open field: RTK.
    assert sky.open_fraction(np.array([79.5, 1.5, 0.6])) >= p.rtk_min_open
    assert sky.open_fraction(np.array([-8.0, 0.0, 0.6])) >= p.rtk_min_open
    # In the alley's mouth: degraded, not fixed.
    mouth = sky.open_fraction(np.array([78.0, 0.0, 0.6]))
    assert p.single_min_open <= mouth < p.rtk_min_open
    # Deep in the row: no fix.
    for x in (10.0, 39.0, 70.0):
        assert sky.open_fraction(np.array([x, 0.0, 0.6])) < p.single_min_open


def test_degraded_fixes_say_so_and_their_bias_wanders_slowly() -> None:
    params = SkyViewParams(rtk_min_open=1.0, float_min_open=0.0,
                           single_min_open=0.0, rtk_acquire_s=1e9)
    gps = SkyViewGps((), np.random.default_rng(3), params)
    readings = [gps.measure(0.2 * k, np.zeros(3)) for k in range(3000)]
    assert {r.quality for r in readings} == {"float"}
    std = math.hypot(params.float_std_m, params.float_bias_std_m)
    assert readings[0].horizontal_std_m == pytest.approx(std)
    e = np.array([r.enu_m[0] for r in readings])
    assert np.std(e) == pytest.approx(std, rel=0.35)  # the reported figure is honest
    # The multipath bias wanders with tau = 30 s: consecutive errors (0.2 s) are correlated
    # well beyond white noise; errors 100 s apart are not.
    corr = np.corrcoef(e[:-1], e[1:])[0, 1]
    expected = params.float_bias_std_m ** 2 / std ** 2 * math.exp(-0.2 / params.bias_tau_s)
    assert corr == pytest.approx(expected, abs=0.08)
    assert abs(np.corrcoef(e[:-500], e[500:])[0, 1]) < 0.3


def test_seeded_and_model_names_checked() -> None:
    world = orchard(OrchardParams(row_length_m=20.0))
    datum = GeodeticDatum()
    a = sky_view_receiver("sky_view", world.trees, datum, np.random.default_rng(5))
    b = sky_view_receiver("sky_view", world.trees, datum, np.random.default_rng(5))
    assert a is not None and b is not None
    for k in range(20):
        pos = np.array([-3.0 + 0.1 * k, 0.0, 0.0])
        ra, ga = a.measure_geodetic(0.2 * k, pos)
        rb, gb = b.measure_geodetic(0.2 * k, pos)
        assert ra.quality == rb.quality
        np.testing.assert_array_equal(ga, gb)
    assert sky_view_receiver("perfect", world.trees, datum, np.random.default_rng(5)) is None
    with pytest.raises(SimConfigError, match="gps_model"):
        sky_view_receiver("sky", world.trees, datum, np.random.default_rng(5))


@pytest.mark.slow
def test_twin_publishes_sky_view_fixes_at_the_spawn() -> None:
    """The hook in the twin: a spawn in an orchard alley's mouth gets no RTK fix."""
    from mario_sim.twin import Twin, TwinParams

    twin = Twin(TwinParams(world="orchard", rows=2, row_length_m=10.0, gps_model="sky_view"))
    out = twin.tick()
    while out.gps is None:
        out = twin.tick()
    reading = out.gps_reading
    assert reading is not None and reading.quality in {"none", "single", "float"}
    assert (math.isnan(out.gps[0]) if reading.quality == "none"
            else abs(out.gps[0] - GeodeticDatum().latitude_deg) < 1e-3)
