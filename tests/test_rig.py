"""The rig: a character, its lattice and the binding of its mesh, built once and frozen."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lattice_helpers import build_arm_lattice, make_arm
from vdanim.errors import InputError
from vdanim.pose import Pose
from vdanim.rig import KeyDeformation, Rig


@pytest.fixture(scope="module")
def arm():
    return make_arm()


def test_a_character_has_one_default_rig_and_a_rig_is_its_own(arm):
    rig = Rig.of(arm)
    assert rig is arm.default_rig is Rig.of(rig)
    assert rig.character is arm and rig.binding.n_points == arm.n_vertices
    assert rig.vertices is arm.vertices and rig.faces is arm.faces
    # an edited character is a new object with its own rig (the lattice indexes bones)
    edited = arm.add_joint("tip", "wrist", [0.65, 0.0, 0.0])
    assert edited.default_rig is not rig
    assert edited.default_rig.lattice.n_bones == edited.skeleton.n_joints
    with pytest.raises(InputError, match="Character or a Rig"):
        Rig.of("arm")


def test_the_rig_is_frozen_and_so_is_the_character(arm):
    rig = Rig.of(arm)
    with pytest.raises(dataclasses.FrozenInstanceError):
        rig.lattice = None
    with pytest.raises(dataclasses.FrozenInstanceError):
        arm.vertices = np.zeros((1, 3))


def test_build_and_from_lattice_carry_the_mesh_through_the_given_lattice(arm):
    lat = build_arm_lattice(arm, weights="cells")
    rig = Rig.from_lattice(arm, lat)
    assert rig.lattice is lat
    pose = Pose.rest(arm.skeleton)
    np.testing.assert_allclose(rig.posed_vertices(pose), arm.vertices, atol=1e-12)
    pose.rotations[1] = [0.0, 0.0, 0.8]
    bent = rig.posed_vertices(pose)
    # the same formula as by hand: B · skin(L, pose)
    from vdanim.lattice import skin_lattice

    by_hand = lat.bind(arm.vertices).apply(skin_lattice(lat, arm.skeleton.bone_transforms(pose)))
    np.testing.assert_allclose(bent, by_hand, atol=1e-12)
    # a lattice built with other options is another lattice
    coarse = Rig.build(arm, resolution=4)
    assert coarse.lattice.n_cells < lat.n_cells


def test_deformed_vertices_add_the_key_in_the_bones_frames(arm):
    rig = Rig.from_lattice(arm, build_arm_lattice(arm))
    pose = Pose.rest(arm.skeleton)
    pose.rotations[1] = [0.0, 0.0, np.pi / 2]
    d = np.zeros((rig.lattice.n_vertices, 3))
    d[:, 1] = 0.01                                     # 1 cm up at rest, in the bones' frames
    key = KeyDeformation(d)
    moved = rig.deformed_vertices(pose, key) - rig.posed_vertices(pose)
    # a forearm vertex's offset turns with the forearm (90° about z: +y → −x)
    forearm = np.flatnonzero(arm.vertices[:, 0] > 0.5)
    np.testing.assert_allclose(moved[forearm], np.tile([-0.01, 0.0, 0.0], (forearm.size, 1)),
                               atol=1e-9)
    np.testing.assert_allclose(rig.deformed_vertices(pose, KeyDeformation.zero(rig.lattice)),
                               rig.posed_vertices(pose), atol=1e-15)
    with pytest.raises(InputError, match="another lattice"):
        rig.deformed_vertices(pose, KeyDeformation(np.zeros((3, 3))))
    with pytest.raises(InputError, match="decay weights"):
        rig.deformed_vertices(pose, KeyDeformation(d, np.ones(7)))
    with pytest.raises(InputError, match="KeyDeformation"):
        rig.deformed_vertices(pose, d)


def test_a_binding_of_other_points_is_not_a_rig(arm):
    lat = build_arm_lattice(arm)
    with pytest.raises(InputError, match="binding holds 2 points"):
        Rig(arm, lat, lat.bind(arm.vertices[:2]))
    with pytest.raises(InputError, match="needs a Lattice"):
        Rig.from_lattice(arm, "lattice")
