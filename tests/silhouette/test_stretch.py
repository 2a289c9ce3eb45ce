"""Bone scales as lattice offsets (vdanim.silhouette.stretch): a stretched skeleton, the
cells carried by their bones — a limb stretched by the given factor, its thickness kept."""

from __future__ import annotations

import numpy as np
import pytest

from lattice_helpers import make_arm
from vdanim.errors import InputError
from vdanim.pose import Pose
from vdanim.rig import Rig
from vdanim.silhouette.stretch import (
    bone_scale_offsets,
    check_bone_scales,
    stretched_joint_positions,
)


@pytest.fixture(scope="module")
def arm():
    """The arm (shoulder at 0, elbow at x = 0.3 m, wrist at 0.6 m, radius 5 cm)."""
    return Rig.build(make_arm(), resolution=24)


def _stretched(rig, pose, scales):
    d = bone_scale_offsets(rig, pose, scales)
    return rig.posed_vertices(pose) + rig.binding.apply(d)


def test_a_stretched_upper_arm_is_longer_by_its_factor_and_carries_the_forearm(arm):
    pose = Pose.rest(arm.skeleton)
    V0 = arm.posed_vertices(pose)
    V = _stretched(arm, pose, [1.0, 1.3, 1.0])          # the elbow's offset × 1.3
    x = V0[:, 0]
    upper = (x > 0.02) & (x < 0.2)
    fore = (x > 0.42) & (x < 0.58)
    np.testing.assert_allclose(V[upper, 0], 1.3 * x[upper], atol=1e-9)
    np.testing.assert_allclose(V[fore, 0], x[fore] + 0.3 * 0.3, atol=1e-9)
    # the thickness is kept everywhere
    np.testing.assert_allclose(V[:, 1:], V0[:, 1:], atol=1e-9)
    # the elbow is where the stretched skeleton puts it
    P = stretched_joint_positions(arm.skeleton, pose, np.array([1.0, 1.3, 1.0]))
    np.testing.assert_allclose(P[:, 0], [0.0, 0.39, 0.69], atol=1e-12)


def test_a_stretched_forearm_in_a_bent_pose_stretches_along_the_posed_bone(arm):
    pose = Pose.rest(arm.skeleton)
    pose.rotations[1] = [0.0, 0.0, np.pi / 2]           # elbow bent: forearm along +y
    V0 = arm.posed_vertices(pose)
    V = _stretched(arm, pose, [1.0, 1.0, 1.2])          # the wrist's offset × 1.2
    rest_x = arm.vertices[:, 0]
    upper = (rest_x > 0.02) & (rest_x < 0.2)
    fore = (rest_x > 0.42) & (rest_x < 0.58)
    np.testing.assert_allclose(V[upper], V0[upper], atol=1e-9)
    elbow = np.array([0.3, 0.0, 0.0])
    along = V0[fore, 1] - elbow[1]
    np.testing.assert_allclose(V[fore, 1], elbow[1] + 1.2 * along, atol=1e-9)
    np.testing.assert_allclose(V[fore][:, [0, 2]], V0[fore][:, [0, 2]], atol=1e-9)


def test_unit_scales_change_nothing(arm):
    pose = Pose.rest(arm.skeleton)
    assert check_bone_scales(arm.skeleton, None) is None
    assert check_bone_scales(arm.skeleton, np.ones(3)) is None
    np.testing.assert_array_equal(bone_scale_offsets(arm, pose, np.ones(3)), 0.0)


def test_stretched_bone_lengths_on_the_mannequin(mannequin_rig):
    sk = mannequin_rig.skeleton
    rng = np.random.default_rng(0)
    s = np.exp(rng.normal(0, 0.2, sk.n_joints))
    s[0] = 1.0
    pose = Pose.rest(sk)
    pose.rotations[:] = rng.normal(0, 0.3, (sk.n_joints, 3))
    P0 = sk.joint_positions(pose)
    P = stretched_joint_positions(sk, pose, s)
    c = np.arange(1, sk.n_joints)
    L0 = np.linalg.norm(P0[c] - P0[sk.parents[c]], axis=1)
    L = np.linalg.norm(P[c] - P[sk.parents[c]], axis=1)
    np.testing.assert_allclose(L, s[c] * L0, atol=1e-12)
    np.testing.assert_allclose(P[0], P0[0])


@pytest.mark.parametrize("scales, match", [
    ([1.0, 1.0], r"shape \(3,\)"),
    ([1.0, -1.0, 1.0], "> 0"),
    ([1.0, 0.0, 1.0], "> 0"),
    ([1.2, 1.0, 1.0], "root"),
    ([1.0, np.nan, 1.0], "NaN"),
])
def test_bad_bone_scales(arm, scales, match):
    with pytest.raises(InputError, match=match):
        check_bone_scales(arm.skeleton, scales)
