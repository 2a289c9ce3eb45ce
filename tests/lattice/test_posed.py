"""Posing the lattice: bones blending (linear, dual quaternion), blended rotations, a
character's posed mesh model through its rig, rigid motions exact (vdanim.lattice.posed,
vdanim.rig)."""

from __future__ import annotations

import numpy as np
import pytest

from lattice_helpers import (  # noqa: F401  (the arm, arm_lattice, mannequin fixtures)
    arm_fixture,
    arm_lattice_fixture,
    mannequin_lattice_fixture,
    random_rigid,
)
from vdanim.errors import InputError
from vdanim.lattice import build_lattice, lattice_rotations, skin_lattice
from vdanim.pose import Pose
from vdanim.rig import Rig
from vdanim.skinning import dual_quaternion_blend, linear_blend


def test_local_coordinates_give_the_same_bones_blending(arm, arm_lattice):
    pose = Pose.rest(arm.skeleton)
    pose.rotations[1] = [0.2, -0.4, 0.9]
    pose.root = np.array([0.1, 0.2, -0.3])
    local = arm_lattice.local_coordinates(arm.skeleton)           # (L, K, 3)
    Wp = arm.skeleton.world_transforms(pose)
    joints, weights = arm_lattice.influences
    lh = np.concatenate([local, np.ones(local.shape[:2] + (1,))], axis=2)
    paper = np.einsum("lk,lkij,lkj->li", weights, Wp[joints], lh)[:, :3]
    ours = skin_lattice(arm_lattice, arm.skeleton.bone_transforms(pose))
    np.testing.assert_allclose(paper, ours, atol=1e-12)


def test_undeformed_lattice_reproduces_the_mesh(arm):
    v = arm.posed_vertices(Pose.rest(arm.skeleton))
    np.testing.assert_allclose(v, arm.vertices, atol=1e-12)
    assert arm.default_rig is Rig.of(arm)                           # built once, on first use


@pytest.mark.parametrize("blend", ["linear", "dual_quaternion"])
def test_rigid_motion_of_the_whole_skeleton_is_exact(arm, arm_lattice, blend):
    rng = np.random.default_rng(1)
    R, t = random_rigid(rng)
    from vdanim.rotations import matrix_to_expmap

    pose = Pose.rest(arm.skeleton)
    pose.rotations[0] = matrix_to_expmap(R)
    pose.root = R @ arm.skeleton.rest_positions[0] + t
    v = Rig.from_lattice(arm, arm_lattice).posed_vertices(pose, blend)
    np.testing.assert_allclose(v, arm.vertices @ R.T + t, atol=1e-12)


def test_dual_quaternions_equal_linear_for_one_bone_and_stay_rigid():
    rng = np.random.default_rng(2)
    x = rng.normal(size=(50, 3))
    M = np.tile(np.eye(4), (3, 1, 1))
    for j in range(3):
        R, t = random_rigid(rng)
        M[j, :3, :3], M[j, :3, 3] = R, t
    joints = rng.integers(0, 3, size=(50, 1))
    w = np.ones((50, 1))
    np.testing.assert_allclose(dual_quaternion_blend(x, joints, w, M),
                               linear_blend(x, joints, w, M), atol=1e-12)
    # a half-half blend of two bones: DQ keeps lengths between blended points (rigid), LBS not
    joints2 = np.tile([0, 1], (50, 1))
    w2 = np.full((50, 2), 0.5)
    y = dual_quaternion_blend(x, joints2, w2, M)
    d0 = np.linalg.norm(x[1:] - x[:-1], axis=1)
    np.testing.assert_allclose(np.linalg.norm(y[1:] - y[:-1], axis=1), d0, atol=1e-12)


def test_lattice_rotations_are_rotations_and_exact_on_one_bone(arm, arm_lattice):
    pose = Pose.rest(arm.skeleton)
    pose.rotations[1] = [0.0, 0.0, 1.2]
    M = arm.skeleton.bone_transforms(pose)
    R = lattice_rotations(arm_lattice, M)
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-12)
    only_forearm = arm_lattice.weights[:, 1] == 1.0
    np.testing.assert_allclose(R[only_forearm], np.broadcast_to(M[1, :3, :3],
                               (only_forearm.sum(), 3, 3)), atol=1e-12)


def test_skin_errors(arm, arm_lattice):
    M = arm.skeleton.bone_transforms(Pose.rest(arm.skeleton))
    with pytest.raises(InputError, match="unknown blend"):
        skin_lattice(arm_lattice, M, "spherical")
    with pytest.raises(InputError):
        skin_lattice(arm_lattice, M[:2])
    with pytest.raises(InputError, match="cell_bones"):
        build_lattice(arm.vertices, arm.skeleton, cell_bones="magic")
    with pytest.raises(InputError, match="skin"):
        build_lattice(arm.vertices, arm.skeleton, cell_bones="skin")


def test_lattice_for_another_skeleton_is_refused(arm_lattice):
    from vdanim.character import Character
    from vdanim.skeleton import Skeleton

    sk = Skeleton(["a", "b", "c"], np.array([-1, 0, 1]), np.tile(np.eye(4), (3, 1, 1)))
    ch = Character(np.zeros((1, 3)), np.zeros((0, 3), int), sk)
    with pytest.raises(InputError, match="rebuild the lattice"):
        Rig.from_lattice(ch, arm_lattice)


@pytest.mark.parametrize("angle", [0.7, np.pi - 1e-3, np.pi])
def test_any_rigid_motion_of_the_skeleton_moves_the_mannequin_rigidly(mannequin,
                                                                       mannequin_lattice,
                                                                       angle):
    from vdanim.rotations import expmap_to_matrix, matrix_to_expmap

    ch = mannequin
    rng = np.random.default_rng(int(angle * 1000))
    axis = rng.normal(size=3)
    R = expmap_to_matrix(angle * axis / np.linalg.norm(axis))
    t = rng.normal(size=3)
    pose = Pose.rest(ch.skeleton)
    pose.rotations[0] = matrix_to_expmap(R)
    pose.root = R @ ch.skeleton.rest_positions[0] + t
    for blend in ("linear", "dual_quaternion"):
        np.testing.assert_allclose(ch.posed_vertices(pose, blend), ch.vertices @ R.T + t,
                                   atol=1e-12)
