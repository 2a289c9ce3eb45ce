"""Pose keyframe interpolation: per-joint slerp (closed forms), linear root, keys exact."""

import numpy as np
import pytest

from vdanim.animation import PoseKey, PoseTrack
from vdanim.errors import InputError
from vdanim.pose import Pose
from vdanim.rotations import expmap_to_matrix


def _pose(root, rotations):
    return Pose(np.asarray(root, float), np.asarray(rotations, float))


def _axis_angle(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return axis * angle


def test_single_axis_angle_interpolates_linearly():
    """Slerp between two rotations about one axis turns at constant rate about that axis."""
    axis = [0.3, -0.5, 0.8]
    p0 = _pose([0, 1, 0], [_axis_angle(axis, 0.2), np.zeros(3)])
    p1 = _pose([1, 1, 2], [_axis_angle(axis, 2.0), _axis_angle([1, 0, 0], -1.0)])
    track = PoseTrack([PoseKey(1.0, p0), PoseKey(3.0, p1)])
    for t in np.linspace(1, 3, 7):
        s = (t - 1) / 2
        p = track.pose(t)
        np.testing.assert_allclose(p.rotations[0], _axis_angle(axis, 0.2 + 1.8 * s), atol=1e-12)
        np.testing.assert_allclose(p.rotations[1], _axis_angle([1, 0, 0], -s), atol=1e-12)
        np.testing.assert_allclose(p.root, [s, 1, 2 * s], atol=1e-12)


def test_slerp_takes_the_short_way_round():
    """From +170° to −170° about z the short way passes through 180°, not through 0."""
    p0 = _pose([0, 0, 0], [_axis_angle([0, 0, 1], np.radians(170))])
    p1 = _pose([0, 0, 0], [_axis_angle([0, 0, 1], np.radians(-170))])
    mid = PoseTrack([PoseKey(0, p0), PoseKey(1, p1)]).pose(0.5)
    R = expmap_to_matrix(mid.rotations[0])
    np.testing.assert_allclose(R, np.diag([-1.0, -1.0, 1.0]), atol=1e-12)


def test_slerp_between_general_rotations_matches_the_closed_form():
    """R(s) = R0 · exp(s · log(R0ᵀ R1)): the geodesic in SO(3)."""
    rng = np.random.default_rng(3)
    v0, v1 = rng.normal(size=(2, 4, 3))
    p0, p1 = _pose(rng.normal(size=3), v0), _pose(rng.normal(size=3), v1)
    track = PoseTrack([PoseKey(0, p0), PoseKey(2, p1)])
    R0, R1 = expmap_to_matrix(v0), expmap_to_matrix(v1)
    from vdanim.rotations import matrix_to_expmap

    rel = matrix_to_expmap(np.swapaxes(R0, 1, 2) @ R1)  # (4, 3), |v| ≤ π: the short way
    for s in (0.1, 0.5, 0.9):
        R = expmap_to_matrix(track.pose(2 * s).rotations)
        np.testing.assert_allclose(R, R0 @ expmap_to_matrix(s * rel), atol=1e-10)


def test_keys_are_hit_exactly_and_held_outside():
    rng = np.random.default_rng(4)
    poses = [_pose(rng.normal(size=3), rng.normal(size=(5, 3))) for _ in range(4)]
    times = [0.0, 0.5, 1.7, 2.0]
    track = PoseTrack.from_poses(times, poses)
    for t, p in zip(times, poses, strict=True):
        q = track.pose(t)
        np.testing.assert_array_equal(q.rotations, p.rotations)
        np.testing.assert_array_equal(q.root, p.root)
    np.testing.assert_array_equal(track.pose(-3).rotations, poses[0].rotations)
    np.testing.assert_array_equal(track.pose(9).root, poses[-1].root)
    assert track.start == 0.0 and track.end == 2.0 and track.n_joints == 5


def test_interpolation_is_continuous_across_keys():
    rng = np.random.default_rng(5)
    poses = [_pose(rng.normal(size=3), rng.normal(size=(3, 3))) for _ in range(3)]
    track = PoseTrack.from_poses([0, 1, 2], poses)
    h = 1e-7
    for t in (1.0,):
        a, b = track.pose(t - h), track.pose(t + h)
        dR = expmap_to_matrix(a.rotations) - expmap_to_matrix(b.rotations)
        assert np.abs(dR).max() < 1e-5 and np.abs(a.root - b.root).max() < 1e-5


def test_keys_are_sorted_and_with_key_replaces():
    p = [_pose([i, 0, 0], np.zeros((2, 3))) for i in range(3)]
    track = PoseTrack([PoseKey(2, p[2]), PoseKey(0, p[0]), PoseKey(1, p[1])])
    assert [k.time for k in track.keys] == [0, 1, 2]
    t2 = track.with_key(PoseKey(1, _pose([9, 0, 0], np.zeros((2, 3)))))
    assert len(t2.keys) == 3 and t2.pose(1).root[0] == 9
    assert track.pose(1).root[0] == 1  # the original is unchanged


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: PoseTrack([]), "at least one"),
        (lambda: PoseTrack([PoseKey(0, _pose([0, 0, 0], np.zeros((2, 3)))),
                            PoseKey(0, _pose([0, 0, 0], np.zeros((2, 3))))]), "distinct"),
        (lambda: PoseTrack([PoseKey(0, _pose([0, 0, 0], np.zeros((2, 3)))),
                            PoseKey(1, _pose([0, 0, 0], np.zeros((3, 3))))]), "joints"),
        (lambda: PoseKey(np.nan, _pose([0, 0, 0], np.zeros((2, 3)))), "finite"),
        (lambda: PoseKey(0, np.zeros(3)), "Pose"),
        (lambda: PoseTrack.from_poses([0, 1], [_pose([0, 0, 0], np.zeros((2, 3)))]), "times"),
        (lambda: PoseTrack.from_poses(5, 6), "sequence of times"),
        (lambda: PoseTrack([PoseKey(0, _pose([0, 0, 0], np.zeros((2, 3))))]).with_key(
            (1.0, _pose([0, 0, 0], np.zeros((2, 3))))), "PoseKey"),
        (lambda: PoseTrack([1, 2]), "must be PoseKey"),
        (lambda: PoseTrack(PoseKey(0, _pose([0, 0, 0], np.zeros((2, 3))))), "list of PoseKey"),
        (lambda: PoseKey("1", _pose([0, 0, 0], np.zeros((2, 3)))), "finite number"),
        (lambda: PoseTrack([PoseKey(0, _pose([0, 0, 0], np.zeros((2, 3))))]).pose(np.nan),
         "finite"),
        (lambda: PoseTrack([PoseKey(0, _pose([0, 0, 0], np.zeros((2, 3))))]).pose("x"),
         "number of seconds"),
    ],
)
def test_bad_tracks(make, match):
    with pytest.raises(InputError, match=match):
        make()
