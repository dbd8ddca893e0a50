"""The drive report's terrain figure is drawn from the world the twin built."""

from __future__ import annotations

import numpy as np
import pytest

from mario_tools.plots.terrain import twin_world, write_drive_terrain


def test_twin_world_is_the_drives_world_with_its_conditions():
    world, conditions, seed = twin_world({"twin.world": "orchard", "twin.seed": 4,
                                          "twin.conditions": "field", "twin.camera": "off",
                                          "twin.row_length_m": 20.0, "route.route": "x"})
    assert (conditions, seed) == ("field", 4)
    assert world.terrain is not None and world.terrain.params.rough
    assert world.posts  # the field orchard's steel posts
    ideal, _, _ = twin_world({"twin.world": "orchard", "twin.conditions": "ideal"})
    assert ideal.terrain is None


@pytest.mark.parametrize("conditions", ["ideal", "field"])
def test_terrain_figure_is_written_for_each_preset(tmp_path, conditions):
    path = np.column_stack([np.linspace(0, 10, 50), np.zeros(50)])
    [out] = write_drive_terrain(tmp_path, {"twin.world": "flat",
                                           "twin.conditions": conditions}, path)
    assert out.name == f"terrain_{conditions}.png"
    assert out.stat().st_size > 10_000
