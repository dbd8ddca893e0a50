"""Stereo VO on synthetic stereo with known motion, degraded frames and bad input."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from mario_vo.camera import StereoCamera
from mario_vo.errors import StereoImageError
from mario_vo.geometry import rotation_angle_rad
from mario_vo.odometry import StereoOdometry, to_gray
from mario_vo.synthetic import CorridorRenderer, CorridorScene, motion_poses, true_increment

CAM = StereoCamera.zed_vga()
STEP = np.array([0.02, 0.0, 0.12])        # 12 cm forward, 2 cm right per frame
TURN = np.array([0.0, 0.015, 0.0])        # 0.86 deg per frame about the optical y axis


@pytest.fixture(scope="module")
def renderer() -> CorridorRenderer:
    return CorridorRenderer(CorridorScene(seed=4), CAM)


@pytest.fixture(scope="module")
def poses() -> list[np.ndarray]:
    return motion_poses(5, STEP, TURN)


@pytest.fixture(scope="module")
def pairs(renderer: CorridorRenderer, poses: list[np.ndarray]) -> list:
    """The five pairs rendered once (1 grey level of noise); other tests degrade copies."""
    rng = np.random.default_rng(7)
    return [renderer.render_pair(p, 1.0, rng) for p in poses]


def _degrade(img: np.ndarray, noise: float, blur: float, rng: np.random.Generator) -> np.ndarray:
    out = img.astype(np.float64)
    if blur > 0.0:
        out = cv2.GaussianBlur(out, (0, 0), blur)
    if noise > 0.0:
        out = out + rng.normal(0.0, noise, out.shape)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def _run(pairs: list, noise: float = 0.0, blur: float = 0.0) -> list:
    rng = np.random.default_rng(9)
    vo = StereoOdometry(CAM)
    return [vo.process(_degrade(lft, noise, blur, rng), _degrade(rgt, noise, blur, rng))
            for lft, rgt in pairs]


@pytest.fixture(scope="module")
def clean(pairs: list) -> list:
    return _run(pairs)


def test_increments_match_the_true_motion(clean: list, poses: list[np.ndarray]) -> None:
    """Tolerance: with ~130 inliers at 0.4 px and depths of 1-10 m the translation is good to
    a few mm (measured 1-2 mm); 6 mm = 5 % of the 12 cm step and 2 mrad (measured 0.3) still
    fail a sign error, a wrong baseline or a transposed rotation (errors of 10+ cm / 15+ mrad)."""
    assert clean[0].failed and "initialising" in clean[0].reason
    for k in range(1, len(poses)):
        res = clean[k]
        assert not res.failed, res.reason
        gt = true_increment(poses[k - 1], poses[k])
        assert np.linalg.norm(res.T_k[:3, 3] - gt[:3, 3]) < 0.006
        assert rotation_angle_rad(res.T_k[:3, :3] @ gt[:3, :3].T) < 0.002
        assert res.inlier_pct > 70.0
        assert res.matches >= 50
        assert res.reprojection_error_px < 1.0
        assert np.all(np.isfinite(res.covariance))
        assert np.all(np.linalg.eigvalsh(res.covariance) > 0)


def test_chained_pose_follows_the_camera(clean: list, poses: list[np.ndarray]) -> None:
    final = clean[-1].pose
    assert np.linalg.norm(final[:3, 3] - poses[-1][:3, 3]) < 0.02


def test_covariance_is_plausible(clean: list, poses: list[np.ndarray]) -> None:
    """The 1-sigma translation from the covariance is within a factor ~10 of the real error."""
    for k in range(1, len(poses)):
        res = clean[k]
        sigma_t = np.sqrt(np.trace(res.covariance[:3, :3]))
        err = np.linalg.norm(res.T_k[:3, 3] - true_increment(poses[k - 1], poses[k])[:3, 3])
        assert 1e-4 < sigma_t < 0.02
        assert err < 10 * sigma_t + 0.002


@pytest.mark.parametrize("noise, blur", [(12.0, 0.0), (3.0, 2.5)])
def test_degraded_frames_lower_inliers_and_raise_reprojection_error(
        pairs: list, clean: list, noise: float, blur: float) -> None:
    bad = _run(pairs[:3], noise=noise, blur=blur)
    good_in = np.mean([r.inlier_pct for r in clean[1:3]])
    good_eps = np.mean([r.reprojection_error_px for r in clean[1:3]])
    # measured: clean 91-93 % / 0.35-0.37 px; noise 12: 57-75 % / 0.68-0.71 px;
    # blur 2.5 + noise 3: 63-66 % / 0.71-0.77 px (VO still solves these frames)
    assert not any(r.failed for r in bad[1:])
    assert np.mean([r.inlier_pct for r in bad[1:]]) < good_in - 5.0
    assert np.mean([r.reprojection_error_px for r in bad[1:]]) > good_eps * 1.2


def test_bad_frames_fail_with_a_reason_and_keep_the_pose(pairs: list,
                                                         poses: list[np.ndarray]) -> None:
    vo = StereoOdometry(CAM)
    vo.process(*pairs[0])
    good = vo.process(*pairs[1])
    assert not good.failed
    pose = good.pose.copy()
    black = np.zeros((CAM.height, CAM.width), np.uint8)
    blank = np.full((CAM.height, CAM.width), 128, np.uint8)
    small = np.ascontiguousarray(pairs[2][1][:-8])
    cases = [((black, pairs[2][1]), "black left"), ((pairs[2][0], blank), "blank right"),
             ((pairs[2][0], small), "size mismatch"),
             ((small, small), "does not match the camera")]
    for (left, right), word in cases:
        res = vo.process(left, right)
        assert res.failed and word in res.reason, res.reason
        np.testing.assert_array_equal(res.pose, pose)
        np.testing.assert_array_equal(res.T_k, np.eye(4))
    # matching restarts cleanly: the next pair initialises, the one after estimates again
    res = vo.process(*pairs[3])
    assert res.failed and "initialising" in res.reason
    np.testing.assert_array_equal(res.pose, pose)
    res = vo.process(*pairs[4])
    assert not res.failed
    gt = true_increment(poses[3], poses[4])
    assert np.linalg.norm(res.T_k[:3, 3] - gt[:3, 3]) < 0.006


def test_unrelated_frames_fail_without_moving_the_pose(renderer: CorridorRenderer) -> None:
    """Two different textures seen from the same place: the circular matches that survive
    (measured 52 of the sparse set) agree on no motion, so the frame fails."""
    rng = np.random.default_rng(2)
    other = CorridorRenderer(CorridorScene(seed=99), CAM)
    vo = StereoOdometry(CAM)
    vo.process(*renderer.render_pair(np.eye(4), 1.0, rng))
    res = vo.process(*other.render_pair(np.eye(4), 1.0, rng))
    assert res.failed
    assert "too few" in res.reason or "no consistent" in res.reason
    np.testing.assert_array_equal(res.pose, np.eye(4))


def test_camera_model_change_restarts(pairs: list) -> None:
    vo = StereoOdometry(CAM)
    pair = pairs[0]
    vo.process(*pair)
    changed = StereoCamera(CAM.f_px * 1.01, CAM.cu_px, CAM.cv_px, CAM.baseline_m, CAM.width,
                           CAM.height)
    res = vo.process(*pair, camera=changed)
    assert res.failed and "camera model changed" in res.reason
    assert vo.camera == changed


def test_to_gray_accepts_rgb_and_rejects_floats() -> None:
    rgb = np.zeros((20, 30, 3), np.uint8)
    rgb[..., 0] = 255
    assert to_gray(rgb, "rgb8")[0, 0] == 76          # 0.299 * 255
    assert to_gray(rgb, "bgr8")[0, 0] == 29          # 0.114 * 255
    with pytest.raises(StereoImageError, match="float64"):
        to_gray(np.zeros((20, 30)))


def test_sudden_motion_change_falls_back_to_the_sparse_pass(renderer: CorridorRenderer) -> None:
    """Two steady frames, then a jerk (stop and turn 0.06 rad = 20 px of flow at VGA, beyond
    the 6 px constant-velocity window): the sparse pass must take over and get it right."""
    from mario_vo.geometry import make_transform, so3_exp

    rng = np.random.default_rng(5)
    poses = motion_poses(3, STEP, np.zeros(3))
    poses.append(poses[-1] @ make_transform(so3_exp(np.array([0.0, 0.06, 0.0])), np.zeros(3)))
    vo = StereoOdometry(CAM)
    results = [vo.process(*renderer.render_pair(p, 1.0, rng)) for p in poses]
    for k in (1, 2, 3):
        assert not results[k].failed, results[k].reason
        gt = true_increment(poses[k - 1], poses[k])
        assert np.linalg.norm(results[k].T_k[:3, 3] - gt[:3, 3]) < 0.006
        assert rotation_angle_rad(results[k].T_k[:3, :3] @ gt[:3, :3].T) < 0.002


@pytest.mark.slow
def test_on_rendered_twin_frames() -> None:
    """Frames of the MuJoCo twin's orchard (mario_sim renders them).
    Measured: 1.3 mm median / 2.4 mm max translation error per 3-5 cm step, 0.6 mrad."""
    from mario_sim import stereo_scenes as scenes
    seq = scenes.render_stereo_sequence("vga", 3, 0)
    vo = StereoOdometry(CAM)
    vo.process(seq[0][0], seq[0][1])
    for k in range(1, len(seq)):
        res = vo.process(seq[k][0], seq[k][1])
        assert not res.failed, res.reason
        gt = true_increment(seq[k - 1][2], seq[k][2])
        assert np.linalg.norm(res.T_k[:3, 3] - gt[:3, 3]) < 0.006
        assert rotation_angle_rad(res.T_k[:3, :3] @ gt[:3, :3].T) < 0.003


def test_a_blurred_frame_fails_and_vo_resumes(pairs: list, poses: list[np.ndarray]) -> None:
    """Gaussian blur of 10 px leaves a few hundred weak features that match nothing
    (measured: 2 sparse matches): a failure with a reason, the pose kept, and estimates again
    two pairs later (the blurred pair is the reference of the first one after it)."""
    rng = np.random.default_rng(8)
    vo = StereoOdometry(CAM)
    vo.process(*pairs[0])
    good = vo.process(*pairs[1])
    res = vo.process(*(_degrade(img, 0.0, 10.0, rng) for img in pairs[2]))
    assert res.failed and ("too few" in res.reason or "no consistent" in res.reason)
    np.testing.assert_array_equal(res.pose, good.pose)
    after = [vo.process(*p) for p in pairs[3:5]]
    assert not after[-1].failed
    gt = true_increment(poses[3], poses[4])
    assert np.linalg.norm(after[-1].T_k[:3, 3] - gt[:3, 3]) < 0.006


def test_a_stamp_before_the_epoch_seeds_the_draws_like_any_other(pairs: list) -> None:
    """The node reseeds each frame from its stamp; a negative one crashed numpy's seeding
    (found when a held pair of the node test, stamped before the epoch, was processed)."""
    def increment(key: int) -> np.ndarray:
        vo = StereoOdometry(CAM)
        vo.reseed(key)
        vo.process(*pairs[0])
        vo.reseed(key)
        return vo.process(*pairs[1]).T_k

    assert np.array_equal(increment(-1_900_000_000), increment(2**64 - 1_900_000_000))
