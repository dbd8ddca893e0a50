"""Camera effects: image motion from the pinhole geometry, blur that grows with speed,
canopy shade where the sun is blocked, lagging auto-exposure, noise that grows in the dark."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from mario_description.worlds import Tree, make_world
from mario_sim import camera_effects as fx
from mario_sim import conditions as cnd
from mario_sim.camera_model import preset
from mario_sim.errors import SimConfigError
from mario_sim.physics import MarioPhysics
from mario_sim.twin import Twin, TwinParams

CAM = preset("vga")


def _project(p_cam: np.ndarray) -> np.ndarray:
    return np.array([CAM.f_px * p_cam[0] / p_cam[2] + CAM.cu_px,
                     CAM.f_px * p_cam[1] / p_cam[2] + CAM.cv_px])


def test_image_flow_is_the_motion_of_projected_static_points():
    rng = np.random.default_rng(0)
    v, w = np.array([0.1, -0.05, 0.5]), np.array([0.05, 0.3, -0.2])
    dt = 1e-5
    for _ in range(20):
        p = np.array([rng.uniform(-2, 2), rng.uniform(-1, 1), rng.uniform(1, 10)])
        # a camera moving with (v, ω) sees a static point move by −v − ω × p
        p2 = p + dt * (-v - np.cross(w, p))
        expected = (_project(p2) - _project(p)) / dt
        x = np.array([[p[0] / p[2]]], dtype=np.float32)
        y = np.array([[p[1] / p[2]]], dtype=np.float32)
        du, dv = fx.image_flow_px_s(np.array([[p[2]]], dtype=np.float32), x, y, CAM.f_px, v, w)
        np.testing.assert_allclose([du[0, 0], dv[0, 0]], expected, rtol=1e-3, atol=1e-2)


@pytest.fixture(scope="module")
def frame():
    p = MarioPhysics(make_world("flat"), CAM)
    p.command(np.zeros(4), np.zeros(4))
    p.step(100)
    (left, _), (depth, _) = p.render_stereo_depth()
    p.close()
    return left.mean(axis=2).astype(np.float32), depth


def test_depth_read_with_the_image_is_the_pinhole_ground_distance(frame):
    _, depth = frame
    # the flat ground seen down the centre column: Z = f·h / (v − c_v) for a level camera at
    # height h, so Z·(v − c_v)/f is the same h on every row
    rows = np.array([300, 330, 360])
    z = depth[rows, int(CAM.cu_px)]
    height = z * (rows - CAM.cv_px) / CAM.f_px
    assert np.ptp(height) < 0.02 * height.mean()
    assert 0.3 < height.mean() < 1.0


def test_motion_blur_grows_with_speed(frame):
    img, depth = frame
    x, y = fx.pixel_rays(CAM.width_px, CAM.height_px, CAM.f_px, CAM.cu_px, CAM.cv_px)
    exposure_s = 0.008
    sharp, streak = [], []
    for speed in (0.0, 0.5, 1.0, 2.0):
        du, dv = fx.image_flow_px_s(depth, x, y, CAM.f_px, np.array([0.0, 0.0, speed]),
                                    np.array([0.0, 0.4 * speed, 0.0]))
        du, dv = du * exposure_s, dv * exposure_s
        streak.append(float(np.percentile(np.hypot(du, dv), 95)))
        sharp.append(fx.sharpness(fx.motion_blur(img, du, dv)))
    assert sharp[0] == pytest.approx(fx.sharpness(img))  # no motion: no blur
    assert all(a > b for a, b in itertools.pairwise(sharp))
    assert streak[2] == pytest.approx(2 * streak[1], rel=1e-3)  # streak ∝ speed
    assert sharp[-1] < 0.8 * sharp[0]


def test_shade_falls_where_the_sun_is_blocked_by_a_canopy():
    tree = Tree(5.0, 5.0, 0.08, 1.2, 0.8)
    shade = fx.ShadeMap.from_trees((tree,), (0.0, 12.0, 0.0, 12.0),
                                   np.random.default_rng(0), leaf_gaps=0.0)
    centre = np.array([5.0, 5.0, 1.2 + 0.56])
    under = centre - centre[2] / fx.SUN_DIR[2] * fx.SUN_DIR  # down the sunlight to z = 0
    assert under[2] == pytest.approx(0.0)
    assert shade.at(under[None, None, :].astype(np.float32))[0, 0] > 0.9
    # three metres beside the tree, in open sun
    sunny = np.array([[[5.0 + 3.0, 5.0, 0.0]]], dtype=np.float32)
    assert shade.at(sunny)[0, 0] < 0.05


def test_shade_on_pixels_equals_the_shade_at_the_pixels_world_points():
    """The per-pixel shortcut against its definition: world points, then the map lookup."""
    trees = tuple(Tree(2.0 + 1.5 * k, 4.0 + (k % 2), 0.08, 1.0, 0.7) for k in range(5))
    shade = fx.ShadeMap.from_trees(trees, (-2.0, 14.0, -2.0, 14.0), np.random.default_rng(3))
    x, y = fx.pixel_rays(CAM.width_px, CAM.height_px, CAM.f_px, CAM.cu_px, CAM.cv_px)
    rng = np.random.default_rng(4)
    depth = rng.uniform(0.5, 12.0, x.shape).astype(np.float32)
    yaw, pitch = 0.4, 0.25  # a camera 0.8 m up, looking along +x and down a little
    cz, sz, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    fwd = np.array([cz * cp, sz * cp, -sp])
    right = np.array([sz, -cz, 0.0])
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([right, np.cross(fwd, right), fwd])  # optical x, y, z
    pose[:3, 3] = [1.0, 3.0, 0.8]
    pts = fx.world_points(depth, x, y, pose)
    fast, z = shade.on_pixels(depth, x, y, pose)
    np.testing.assert_allclose(z, pts[..., 2], atol=2e-4)
    reference = shade.at(pts)
    assert 0.05 < np.mean(reference > 0.5) < 0.95  # some pixels shaded, some not
    np.testing.assert_allclose(fast, reference, atol=0.02)
    assert np.mean(np.abs(fast - reference) > 1e-3) < 0.01


def test_auto_exposure_lags_a_brightness_step_by_its_time_constant():
    ae = fx.AutoExposure(tau_s=0.5)
    assert ae.update(1.0, 0.1) == 1.0  # starts settled
    gains = [ae.update(2.0, 0.1) for _ in range(5)]  # 0.5 s after the step
    assert gains[-1] == pytest.approx(1.0 + (1 - math.exp(-1)), rel=1e-6)
    assert all(a < b for a, b in itertools.pairwise(gains))


def test_noise_grows_in_the_dark_and_with_the_exposure_gain():
    lit, dark = fx.noise_sigma(np.float32(200), 1.0, 2.0, 6.0), fx.noise_sigma(
        np.float32(20), 1.0, 2.0, 6.0)
    assert dark > lit > 2.0
    assert fx.noise_sigma(np.float32(20), 2.0, 2.0, 6.0) == pytest.approx(2 * dark)


def test_pixel_noise_is_standard_normal_and_independent_from_pixel_to_pixel():
    raw = fx.pixel_noise(np.random.default_rng(1), (720, 1280))
    assert raw.dtype == np.float32 and raw.shape == (720, 1280)
    z = raw.astype(np.float64)
    assert abs(z.mean()) < 0.005 and z.std() == pytest.approx(1.0, abs=0.005)
    # the normal distribution's 1- and 2-sigma shares (68.27 %, 95.45 %)
    assert np.mean(np.abs(z) < 1) == pytest.approx(0.6827, abs=0.002)
    assert np.mean(np.abs(z) < 2) == pytest.approx(0.9545, abs=0.002)
    assert abs(np.corrcoef(z[:, 1:].ravel(), z[:, :-1].ravel())[0, 1]) < 0.005
    again = fx.pixel_noise(np.random.default_rng(1), (720, 1280))
    assert np.array_equal(again, raw)  # seeded
    assert not np.array_equal(fx.pixel_noise(np.random.default_rng(2), (4, 4)), again[:4, :4])


def test_noise_on_a_grey_image_has_the_asked_std_and_stays_in_range():
    rng = np.random.default_rng(0)
    grey = fx.add_noise_u8(np.full((400, 600), 100, np.uint8), 2.0, rng)
    assert grey.dtype == np.uint8
    # floor(100 + n): the spread of n (plus 1/12 grey level² of truncation), mean 100 - 0.5
    assert grey.astype(float).std() == pytest.approx(np.sqrt(4 + 1 / 12), abs=0.02)
    assert grey.mean() == pytest.approx(99.5, abs=0.02)
    ends = fx.add_noise_u8(np.array([[0, 255]] * 1000, np.uint8), 5.0, rng)
    assert ends.min() == 0 and ends.max() == 255  # clipped, not wrapped around


@pytest.mark.slow
def test_field_camera_frames_differ_from_ideal_only_by_the_effects():
    frames = {}
    for c in ("ideal", "field"):
        twin = Twin(TwinParams(world="orchard", conditions=c, camera="vga", row_length_m=20.0,
                               image_noise_std=0.0,
                               condition_overrides={"dark_noise_std": 0.0} if c == "field"
                               else {}))
        while (out := twin.tick()).stereo is None:
            twin.command(np.zeros(4), np.zeros(4))
        frames[c] = out.stereo[0].astype(float)
        twin.close()
    # same scene, similar brightness (auto-exposure settled), but shaded patches differ
    assert abs(frames["field"].mean() - frames["ideal"].mean()) < 25
    assert np.mean(np.abs(frames["field"] - frames["ideal"])) > 1.0


def test_the_lens_residual_moves_a_point_radially_by_k1_r_cubed_and_leaves_the_centre():
    """A bright dot drawn where the pinhole puts a point appears where (x, y)·(1 + k₁r²)
    puts it (to a tenth of a pixel, by the intensity centroid); at the principal point it
    does not move."""
    k1 = 0.002
    lens = fx.LensResidual(CAM.width_px, CAM.height_px, CAM.f_px, CAM.cu_px, CAM.cv_px, k1)
    u, v = np.meshgrid(np.arange(CAM.width_px), np.arange(CAM.height_px))
    for x, y in ((0.0, 0.0), (0.8, 0.45), (-0.7, -0.4), (0.5, -0.2)):
        u0, v0 = CAM.cu_px + CAM.f_px * x, CAM.cv_px + CAM.f_px * y
        dot = np.exp(-((u - u0) ** 2 + (v - v0) ** 2) / (2 * 1.5 ** 2)).astype(np.float32)
        seen = lens.apply(dot)
        centroid = np.array([(seen * u).sum(), (seen * v).sum()]) / seen.sum()
        scale = 1.0 + k1 * (x * x + y * y)
        expected = np.array([CAM.cu_px + CAM.f_px * x * scale, CAM.cv_px + CAM.f_px * y * scale])
        np.testing.assert_allclose(centroid, expected, atol=0.1)
    assert 0.5 < lens.corner_shift_px < 2.0       # about a pixel at a VGA corner


def test_the_lens_residual_is_off_unless_asked_and_refused_when_absurd():
    for name in cnd.PRESETS:
        assert cnd.resolve(name).lens_distortion_k1 == 0.0   # no preset invents a lens
    assert cnd.resolve("ideal", {"lens_distortion_k1": 0.002}).camera_effects
    with pytest.raises(SimConfigError, match="lens_distortion_k1"):
        cnd.resolve("ideal", {"lens_distortion_k1": 0.1})


def test_the_twins_pair_carries_the_lens_residual_at_the_edges_not_at_the_centre():
    """The same first pair on the flat world, noise off, without and with k₁ = 0.002: the
    centre of the image is the same to a grey level, the borders are not."""
    frames = []
    for k1 in (0.0, 0.002):
        twin = Twin(TwinParams(world="flat", camera="vga", image_noise_std=0.0,
                               condition_overrides={"lens_distortion_k1": k1}))
        while (out := twin.tick()).stereo is None:
            twin.command(np.zeros(4), np.zeros(4))
        frames.append(out.stereo[0].astype(float))
        twin.close()
    plain, lens = frames
    cu, cv = int(CAM.cu_px), int(CAM.cv_px)
    centre = np.s_[cv - 10:cv + 10, cu - 10:cu + 10]
    assert np.mean(np.abs(lens[centre] - plain[centre])) < 1.0
    assert np.mean(np.abs(lens[-40:] - plain[-40:])) > 2 * np.mean(
        np.abs(lens[centre] - plain[centre])) + 0.5
