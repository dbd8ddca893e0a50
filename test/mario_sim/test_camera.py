"""The rendered stereo pair projects like the CameraInfo the twin publishes."""

from __future__ import annotations

import numpy as np
import pytest

from mario_description.worlds import World
from mario_sim.camera_model import PRESETS, preset
from mario_sim.errors import SimConfigError
from mario_sim.physics import MarioPhysics


def test_vga_is_hd720_at_half_scale():
    hd, vga = PRESETS["hd720"], PRESETS["vga"]
    assert (vga.width_px * 2, vga.height_px * 2) == (1344, 752) or vga.width_px == 672
    assert vga.f_px == pytest.approx(hd.f_px / 2)
    assert vga.p_matrix(right=True)[3] == pytest.approx(-vga.f_px * 0.120)


def test_unknown_preset_is_refused():
    with pytest.raises(SimConfigError, match="unknown camera preset"):
        preset("4k")


@pytest.mark.slow
def test_a_post_projects_where_the_pinhole_model_says(tmp_path):
    cam = preset("vga")
    # one dark post 4 m ahead and 0.5 m to the left of the robot on a plain field
    world = World("probe", (0.0, 0.0), (20.0, 20.0), 0, (), ((4.0, 0.5),))
    p = MarioPhysics(world, cam)
    p.step(50)
    left, right = (img.mean(axis=2) for img in p.render_stereo())
    row = 150  # above the horizon: post against the sky
    cols = [np.nonzero(img[row] < 80)[0] for img in (left, right)]
    # the post's axis (x = 4, y = 0.5) in each optical frame: camera at base (0.22, ±0.06)
    base_z = p.base_state().position_m[2]
    assert base_z > 0
    for side, found in zip((0.06, -0.06), cols, strict=True):
        z_fwd = 4.0 - 0.22
        x_right = -(0.5 - side)
        u = cam.cu_px + cam.f_px * x_right / z_fwd
        assert found.size > 0
        assert found.mean() == pytest.approx(u, abs=1.0)
    disparity = cols[0].mean() - cols[1].mean()
    assert disparity == pytest.approx(cam.f_px * 0.120 / (4.0 - 0.22), abs=0.5)


@pytest.mark.slow
def test_antialiasing_off_changes_only_the_edges():
    """render_msaa_samples 0 drops the multisampling: the same scene, edges not blended."""
    cam = preset("vga")
    world = World("probe", (0.0, 0.0), (20.0, 20.0), 0, (), ((4.0, 0.5),))
    images = {}
    for samples in (4, 0):
        p = MarioPhysics(world, cam, render_msaa_samples=samples)
        assert p.model.vis.quality.offsamples == samples
        p.step(50)
        images[samples] = p.render_stereo()[0].astype(int).mean(axis=2)
    differs = np.abs(images[4] - images[0]) > 2
    assert differs.any(), "multisampling had no effect on the rendered image"
    assert differs.mean() < 0.05, "more than the edges changed"


def test_an_unsupported_sample_count_is_refused():
    from mario_sim.twin import TwinParams

    with pytest.raises(SimConfigError, match="render_msaa_samples"):
        TwinParams(render_msaa_samples=3)
