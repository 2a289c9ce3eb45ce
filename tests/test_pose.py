"""Pose: conversions, interpolation (slerp per joint, root lerp) and blending."""

from __future__ import annotations

import numpy as np
import pytest

from _skeletons import humanoid
from vdanim.errors import InputError
from vdanim.pose import Pose, blend_poses, interpolate_poses
from vdanim.rotations import expmap_to_matrix, quat_angle

RNG = np.random.default_rng(7)


def _random_pose(J: int, scale: float = 0.8) -> Pose:
    return Pose(RNG.normal(size=3), RNG.normal(scale=scale, size=(J, 3)))


def test_conversions_round_trip():
    p = _random_pose(24)
    q = p.quaternions()
    assert q.shape == (24, 4)
    np.testing.assert_allclose(Pose.from_quaternions(p.root, q).rotations, p.normalized().rotations,
                               atol=1e-12)
    R = p.matrices()
    np.testing.assert_allclose(R, expmap_to_matrix(p.rotations), atol=0)
    np.testing.assert_allclose(expmap_to_matrix(Pose.from_matrices(p.root, R).rotations), R,
                               atol=1e-12)


def test_interpolation_endpoints_root_lerp_and_slerp_midpoint():
    a, b = _random_pose(24), _random_pose(24)
    np.testing.assert_allclose(interpolate_poses(a, b, 0.0).matrices(), a.matrices(), atol=1e-12)
    np.testing.assert_allclose(interpolate_poses(a, b, 1.0).matrices(), b.matrices(), atol=1e-12)
    mid = a.interpolate(b, 0.5)
    np.testing.assert_allclose(mid.root, (a.root + b.root) / 2, atol=1e-15)
    full = quat_angle(a.quaternions(), b.quaternions())
    np.testing.assert_allclose(quat_angle(a.quaternions(), mid.quaternions()), full / 2,
                               atol=1e-12)
    quarter = interpolate_poses(a, b, 0.25)
    np.testing.assert_allclose(quarter.root, 0.75 * a.root + 0.25 * b.root, atol=1e-15)


def test_interpolated_pose_drives_the_skeleton():
    sk = humanoid()
    a, b = Pose.rest(sk), Pose.rest(sk)
    b.rotations[sk.index("L_Elbow")] = [0.0, 0.0, 1.2]
    mid = interpolate_poses(a, b, 0.5)
    np.testing.assert_allclose(mid.rotations[sk.index("L_Elbow")], [0, 0, 0.6], atol=1e-14)
    assert sk.joint_positions(mid).shape == (sk.n_joints, 3)


def test_blend_poses_exact_at_vertices():
    poses = [_random_pose(10, 0.5) for _ in range(3)]
    for k in range(3):
        w = np.zeros(3)
        w[k] = 2.0
        out = blend_poses(poses, w)
        np.testing.assert_allclose(out.matrices(), poses[k].matrices(), atol=1e-12)
        np.testing.assert_allclose(out.root, poses[k].root, atol=1e-15)
    w = np.array([0.2, 0.3, 0.5])
    out = blend_poses(poses, w)
    np.testing.assert_allclose(out.root, np.einsum("k,ki->i", w, [p.root for p in poses]),
                               atol=1e-15)


def test_pose_errors():
    a = _random_pose(10)
    with pytest.raises(InputError, match="different numbers of joints"):
        interpolate_poses(a, _random_pose(11), 0.5)
    with pytest.raises(InputError, match="non-negative"):
        blend_poses([a, a], [1.0, -1.0])
    with pytest.raises(InputError, match=r"shape \(N, 4\)"):
        Pose.from_quaternions(np.zeros(3), np.zeros((3, 3)))
    with pytest.raises(InputError, match="NaN"):
        Pose(np.zeros(3), np.full((2, 3), np.nan))


def test_pose_rejects_bad_input():
    sk = humanoid()
    with pytest.raises(InputError, match="not rotations"):
        Pose.from_matrices(np.zeros(3), np.ones((sk.n_joints, 3, 3)))
    with pytest.raises(InputError, match=r"quaternions of joints \[0, 1\] have zero length"):
        Pose.from_quaternions(np.zeros(3), np.zeros((2, 4)))
    with pytest.raises(InputError, match="pose is missing the field 'rotations'"):
        Pose.from_dict({"root": [0, 0, 0]})
    with pytest.raises(InputError, match=r"pose.rotations must have shape \(N, 3\)"):
        Pose.from_dict({"root": [0, 0, 0], "rotations": [1, 2]})
    with pytest.raises(InputError, match="a pose must be a JSON object"):
        Pose.from_dict([1, 2])  # type: ignore[arg-type]
    with pytest.raises(InputError, match="t must be a number"):
        Pose.rest(sk).interpolate(Pose.rest(sk), "half")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="pose must be a vdanim.pose.Pose"):
        sk.joint_positions(np.zeros((sk.n_joints, 3)))  # type: ignore[arg-type]
    p = Pose.rest(sk)
    p.rotations[3] = [0.1, 0.2, 0.3]
    back = Pose.from_dict(p.to_dict())
    np.testing.assert_array_equal(back.rotations, p.rotations)
    np.testing.assert_array_equal(back.root, p.root)
