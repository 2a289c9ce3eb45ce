"""Tests of vdanim.character: the bundled mannequin, skinning at rest and in a pose."""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.character import load_character
from vdanim.pose import Pose


@pytest.fixture(scope="module")
def mannequin():
    return load_character("mannequin")


def test_mannequin_loads(mannequin):
    ch = mannequin
    sk = ch.skeleton
    assert sk.n_joints == 54
    assert len(sk.names) == 54 and sk.parents.shape == (54,)
    assert 23_000 < ch.vertices.shape[0] < 25_000
    assert ch.vertices.dtype == np.float64 and ch.faces.shape[1] == 3
    assert ch.skin_weights.shape == (ch.vertices.shape[0], 8)
    np.testing.assert_allclose(ch.skin_weights.sum(axis=1), 1.0, atol=1e-12)
    assert sk.rest_positions.shape == (54, 3)


def test_mannequin_rest_skinning_is_identity(mannequin):
    ch = mannequin
    x = ch.skinned_vertices(Pose.rest(ch.skeleton))
    np.testing.assert_allclose(x, ch.vertices, atol=1e-12)


def test_mannequin_rotated_forearm_moves_the_hand_only(mannequin):
    ch = mannequin
    sk = ch.skeleton
    pose = Pose.rest(sk)
    elbow = sk.index("L_Elbow")
    pose.rotations[elbow] = [0.0, -np.pi / 2, 0.0]  # about +Y: the forearm swings toward +Z
    x = ch.skinned_vertices(pose)
    moved = np.linalg.norm(x - ch.vertices, axis=1)
    # vertices beyond the wrist move by about the forearm length; the right side not at all
    wrist = sk.rest_positions[sk.index("L_Wrist")]
    hand = ch.vertices[:, 0] > wrist[0] + 0.03
    assert np.all(moved[hand] > 0.2)
    assert np.all(moved[ch.vertices[:, 0] < 0] < 1e-12)
    # the hand went forward (+Z), and the hand stays rigid around the elbow: distances kept
    assert np.all(x[hand, 2] > ch.vertices[hand, 2] + 0.2)
    elbow_pos = sk.rest_positions[elbow]
    np.testing.assert_allclose(
        np.linalg.norm(x[hand] - elbow_pos, axis=1),
        np.linalg.norm(ch.vertices[hand] - elbow_pos, axis=1), atol=1e-9,
    )
    # the new joint positions agree with the skinned mesh: the wrist went to the elbow + 0.27 z
    jp = sk.joint_positions(pose)
    assert jp[sk.index("L_Wrist"), 2] > elbow_pos[2] + 0.2
