"""Tests of vdanim.skeleton: structure, the embedding-tool edits, JSON save/load."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vdanim.errors import AssetError, InputError
from vdanim.io.skeleton_json import (
    load_skeleton,
    save_skeleton,
    skeleton_from_dict,
    skeleton_to_dict,
)
from vdanim.pose import Pose
from vdanim.rotations import expmap_to_matrix
from vdanim.skeleton import Skeleton, topological_order


def _T(R=None, t=(0, 0, 0)):
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    T[:3, 3] = t
    return T


@pytest.fixture
def tree() -> Skeleton:
    """hips → spine → neck, hips → leg_l → knee_l; rest frames with real rotations."""
    names = ["hips", "spine", "neck", "leg_l", "knee_l"]
    parents = [-1, 0, 1, 0, 3]
    R = expmap_to_matrix(np.array([[0.1, 0.2, 0.3], [0.0, 0.5, 0.0], [0.2, 0.0, 0.1],
                                   [np.pi, 0.0, 0.0], [0.0, 0.0, -0.4]]))
    t = [(0.0, 1.0, 0.0), (0.0, 0.2, 0.0), (0.0, 0.3, 0.05), (0.1, -0.05, 0.0),
         (0.0, 0.45, 0.0)]
    return Skeleton(names, parents, np.stack([_T(R[i], t[i]) for i in range(5)]))



def _random_pose(sk: Skeleton, seed=0) -> Pose:
    rng = np.random.default_rng(seed)
    return Pose(sk.rest_positions[0] + rng.normal(0, 0.1, 3), rng.normal(0, 0.6, (sk.n_joints, 3)))


def _assert_topological(sk: Skeleton) -> None:
    assert sk.parents[0] == -1
    assert np.all(sk.parents[1:] >= 0)
    assert np.all(sk.parents[1:] < np.arange(1, sk.n_joints))


# -- conventions ---------------------------------------------------------------------------
def test_convention_skeleton_topological_order(mannequin, tree):
    """Joints are parent-first (parents[i] < i), one root with parent −1 — for the bundled
    mannequin, after a re-parent, and for a JSON skeleton listed child-first."""
    _assert_topological(mannequin.skeleton)
    sk, _ = tree.reparent("spine", "knee_l")
    _assert_topological(sk)
    shuffled = {"joints": [
        {"name": "c", "parent": "b", "head": [0, 2, 0]},
        {"name": "b", "parent": "a", "head": [0, 1, 0]},
        {"name": "a", "parent": None, "head": [0, 0, 0]},
    ]}
    sj = skeleton_from_dict(shuffled)
    assert sj.names == ["a", "b", "c"]
    _assert_topological(sj)
    with pytest.raises(AssetError, match="'b' comes before its parent"):
        Skeleton(["a", "b", "c"], [-1, 2, 0], np.tile(np.eye(4), (3, 1, 1)))


# -- structure -----------------------------------------------------------------------------
def test_subtree_children_and_bone_lengths(tree):
    assert tree.subtree("hips").tolist() == [0, 1, 2, 3, 4]
    assert tree.subtree("leg_l").tolist() == [3, 4]
    assert tree.children("hips") == [1, 3]
    np.testing.assert_allclose(tree.bone_lengths()[4], 0.45)
    assert tree.zero_length_bones() == []


def test_mannequin_zero_length_bones_are_reported(mannequin):
    zl = mannequin.skeleton.zero_length_bones()
    assert ("L_Wrist", "L_Hand") in zl and ("R_Wrist", "R_Hand") in zl


def test_pose_from_world_transforms_inverts_forward_kinematics(tree):
    pose = _random_pose(tree)
    W = tree.world_transforms(pose)
    back = tree.pose_from_world_transforms(W)
    np.testing.assert_allclose(tree.world_transforms(back), W, atol=1e-12)
    # a uniform scale in the matrices (glTF nodes under a scaled root) is removed
    Ws = W.copy()
    Ws[:, :3, :3] *= 0.01
    np.testing.assert_allclose(tree.world_transforms(tree.pose_from_world_transforms(Ws)), W,
                               atol=1e-12)


def test_topological_order_errors_name_the_joints():
    with pytest.raises(AssetError, match=r"cycle.*'b'"):
        topological_order(["a", "b", "c"], np.array([-1, 2, 1]))
    with pytest.raises(AssetError, match=r"several roots.*'a'.*'c'"):
        topological_order(["a", "b", "c"], np.array([-1, 0, -1]))


# -- edits ---------------------------------------------------------------------------------
def test_add_joint_appends_with_parent_rotation(tree):
    sk = tree.add_joint("toe_l", "knee_l", [0.3, 0.2, 0.4])
    assert sk.n_joints == 6 and sk.names[-1] == "toe_l" and sk.parents[-1] == 4
    np.testing.assert_allclose(sk.rest_positions[-1], [0.3, 0.2, 0.4], atol=1e-15)
    np.testing.assert_allclose(sk.rest_world[-1, :3, :3], sk.rest_world[4, :3, :3], atol=1e-15)
    np.testing.assert_array_equal(sk.rest_local[:5], tree.rest_local)  # others untouched
    assert tree.n_joints == 5  # the original is not mutated
    with pytest.raises(InputError, match="already a joint named 'spine'"):
        tree.add_joint("spine", "hips", [0, 0, 0])


def test_artificial_joint_follows_its_bone(tree):
    sk = tree.add_artificial_joint("knee_mark", "leg_l", [0.2, 0.8, 0.1])
    assert sk.artificial.tolist() == [False] * 5 + [True]
    pose = _random_pose(sk, seed=3)
    # the mark moves rigidly with leg_l: its position = bone motion of leg_l applied to rest
    M = sk.bone_transforms(pose)[sk.index("leg_l")]
    expected = (M @ np.append(sk.rest_positions[-1], 1))[:3]
    np.testing.assert_allclose(sk.joint_positions(pose)[-1], expected, atol=1e-12)
    # along a bone: halfway from leg_l to knee_l
    s2 = tree.add_artificial_joint("thigh_mid", "leg_l", along=0.5)
    mid = 0.5 * (tree.rest_positions[3] + tree.rest_positions[4])
    np.testing.assert_allclose(s2.rest_positions[-1], mid, atol=1e-15)
    with pytest.raises(InputError, match="artificial"):
        sk.add_joint("child_of_mark", "knee_mark", [0, 0, 0])
    with pytest.raises(InputError, match="2 children"):
        tree.add_artificial_joint("x", "hips", along=0.5)


def test_artificial_joint_on_zero_length_bone_is_rejected(mannequin):
    with pytest.raises(AssetError, match="'L_Wrist' to 'L_Hand' has zero length"):
        mannequin.skeleton.add_artificial_joint("m", "L_Wrist", along=0.5, toward="L_Hand")


def test_move_joint_keep_and_follow(tree):
    new = np.array([0.05, 1.25, 0.02])
    keep = tree.move_joint("spine", new)
    np.testing.assert_allclose(keep.rest_positions[1], new, atol=1e-15)
    others = [0, 2, 3, 4]
    np.testing.assert_allclose(keep.rest_world[others], tree.rest_world[others], atol=1e-14)
    np.testing.assert_allclose(keep.rest_world[1, :3, :3], tree.rest_world[1, :3, :3], atol=1e-15)
    follow = tree.move_joint("spine", new, children="follow")
    delta = new - tree.rest_positions[1]
    np.testing.assert_allclose(follow.rest_positions[2], tree.rest_positions[2] + delta,
                               atol=1e-14)
    np.testing.assert_allclose(follow.rest_world[[0, 3, 4]], tree.rest_world[[0, 3, 4]],
                               atol=1e-14)
    root = tree.move_joint("hips", [0, 2, 0], children="follow")
    np.testing.assert_allclose(root.rest_positions - tree.rest_positions,
                               np.tile([0, 1, 0], (5, 1)), atol=1e-14)
    with pytest.raises(InputError, match="'keep' or 'follow'"):
        tree.move_joint("spine", new, children="stay")


def test_rename_joint(tree):
    sk = tree.rename_joint("leg_l", "thigh_l")
    assert sk.names[3] == "thigh_l" and sk.index("thigh_l") == 3
    np.testing.assert_array_equal(sk.rest_local, tree.rest_local)
    with pytest.raises(InputError, match="already a joint named 'neck'"):
        tree.rename_joint("leg_l", "neck")
    with pytest.raises(InputError, match="no joint named 'arm'"):
        tree.rename_joint("arm", "x")


def test_reparent_keeps_world_and_reports_index_map(tree):
    sk, old_to_new = tree.reparent("spine", "knee_l")  # spine (1) must now come after knee (4)
    _assert_topological(sk)
    assert sorted(old_to_new.tolist()) == list(range(5))
    for old, name in enumerate(tree.names):
        assert sk.names[old_to_new[old]] == name
        np.testing.assert_allclose(sk.rest_world[old_to_new[old]], tree.rest_world[old],
                                   atol=1e-14)
    assert sk.names[sk.parents[sk.index("spine")]] == "knee_l"
    assert sk.names[sk.parents[sk.index("neck")]] == "spine"
    with pytest.raises(InputError, match="cycle"):
        tree.reparent("leg_l", "knee_l")
    with pytest.raises(InputError, match="root"):
        tree.reparent("hips", "spine")


def test_remove_joint(tree):
    sk, old_to_new = tree.remove_joint("spine")
    assert sk.names == ["hips", "neck", "leg_l", "knee_l"]
    assert old_to_new.tolist() == [0, -1, 1, 2, 3]
    assert sk.parents.tolist() == [-1, 0, 0, 2]
    np.testing.assert_allclose(sk.rest_world[1], tree.rest_world[2], atol=1e-14)
    # the root goes only when it has one child
    with pytest.raises(InputError, match="2 children"):
        tree.remove_joint("hips")
    chain, _ = tree.remove_joint("leg_l")
    chain, _ = chain.remove_joint("knee_l")
    new_root, m = chain.remove_joint("hips")
    assert new_root.names == ["spine", "neck"] and m.tolist() == [-1, 0, 1]
    np.testing.assert_allclose(new_root.rest_world, tree.rest_world[[1, 2]], atol=1e-14)


# -- save / load ---------------------------------------------------------------------------
def test_save_and_reload_is_lossless(tree, tmp_path, mannequin):
    sk = tree.add_artificial_joint("mark", "spine", [0.01, 1.3, 0.07])
    sk, _ = sk.reparent("leg_l", "spine")
    path = save_skeleton(sk, tmp_path / "skel.json")
    back = load_skeleton(path)
    assert back.names == sk.names
    np.testing.assert_array_equal(back.parents, sk.parents)
    np.testing.assert_array_equal(back.rest_local, sk.rest_local)  # bit for bit
    np.testing.assert_array_equal(back.artificial, sk.artificial)
    assert not list(tmp_path.glob(".*tmp"))  # the atomic write left no temp file
    msk = mannequin.skeleton
    back = skeleton_from_dict(json.loads(json.dumps(skeleton_to_dict(msk))))
    np.testing.assert_array_equal(back.rest_local, msk.rest_local)


def test_json_from_heads(tmp_path):
    data = {"format": "vdanim.skeleton", "version": 1, "joints": [
        {"name": "root", "parent": None, "head": [0, 1, 0]},
        {"name": "tip", "parent": "root", "head": [0, 2, 0.5]},
        {"name": "mark", "parent": 1, "head": [0, 2, 0.6], "artificial": True},
    ]}
    (tmp_path / "s.json").write_text(json.dumps(data))
    sk = load_skeleton(tmp_path / "s.json")
    np.testing.assert_allclose(sk.rest_positions, [[0, 1, 0], [0, 2, 0.5], [0, 2, 0.6]])
    np.testing.assert_allclose(sk.rest_world[:, :3, :3], np.tile(np.eye(3), (3, 1, 1)))
    assert sk.artificial.tolist() == [False, False, True]


@pytest.mark.parametrize("joints, match", [
    ([{"name": "a", "parent": "b", "head": [0, 0, 0]},
      {"name": "b", "parent": "a", "head": [0, 1, 0]}], r"cycle.*'a'"),
    ([{"name": "a", "parent": None, "head": [0, 0, 0]},
      {"name": "b", "parent": None, "head": [0, 1, 0]}], r"several roots.*'a'.*'b'"),
    ([{"name": "a", "parent": None, "head": [0, 0, 0]},
      {"name": "b", "parent": "ghost", "head": [0, 1, 0]}], r"'b' has parent 'ghost'"),
    ([{"name": "a", "parent": None, "head": [0, 0, 0]},
      {"name": "a", "parent": "a", "head": [0, 1, 0]}], r"'a' appears twice"),
    ([{"name": "a", "parent": None, "head": [0, float("nan"), 0]}], r"'a': head.*NaN"),
    ([{"name": "a", "parent": None}], r"'a' needs a 'head'"),
    ([{"name": "a", "parent": None, "head": [0, 0, 0], "paernt": 1}], r"'a': unknown key"),
    ([{"name": "a", "parent": None, "head": [0, 0, 0],
       "rest_local": [[1, 0, 0, 0], [0, 1, 0, 1], [0, 0, 1, 0], [0, 0, 0, 1]]}],
     r"'a': head .* disagrees"),
    ([{"name": "a", "parent": None, "head": [0, 0, 0],
       "rest_local": [[2, 0, 0, 0], [0, 2, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]]}],
     r"rest rotation of joint 'a' is not a proper rotation"),
    ([{"name": "a", "parent": None, "head": [0, 0, 0], "artificial": True},
      {"name": "b", "parent": "a", "head": [0, 1, 0]}], r"'b' is a child of the artificial"),
])
def test_bad_skeleton_json_names_the_joint(tmp_path, joints, match):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"joints": joints}))
    with pytest.raises(AssetError, match=match) as info:
        load_skeleton(path)
    assert "bad.json" in str(info.value)


def test_skeleton_core_validation_names_the_joint():
    rest = np.tile(np.eye(4), (3, 1, 1))
    with pytest.raises(AssetError, match=r"'c' is a child of the artificial joint 'b'"):
        Skeleton(["a", "b", "c"], [-1, 0, 1], rest, [False, True, False])
    bad = rest.copy()
    bad[2, 3] = (0, 0, 1, 1)
    with pytest.raises(AssetError, match=r"joint 'c' is not affine"):
        Skeleton(["a", "b", "c"], [-1, 0, 1], bad)
    bad = rest.copy()
    bad[1, 0, 3] = np.nan
    with pytest.raises(AssetError, match=r"joint 'b' contains NaN"):
        Skeleton(["a", "b", "c"], [-1, 0, 1], bad)


@pytest.mark.parametrize("names, parents, match", [
    (["a", "b", "c"], [-1, 2, 1], r"cycle: 'b' → 'c' → 'b'|cycle.*'b'"),
    (["a", "b"], [-1, -1], r"'b' has no parent but 'a' is already the root"),
    (["a", "b"], [-1, 7], r"'b' has parent index 7, which is not a joint"),
    (["a", "b"], [-1, 0.5], r"'b' has parent 0.5, which is not a joint index"),
    (["a", ""], [-1, 0], r"joint 1 has the name ''"),
    (["a", None], [-1, 0], r"joint 1 has the name None"),
])
def test_bad_skeleton_arrays_name_the_joint(names, parents, match):
    with pytest.raises(AssetError, match=match):
        Skeleton(names, parents, np.tile(np.eye(4), (len(names), 1, 1)))
