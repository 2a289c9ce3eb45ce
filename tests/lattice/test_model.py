"""The Lattice and its edits: moving vertices, reassigning cell bones, refining, on the test
arm and on the mannequin's default (copied, refined) lattice (vdanim.lattice.model)."""

from __future__ import annotations

import numpy as np
import pytest

from lattice_helpers import (  # noqa: F401  (the arm, arm_lattice, mannequin fixtures)
    arm_fixture,
    arm_lattice_fixture,
    face_multiplicity,
    lattice_vs_skin,
    legs_pose,
    mannequin_lattice_fixture,
    random_poses,
    two_legs,
)
from vdanim.errors import AssetError, DegenerateInputError, InputError
from vdanim.io.lattice_npz import load_lattice, save_lattice
from vdanim.lattice import build_lattice, lattice_from_tetrahedra, skin_lattice
from vdanim.pose import Pose


# -- edits ---------------------------------------------------------------------------------------
def test_moving_lattice_vertices_returns_a_new_lattice(arm, arm_lattice):
    i = int(np.argmax(arm_lattice.vertices[:, 1]))                 # a top vertex
    p = arm_lattice.vertices[i] + [0.0, 0.01, 0.0]
    moved = arm_lattice.moved([i], [p])
    assert moved.grid is None and arm_lattice.grid is not None
    assert not np.allclose(moved.vertices, arm_lattice.vertices)
    b = moved.bind(arm.vertices)
    np.testing.assert_allclose(b.apply(moved.vertices), arm.vertices, atol=1e-12)
    with pytest.raises(DegenerateInputError, match="invert"):
        arm_lattice.moved([i], [arm_lattice.vertices[i] - [0.0, 1.0, 0.0]])
    with pytest.raises(ValueError):
        arm_lattice.vertices[0, 0] = 1.0                           # immutable


def test_reassigning_a_cell_bone_updates_the_weights(arm_lattice):
    cell = int(np.flatnonzero(arm_lattice.cell_bones == 0)[0])
    lat = arm_lattice.with_cell_bones([cell], "elbow")
    assert lat.cell_bones[cell] == 1 and arm_lattice.cell_bones[cell] == 0
    for v in lat.tets[cell]:
        assert lat.weights[v, 1] > arm_lattice.weights[v, 1]
    assert lat.grid is arm_lattice.grid                             # geometry unchanged
    with pytest.raises(InputError):
        arm_lattice.with_cell_bones([cell], 7)


def test_refining_a_region_is_conforming_and_keeps_the_mesh(arm, arm_lattice):
    centre, radius = np.array([0.3, 0.0, 0.0]), 0.06
    fine = arm_lattice.refined((centre, radius), rounds=3)
    assert fine.n_cells > arm_lattice.n_cells and fine.grid is None
    assert np.all(fine.volumes > 0)
    assert face_multiplicity(fine.tets).max() == 2
    np.testing.assert_allclose(fine.volumes.sum(), arm_lattice.volumes.sum())
    # 3 rounds of longest-edge bisection halve the Kuhn cells of the region
    h = arm_lattice.grid.spacing
    inner = np.linalg.norm(fine.centroids - centre, axis=1) < radius - 2 * h
    if inner.any():
        e = fine.vertices[fine.tets[inner][:, [0, 0, 0, 1, 1, 2]]] - \
            fine.vertices[fine.tets[inner][:, [1, 2, 3, 2, 3, 3]]]
        assert np.linalg.norm(e, axis=2).max() <= h * np.sqrt(3) / 2 + 1e-12
    far = np.linalg.norm(arm_lattice.centroids - centre, axis=1) > radius + 3 * h
    assert np.isin(arm_lattice.tets[far], fine.tets).all()
    b = fine.bind(arm.vertices)
    np.testing.assert_allclose(b.apply(fine.vertices), arm.vertices, atol=1e-12)
    np.testing.assert_allclose(fine.weights.sum(axis=1), 1.0)


