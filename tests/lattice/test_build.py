"""Building lattices: the sparse Kuhn grid around a mesh, the default lattice that follows
the bundled mannequin's skin, refinement where bones meet, user tetrahedra, and bad options
(vdanim.lattice.build)."""

from __future__ import annotations

import numpy as np
import pytest

from lattice_helpers import (  # noqa: F401  (the arm, arm_lattice, arm_cells, mannequin fixtures)
    arm_cells_fixture,
    arm_fixture,
    arm_lattice_fixture,
    face_multiplicity,
    lattice_vs_skin,
    mannequin_lattice_fixture,
    random_poses,
    random_rigid,
)
from vdanim.errors import AssetError, DegenerateInputError, InputError
from vdanim.lattice import (
    DEFAULT_MAX_CELLS,
    build_lattice,
    lattice_from_tetrahedra,
    skin_lattice,
)
from vdanim.pose import Pose


# -- the sparse Kuhn grid ------------------------------------------------------------------------
def test_build_encloses_every_vertex_with_margin(arm, arm_lattice):
    b = arm_lattice.bind(arm.vertices)
    assert not b.clamped.any()
    # dilation: every vertex's cube and its 26 neighbours are in the lattice
    g = arm_lattice.grid
    c = np.floor((arm.vertices - g.origin) / g.spacing).astype(int)
    offs = np.array([[i, j, k] for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)])
    nb = (c[:, None] + offs[None]).reshape(-1, 3)
    assert np.all(g.cube_lookup[tuple(nb.T)] >= 0)


def test_fill_makes_the_tube_solid(arm):
    kw = dict(faces=arm.faces, resolution=48, dilation=0)
    solid = build_lattice(arm.vertices, arm.skeleton, **kw)
    shell = build_lattice(arm.vertices, arm.skeleton, fill=False, **kw)
    axis = np.array([[0.15, 0.0, 0.0], [0.45, 0.0, 0.0]])        # inside the tube, 5 cm deep
    assert solid.n_cells > shell.n_cells
    solid.bind(axis)
    with pytest.raises(DegenerateInputError):
        shell.bind(axis)


def test_resolution_and_cell_size(arm):
    lat = build_lattice(arm.vertices, arm.skeleton, faces=arm.faces, cell_size=0.05)
    assert lat.cell_size == pytest.approx(0.05)
    coarse = build_lattice(arm.vertices, arm.skeleton, faces=arm.faces, resolution=6)
    assert coarse.n_cells < lat.n_cells
    with pytest.raises(InputError, match="coarser"):
        build_lattice(arm.vertices, arm.skeleton, cell_size=1e-4)
    with pytest.raises(InputError):
        build_lattice(arm.vertices, arm.skeleton, resolution=0)


# -- the bundled mannequin (29 intersecting pieces) ----------------------------------------------
def test_mannequin_default_lattice_follows_the_artist_skin(mannequin, mannequin_lattice):
    """The issue: "a character that comes with an artist's skin should deform close to how
    its artist rigged it". Seeded poses, every joint N(0, σ) per axis, errors relative to the
    height. Measured over 20 poses (docs/lattice.md): σ = 0.2 mean 0.07 %, max 1.6 %;
    σ = 0.35 mean 0.12 %, max 2.6 % (the paper's volume-fraction weights on the same grid:
    0.74 % / 11.4 % and 1.2 % / 17.6 %)."""
    ch, lat = mannequin, mannequin_lattice
    assert lat.weights_from == "skin" and lat.n_cells <= DEFAULT_MAX_CELLS
    height = float(np.ptp(ch.vertices[:, 1]))
    near = lattice_vs_skin(ch, lat, random_poses(ch.skeleton, 0.2, 8, seed=0)) / height
    assert near.mean() < 0.002 and near.max() < 0.025               # targets: 0.3 %, 2–3 %
    far = lattice_vs_skin(ch, lat, random_poses(ch.skeleton, 0.35, 4, seed=1)) / height
    assert far.mean() < 0.003 and far.max() < 0.035
    # the paper's rule on the same grid, for scale
    cells = build_lattice(ch.vertices, ch.skeleton, faces=ch.faces, weights="cells",
                          skin_joints=ch.skin_joints, skin_weights=ch.skin_weights)
    before = lattice_vs_skin(ch, cells, random_poses(ch.skeleton, 0.2, 8, seed=0)) / height
    assert before.max() > 3 * near.max() and before.mean() > 5 * near.mean()


def test_mannequin_lattice_invariants(mannequin, mannequin_lattice):
    ch, lat = mannequin, mannequin_lattice
    W = lat.weights
    assert np.all(W >= 0)
    np.testing.assert_allclose(W.sum(axis=1), 1.0, atol=1e-12)      # partition of unity
    assert ((W > 0).sum(axis=1) <= lat.max_influences).all()
    assert lat.cell_bones.shape == (lat.n_cells,)                   # one bone per cell
    assert np.all(lat.volumes > 0)
    b = lat.bind(ch.vertices)
    assert lat.is_mesh(ch.vertices) and np.array_equal(b.cells, lat.mesh_cells)
    assert np.all(b.bary >= 0) and not b.clamped.any()
    np.testing.assert_allclose(b.apply(lat.vertices), ch.vertices, atol=1e-12)
    # every mesh vertex is in its cell, and its cell holds its skin's dominant bone or
    # shares a bone with it (copies carry their own fragment's bone)
    dom = ch.skin_joints[np.arange(ch.n_vertices), np.argmax(ch.skin_weights, axis=1)]
    same = lat.cell_bones[b.cells] == dom
    assert same.mean() > 0.95
    # a rigid motion of the whole skeleton moves the mesh rigidly, exactly, either blend
    from vdanim.rotations import matrix_to_expmap

    R, t = random_rigid(np.random.default_rng(7))
    pose = Pose.rest(ch.skeleton)
    pose.rotations[0] = matrix_to_expmap(R)
    pose.root = R @ ch.skeleton.rest_positions[0] + t
    for blend in ("linear", "dual_quaternion"):
        v = ch.posed_vertices(pose, blend)
        np.testing.assert_allclose(v, ch.vertices @ R.T + t, atol=1e-12)


