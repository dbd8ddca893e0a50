"""Keyframes (keyframe_max_frames > 1): pairs matched against an older pair while that match
holds, the published pose and increments still one chain."""

from __future__ import annotations

import numpy as np
import pytest

from mario_vo.camera import StereoCamera
from mario_vo.errors import VoParamsError
from mario_vo.geometry import chain_pose, make_transform, rotation_angle_rad, so3_exp
from mario_vo.odometry import StereoOdometry
from mario_vo.params import VoParams
from mario_vo.synthetic import CorridorRenderer, CorridorScene, motion_poses, true_increment

CAM = StereoCamera.zed_vga()
SLOW = np.array([0.0, 0.0, 0.03])      # 3 cm forward per pair, as the twin's robot at 0.3 m/s


class _Recording(StereoOdometry):
    """StereoOdometry that records which stored pair each dense match was made against.

    It keeps the stored pairs themselves, not their id(): a pair VO has let go of is freed,
    and CPython hands its id to the next object, so two different pairs could share one."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.matched_against: list[object] = []

    def _dense(self, ref, cur, T_pred):
        self.matched_against.append(ref)
        return super()._dense(ref, cur, T_pred)

    def distinct_references(self) -> int:
        return len({id(r) for r in self.matched_against})


@pytest.fixture(scope="module")
def renderer() -> CorridorRenderer:
    return CorridorRenderer(CorridorScene(seed=4), CAM)


def _slow_pairs(renderer: CorridorRenderer, n: int) -> tuple[list, list[np.ndarray]]:
    poses = motion_poses(n, SLOW, np.array([0.0, 0.004, 0.0]))
    rng = np.random.default_rng(3)
    return [renderer.render_pair(p, 1.0, rng) for p in poses], poses


def test_slow_pairs_are_matched_against_a_keyframe_and_the_pose_stays_one_chain(
        renderer: CorridorRenderer) -> None:
    pairs, poses = _slow_pairs(renderer, 9)
    vo = _Recording(CAM, VoParams(keyframe_max_frames=4))
    results = [vo.process(*p) for p in pairs]
    assert not any(r.failed for r in results[1:]), [r.reason for r in results]
    # fewer distinct stored pairs were matched than pairs processed: some pair was the
    # reference of more than one later pair
    assert vo.distinct_references() < len(vo.matched_against)
    for k in range(1, len(results)):
        # the increment published takes the previous published pose to this one
        np.testing.assert_allclose(chain_pose(results[k - 1].pose, results[k].T_k),
                                   results[k].pose, atol=1e-9)
        gt = true_increment(poses[k - 1], poses[k])
        assert np.linalg.norm(results[k].T_k[:3, 3] - gt[:3, 3]) < 0.008
        assert rotation_angle_rad(results[k].T_k[:3, :3] @ gt[:3, :3].T) < 0.002
    end = np.linalg.inv(poses[0]) @ poses[-1]
    assert np.linalg.norm(results[-1].pose[:3, 3] - end[:3, 3]) < 0.01


def test_off_every_pair_is_matched_against_the_one_before(renderer: CorridorRenderer) -> None:
    pairs, _ = _slow_pairs(renderer, 5)
    vo = _Recording(CAM)
    for p in pairs:
        vo.process(*p)
    assert vo.distinct_references() == len(vo.matched_against) == 4


def test_a_keyframe_that_stops_matching_hands_over_to_the_previous_pair(
        renderer: CorridorRenderer) -> None:
    """Slow steady pairs, then a jerk (0.06 rad: 20 px of flow beyond the prediction): the
    keyframe's match fails its check, the previous pair takes over, and the jerk is right."""
    poses = motion_poses(4, SLOW, np.zeros(3))
    poses.append(poses[-1] @ make_transform(so3_exp(np.array([0.0, 0.06, 0.0])), np.zeros(3)))
    rng = np.random.default_rng(5)
    vo = StereoOdometry(CAM, VoParams(keyframe_max_frames=4))
    results = [vo.process(*renderer.render_pair(p, 1.0, rng)) for p in poses]
    for k in range(1, len(poses)):
        assert not results[k].failed, results[k].reason
        gt = true_increment(poses[k - 1], poses[k])
        assert np.linalg.norm(results[k].T_k[:3, 3] - gt[:3, 3]) < 0.006
        assert rotation_angle_rad(results[k].T_k[:3, :3] @ gt[:3, :3].T) < 0.002


def test_a_black_pair_fails_and_matching_restarts_from_the_next(
        renderer: CorridorRenderer) -> None:
    pairs, poses = _slow_pairs(renderer, 7)
    vo = StereoOdometry(CAM, VoParams(keyframe_max_frames=4))
    out = [vo.process(*p) for p in pairs[:3]]
    black = np.zeros_like(pairs[3][0])
    dark = vo.process(black, black)
    assert dark.failed
    np.testing.assert_array_equal(dark.pose, out[-1].pose)
    after = [vo.process(*p) for p in pairs[4:]]
    assert after[0].failed and "initialising" in after[0].reason
    assert not any(r.failed for r in after[1:])
    gt = true_increment(poses[5], poses[6])
    assert np.linalg.norm(after[-1].T_k[:3, 3] - gt[:3, 3]) < 0.004


@pytest.mark.parametrize("values, text", [
    ({"keyframe_max_frames": 0}, "keyframe_max_frames"),
    ({"keyframe_max_frames": 2.5}, "keyframe_max_frames"),
    ({"keyframe_max_frames": 4, "window_size": 5}, "not combined"),
])
def test_bad_keyframe_settings_are_refused(values: dict, text: str) -> None:
    with pytest.raises(VoParamsError, match=text):
        VoParams(**values)


def test_keyframe_chaining_brings_a_pose_that_left_so3_back(renderer: CorridorRenderer) -> None:
    """Poses chained through a keyframe mix a pose with another's inverse (R^T): rounding
    off SO(3) fed back through the prediction grew to metres within ~500 twin pairs. A
    start pose 1e-6 off SO(3) must come back to it, not stay or grow."""
    from mario_vo.geometry import orthonormalize

    pairs, _ = _slow_pairs(renderer, 6)
    start = np.eye(4)
    start[:3, :3] += 1e-6 * np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 2.0]])
    vo = StereoOdometry(CAM, VoParams(keyframe_max_frames=4), pose=start.copy())
    results = [vo.process(*p) for p in pairs]
    keyed = results[2:5]          # pairs 2-4 were matched against pair 0's keyframe
    for r in keyed:
        R = r.pose[:3, :3]
        assert np.abs(R @ R.T - np.eye(3)).max() < 1e-12
        np.testing.assert_allclose(r.pose, orthonormalize(r.pose), atol=1e-12)
        R_k = r.T_k[:3, :3]
        assert np.abs(R_k @ R_k.T - np.eye(3)).max() < 1e-12


def test_orthonormalize_keeps_a_rotation_and_mends_a_nearly_one() -> None:
    from mario_vo.geometry import orthonormalize

    T = make_transform(so3_exp(np.array([0.3, -0.2, 0.1])), np.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(orthonormalize(T), T, atol=1e-14)
    bent = T.copy()
    bent[:3, :3] *= 1.001
    fixed = orthonormalize(bent)
    np.testing.assert_allclose(fixed[:3, :3] @ fixed[:3, :3].T, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(fixed, T, atol=1e-12)