def test_edits_of_a_skin_lattice_keep_its_mesh_and_weights(tmp_path, arm):
    ch = two_legs()
    lat = build_lattice(ch.vertices, ch.skeleton, faces=ch.faces, skin_joints=ch.skin_joints,
                        skin_weights=ch.skin_weights, resolution=8)
    pose = legs_pose(ch.skeleton)
    # refinement interpolates the fitted weights and moves the mesh's vertices to children
    fine = lat.refined((np.array([0.0, -0.25, 0.0]), 0.1), rounds=3)
    assert fine.weights_from == "skin" and fine.n_cells > lat.n_cells
    b = fine.bind(ch.vertices)
    np.testing.assert_allclose(b.apply(fine.vertices), ch.vertices, atol=1e-12)
    assert lattice_vs_skin(ch, fine, [pose]).max() < 1e-12          # still one bone per leg
    # a move that pushes mesh vertices out of their cell: they go to a neighbouring cell of
    # the same copy, and the mesh is still reproduced
    cell = int(lat.mesh_cells[0])
    corner = int(lat.tets[cell, 0])
    centre = lat.vertices[lat.tets[cell]].mean(axis=0)
    moved = lat.moved([corner], [lat.vertices[corner] + 0.3 * (centre - lat.vertices[corner])])
    mb = moved.bind(ch.vertices)
    np.testing.assert_allclose(mb.apply(moved.vertices), ch.vertices, atol=1e-12)
    assert lattice_vs_skin(ch, moved, [pose]).max() < 1e-12
    # reassigning a cell's bone re-derives only its corners
    c = int(np.flatnonzero(lat.cell_bones == 1)[0])
    edited = lat.with_cell_bones([c], 2)
    others = np.setdiff1d(np.arange(lat.n_vertices), lat.tets[c])
    np.testing.assert_array_equal(edited.weights[others], lat.weights[others])
    assert edited.weights_from == "skin"
    # files keep the mesh's cells and where the weights came from
    back = load_lattice(save_lattice(lat, tmp_path / "legs.npz"))
    assert back.weights_from == "skin"
    np.testing.assert_array_equal(back.mesh_cells, lat.mesh_cells)
    np.testing.assert_array_equal(back.mesh_vertices, lat.mesh_vertices)
    assert lattice_vs_skin(ch, back, [pose]).max() < 1e-12
    assert lat.with_weights(lat.weights).weights_from == "explicit"


def test_a_lattice_does_not_freeze_the_callers_arrays(arm):
    nodes = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    tets = np.array([[0, 1, 2, 3]])
    lat = lattice_from_tetrahedra(nodes, tets, arm.skeleton, cell_bones=np.array([0]))
    nodes[0, 0] = -0.5                                              # still writable
    assert lat.vertices[0, 0] == 0.0