def test_refining_where_bones_meet_follows_the_artist_skin_closer(mannequin):
    ch = mannequin
    kw = dict(faces=ch.faces, skin_joints=ch.skin_joints, skin_weights=ch.skin_weights,
              resolution=12, weights="cells")
    coarse = build_lattice(ch.vertices, ch.skeleton, **kw)
    fine = build_lattice(ch.vertices, ch.skeleton, refine_boundaries=1, **kw)
    assert fine.grid is None and fine.n_cells > coarse.n_cells
    assert np.all(fine.volumes > 0) and face_multiplicity(fine.tets).max() == 2
    rng = np.random.default_rng(5)
    pose = Pose.rest(ch.skeleton)
    pose.rotations[:] = rng.normal(0.0, 0.2, size=pose.rotations.shape)
    M = ch.skeleton.bone_transforms(pose)
    ref = ch.skinned_vertices(pose)
    err = [np.linalg.norm(lat.bind(ch.vertices).apply(skin_lattice(lat, M)) - ref, axis=1).mean()
           for lat in (coarse, fine)]
    assert err[1] < 0.7 * err[0]


# -- bad input -----------------------------------------------------------------------------------
def test_skin_options_are_checked(arm):
    kw = dict(faces=arm.faces, resolution=6)
    with pytest.raises(InputError, match="weights='skin' needs"):
        build_lattice(arm.vertices, arm.skeleton, weights="skin", **kw)
    with pytest.raises(InputError, match="unknown weights"):
        build_lattice(arm.vertices, arm.skeleton, weights="smooth", **kw)
    with pytest.raises(InputError, match="needs the skin"):
        build_lattice(arm.vertices, arm.skeleton, separate="skin", **kw)
    with pytest.raises(InputError, match="unknown separate"):
        build_lattice(arm.vertices, arm.skeleton, separate="bones", skin_joints=arm.skin_joints,
                      skin_weights=arm.skin_weights, **kw)
    with pytest.raises(InputError, match="refine_error"):
        build_lattice(arm.vertices, arm.skeleton, refine_error=0.0,
                      skin_joints=arm.skin_joints, skin_weights=arm.skin_weights, **kw)
    no_skin = build_lattice(arm.vertices, arm.skeleton, **kw)
    assert no_skin.weights_from == "cells" and no_skin.mesh_cells is None


def test_bad_build_options_are_refused(arm):
    V, sk = arm.vertices, arm.skeleton
    skin = dict(skin_joints=arm.skin_joints, skin_weights=arm.skin_weights)
    for kw, match in [
        (dict(resolution="a"), "resolution must be an integer"),
        (dict(resolution=2.5), "resolution must be an integer"),
        (dict(dilation="a"), "dilation"),
        (dict(max_influences=0), "max_influences"),
        (dict(smoothing=-1), "smoothing"),
        (dict(refine_boundaries="a"), "refine_boundaries"),
        (dict(fill="no"), "fill must be True or False"),
        (dict(cell_size="x"), "cell_size"),
        (dict(skin_joints=arm.skin_joints), "both skin_joints and skin_weights"),
        (dict(max_cells=0, **skin), "max_cells"),
        (dict(refine_error=float("nan"), **skin), "refine_error"),
        (dict(skin_joints=arm.skin_joints + 5, skin_weights=arm.skin_weights), "joint numbers"),
    ]:
        with pytest.raises(InputError, match=match):
            build_lattice(V, sk, resolution=kw.pop("resolution", 6), **kw)
    with pytest.raises(DegenerateInputError, match="no skin weight"):
        build_lattice(V, sk, skin_joints=arm.skin_joints, skin_weights=0 * arm.skin_weights)
    with pytest.raises(InputError, match="Skeleton"):
        build_lattice(V, None)


def test_bad_user_lattices_are_refused(arm, arm_cells):
    V, T, sk = arm_cells.vertices, arm_cells.tets, arm.skeleton
    with pytest.raises(InputError, match="cell_bones must have shape"):
        lattice_from_tetrahedra(V, T, sk, cell_bones=np.array([0, 1]))
    with pytest.raises(AssetError, match="cell 0 has 9"):
        lattice_from_tetrahedra(V, T, sk, cell_bones=np.full(len(T), 9))
    with pytest.raises(InputError, match="integers"):
        lattice_from_tetrahedra(V, T, sk, cell_bones=np.full(len(T), 0.5))
    with pytest.raises(InputError, match="tets must be integers"):
        lattice_from_tetrahedra(V, T + 0.5, sk)
    with pytest.raises(AssetError, match="belong to no tetrahedron"):
        lattice_from_tetrahedra(np.concatenate([V, [[9.0, 9.0, 9.0]]]), T, sk)
    with pytest.raises(InputError, match="Skeleton"):
        lattice_from_tetrahedra(V, T, None)