def test_moving_lattice_vertices_never_tears_a_connected_mesh(mannequin, mannequin_lattice):
    """Where cells are copied, a mesh vertex a move pushes out of its cell keeps its cell
    (extrapolated) rather than go to a copy that holds it: that copy may be another part's
    (the knee ball's instead of the thigh's), and its piece of the mesh would tear. The
    control, the same points located anew (first copies), tears thousands of edges."""
    from lattice_helpers import split_nodes_across_edges
    from vdanim.lattice.binding import bind
    from vdanim.lattice.skin_fit import mesh_edges

    ch, lat = mannequin, mannequin_lattice
    E = mesh_edges(ch.faces)
    pose = random_poses(ch.skeleton, 0.3, 1, seed=11)[0]
    M = ch.skeleton.bone_transforms(pose)
    rest_len = np.linalg.norm(ch.vertices[E[:, 0]] - ch.vertices[E[:, 1]], axis=1)

    def stretch(lt, b):
        P = b.apply(skin_lattice(lt, M))
        return np.abs(np.linalg.norm(P[E[:, 0]] - P[E[:, 1]], axis=1) - rest_len).max()

    before = stretch(lat, lat.bind(ch.vertices))
    rng = np.random.default_rng(12)
    pushed_out = 0
    for single_copy in (False, True, False):
        cell = int(lat.mesh_cells[rng.integers(ch.n_vertices)])
        corner = int(lat.tets[cell, rng.integers(4)])
        group = np.flatnonzero(lat.nodes == lat.nodes[corner])
        if single_copy:
            group = group[:1]
        target = lat.vertices[corner] + 0.3 * (lat.centroids[cell] - lat.vertices[corner])
        moved = lat.moved(group, np.tile(target, (group.size, 1)))
        b = moved.bind(ch.vertices)
        pushed_out += int((b.bary.min(axis=1) < -1e-9).sum())
        np.testing.assert_allclose(b.apply(moved.vertices), ch.vertices, atol=1e-12)
        assert not split_nodes_across_edges(moved, b, E).any()
        assert stretch(moved, b) < before + 1e-3
        located = bind(moved, ch.vertices)
        assert split_nodes_across_edges(moved, located, E).sum() > 1000
        assert stretch(moved, located) > 3 * before
    assert pushed_out > 0                                          # the case was exercised


def test_replace_gives_a_fresh_lattice_and_a_binding_can_be_cached(arm, arm_lattice):
    from vdanim.lattice.binding import TetLocator, bind

    lat = arm_lattice.replace()                           # same fields, no cached bindings
    for name in ("vertices", "tets", "cell_bones", "weights", "mesh_cells"):
        np.testing.assert_array_equal(getattr(lat, name), getattr(arm_lattice, name))
    located = bind(lat, arm.vertices)                     # located, not the recorded cells
    lat.cache_binding(arm.vertices, located)
    assert lat.bind(arm.vertices) is located
    assert lat.replace().bind(arm.vertices) is not located
    with pytest.raises(InputError, match="expected 10 points"):
        lat.cache_binding(arm.vertices[:10], located)
    assert isinstance(lat.locator, TetLocator) and lat.locator is lat.locator
    assert lat.locator.n_cells == lat.n_cells


# -- bad input -----------------------------------------------------------------------------------
def test_bad_edit_options_are_refused(arm, arm_lattice):
    sk = arm.skeleton
    lat = arm_lattice
    from vdanim.skeleton import Skeleton

    other = Skeleton(["a", "b"], np.array([-1, 0]), np.tile(np.eye(4), (2, 1, 1)))
    with pytest.raises(InputError, match="integers"):
        lat.with_cell_bones([0], 0.5)
    with pytest.raises(InputError, match="shape"):
        lat.with_cell_bones([0, 1], [0, 1, 0])
    with pytest.raises(InputError, match="rebuild the lattice"):
        lat.with_cell_bones([0], "a", other)
    with pytest.raises(InputError, match="≥ 0"):
        lat.with_weights(-lat.weights)
    with pytest.raises(InputError, match="rounds must be an integer"):
        lat.refined(np.arange(3), rounds="a")
    with pytest.raises(DegenerateInputError, match="holds no cells"):
        lat.refined(np.array([], dtype=int))
    with pytest.raises(DegenerateInputError, match="holds no cells"):
        lat.refined((np.array([9.0, 9.0, 9.0]), 0.01))
    with pytest.raises(InputError, match="clamp must be True or False"):
        lat.bind(arm.vertices, clamp="no")
    with pytest.raises(AssetError, match="sum to 1"):
        lat.replace(weights=0.5 * lat.weights)
    M = sk.bone_transforms(Pose.rest(sk)).copy()
    M[1, :3, :3] *= 2.0                                              # a scaled bone
    skin_lattice(lat, M, "linear")                                    # fine for LBS
    with pytest.raises(InputError, match="rigid"):
        skin_lattice(lat, M, "dual_quaternion")
