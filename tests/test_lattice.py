"""Lattice: Kuhn cells, build, cell bones and weights, bones blending, edits, files, and how
closely the default lattice follows an artist's skin (cell copies, fitted weights, adaptive
refinement)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from lattice_helpers import (  # noqa: F401  (the arm, arm_lattice fixtures)
    arm_fixture,
    arm_lattice_fixture,
    build_arm_lattice,
)
from vdanim.character import load_character
from vdanim.errors import AssetError, DegenerateInputError, InputError
from vdanim.io.lattice_npz import load_lattice, save_lattice
from vdanim.io.tetgen import lattice_from_file, read_tetgen, read_tetrahedra, write_tetgen
from vdanim.lattice import (
    DEFAULT_MAX_CELLS,
    KUHN_CORNERS,
    build_lattice,
    lattice_from_tetrahedra,
    lattice_rotations,
    posed_vertices,
    skin_lattice,
    tet_volumes,
)
from vdanim.pose import Pose
from vdanim.skinning import dual_quaternion_blend, linear_blend


@pytest.fixture(scope="module")
def arm_cells(arm):
    """The paper's rule: vertex weights = volume fractions of the cells' bones."""
    return build_arm_lattice(arm, weights="cells")


def face_multiplicity(tets: np.ndarray) -> np.ndarray:
    faces = np.sort(tets[:, [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]].reshape(-1, 3), axis=1)
    _, counts = np.unique(faces, axis=0, return_counts=True)
    return counts


def random_rigid(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    from vdanim.rotations import expmap_to_matrix

    return expmap_to_matrix(rng.normal(size=3)), rng.normal(size=3)


# -- Kuhn / Freudenthal ------------------------------------------------------------------------
def test_kuhn_cube_is_six_positive_tets_that_tile_it():
    V = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], float)
    code = KUHN_CORNERS @ np.array([1, 2, 4])                     # corner bit codes
    vol = tet_volumes(V, code)
    np.testing.assert_allclose(vol, 1 / 6)
    # every tet holds the main diagonal, and the 6 are distinct
    assert np.all((code == 0).any(1) & (code == 7).any(1))
    assert len({tuple(sorted(c)) for c in code.tolist()}) == 6


def test_grid_lattice_is_conforming_and_positive(arm_lattice):
    lat = arm_lattice
    assert np.all(lat.volumes > 0)
    assert face_multiplicity(lat.tets).max() == 2                 # no face in 3 cells
    h = lat.grid.spacing
    np.testing.assert_allclose(lat.volumes.sum(), lat.grid.cubes.shape[0] * h**3)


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


# -- cell bones and vertex weights -----------------------------------------------------------
@pytest.mark.parametrize("rule", ["skin", "nearest"])
def test_cell_bones_follow_the_limb(arm, rule):
    lat = build_lattice(arm.vertices, arm.skeleton, faces=arm.faces,
                        skin_joints=arm.skin_joints, skin_weights=arm.skin_weights,
                        resolution=12, cell_bones=rule)
    x = lat.centroids[:, 0]
    assert np.all(lat.cell_bones[x < 0.2] == 0)
    assert np.all(lat.cell_bones[(x > 0.4) & (x < 0.58)] == 1)


def test_weights_come_from_the_cells_that_share_the_vertex(arm_cells):
    lat = arm_cells
    assert lat.weights_from == "cells" and lat.mesh_cells is None
    W = lat.weights
    np.testing.assert_allclose(W.sum(axis=1), 1.0)
    assert ((W > 0).sum(axis=1) <= lat.max_influences).all()
    # recompute by hand: fraction of each vertex's (equal-volume) cells of each bone
    counts = np.zeros_like(W)
    np.add.at(counts, (lat.tets.ravel(), np.repeat(lat.cell_bones, 4)), 1.0)
    np.testing.assert_allclose(W, counts / counts.sum(axis=1, keepdims=True))


def test_smoothing_widens_the_blend(arm):
    kw = dict(faces=arm.faces, skin_joints=arm.skin_joints, skin_weights=arm.skin_weights,
              resolution=12)
    a = build_lattice(arm.vertices, arm.skeleton, **kw)
    b = build_lattice(arm.vertices, arm.skeleton, smoothing=3, **kw)
    mixed = lambda lat: int(((lat.weights > 0).sum(1) > 1).sum())  # noqa: E731
    assert mixed(b) > mixed(a)
    np.testing.assert_allclose(b.weights.sum(axis=1), 1.0)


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


# -- posing ------------------------------------------------------------------------------------
def test_undeformed_lattice_reproduces_the_mesh(arm):
    arm.lattice = None
    v = posed_vertices(arm, Pose.rest(arm.skeleton))
    np.testing.assert_allclose(v, arm.vertices, atol=1e-12)
    assert arm.lattice is not None                                  # built on first use


@pytest.mark.parametrize("blend", ["linear", "dual_quaternion"])
def test_rigid_motion_of_the_whole_skeleton_is_exact(arm, arm_lattice, blend):
    rng = np.random.default_rng(1)
    R, t = random_rigid(rng)
    from vdanim.rotations import matrix_to_expmap

    pose = Pose.rest(arm.skeleton)
    pose.rotations[0] = matrix_to_expmap(R)
    pose.root = R @ arm.skeleton.rest_positions[0] + t
    arm.lattice = arm_lattice
    v = posed_vertices(arm, pose, blend)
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


# -- edits ------------------------------------------------------------------------------------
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


# -- files ------------------------------------------------------------------------------------
def test_save_and_load_round_trip(tmp_path, arm, arm_lattice):
    path = save_lattice(arm_lattice, tmp_path / "sub" / "arm.lattice.npz")
    assert sorted(os.listdir(path.parent)) == ["arm.lattice.npz"]   # no temp file left
    back = load_lattice(path)
    for name in ("vertices", "tets", "cell_bones", "weights"):
        np.testing.assert_array_equal(getattr(back, name), getattr(arm_lattice, name))
    assert back.bone_names == arm_lattice.bone_names
    np.testing.assert_array_equal(back.grid.cubes, arm_lattice.grid.cubes)
    b1, b2 = back.bind(arm.vertices), arm_lattice.bind(arm.vertices)
    np.testing.assert_array_equal(b1.cells, b2.cells)
    fine = arm_lattice.refined(np.arange(10), rounds=1)
    back = load_lattice(save_lattice(fine, tmp_path / "fine.npz"))
    assert back.grid is None and back.n_cells == fine.n_cells


def test_version_1_files_still_load(tmp_path, arm_cells):
    import json

    path = save_lattice(arm_cells, tmp_path / "v2.npz")
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    header = json.loads(str(arrays.pop("header")))
    header["version"] = 1
    del header["weights_from"]
    np.savez(tmp_path / "v1.npz", header=np.array(json.dumps(header)), **arrays)
    back = load_lattice(tmp_path / "v1.npz")
    assert back.weights_from == "cells" and back.mesh_cells is None
    np.testing.assert_array_equal(back.weights, arm_cells.weights)


def test_load_rejects_bad_files(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(AssetError):
        load_lattice(bad)
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(AssetError, match="header"):
        load_lattice(tmp_path / "other.npz")
    with pytest.raises(InputError, match="no lattice file"):
        load_lattice(tmp_path / "missing.npz")


def test_tetgen_round_trip_and_user_lattice(tmp_path, arm, arm_cells):
    write_tetgen(tmp_path / "arm", arm_cells.vertices, arm_cells.tets, arm_cells.cell_bones)
    nodes, tets, attrs = read_tetgen(tmp_path / "arm.ele")
    np.testing.assert_array_equal(nodes, arm_cells.vertices)
    np.testing.assert_array_equal(tets, arm_cells.tets)
    np.testing.assert_array_equal(attrs, arm_cells.cell_bones)
    user = lattice_from_file(tmp_path / "arm.node", arm.skeleton, cell_bones="attribute")
    assert user.grid is None
    np.testing.assert_array_equal(user.weights, arm_cells.weights)
    b = user.bind(arm.vertices)                                    # general point location
    np.testing.assert_allclose(b.apply(user.vertices), arm.vertices, atol=1e-12)
    # with the mesh and its skin, a user lattice's weights are fitted to the skin
    fitted = lattice_from_file(tmp_path / "arm.node", arm.skeleton, cell_bones="attribute",
                               vertices=arm.vertices, skin_joints=arm.skin_joints,
                               skin_weights=arm.skin_weights)
    assert fitted.weights_from == "skin" and fitted.n_cells == user.n_cells
    np.testing.assert_array_equal(fitted.cell_bones, user.cell_bones)
    poses = random_poses(arm.skeleton, 0.3, 4, seed=3)
    assert lattice_vs_skin(arm, fitted, poses).max() < 0.8 * lattice_vs_skin(arm, user,
                                                                            poses).max()


def test_tetgen_reader_handles_comments_one_based_and_inverted_cells(tmp_path, arm):
    (tmp_path / "t.node").write_text(
        "# a unit corner\n4 3 0 0\n1 0 0 0\n2 1 0 0 # x\n3 0 1 0\n\n4 0 0 1\n")
    (tmp_path / "t.ele").write_text("1 4 0\n1 1 3 2 4\n")        # negatively oriented
    nodes, tets, attrs = read_tetrahedra(tmp_path / "t.node")
    assert attrs is None and tets.tolist() == [[0, 2, 1, 3]]
    lat = lattice_from_tetrahedra(nodes, tets, arm.skeleton, cell_bones=np.array([0]))
    assert lat.volumes[0] == pytest.approx(1 / 6)
    (tmp_path / "u.node").write_text("2 3 0 0\n0 0 0 0\n1 1 0 0\n")
    (tmp_path / "u.ele").write_text("1 4 0\n0 0 1 2 3\n")
    with pytest.raises(AssetError, match="refers to a point"):
        read_tetgen(tmp_path / "u")
    flat = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])
    with pytest.raises(DegenerateInputError, match="zero volume"):
        lattice_from_tetrahedra(flat, [[0, 1, 2, 3]], arm.skeleton, cell_bones=np.array([0]))
    with pytest.raises(InputError, match="no such file"):
        read_tetrahedra(tmp_path / "mesh.vtu")


def test_lattice_for_another_skeleton_is_refused(arm_lattice):
    from lattice_helpers import ArmCharacter
    from vdanim.skeleton import Skeleton

    sk = Skeleton(["a", "b", "c"], np.array([-1, 0, 1]), np.tile(np.eye(4), (3, 1, 1)))
    ch = ArmCharacter(np.zeros((1, 3)), np.zeros((0, 3), int), sk, lattice=arm_lattice)
    with pytest.raises(InputError, match="rebuild the lattice"):
        posed_vertices(ch, Pose.rest(sk))


# -- the bundled mannequin (29 intersecting pieces) -------------------------------------------
@pytest.fixture(scope="module")
def mannequin():
    return load_character("mannequin")


def random_poses(skeleton, sigma: float, n: int, seed: int) -> list[Pose]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        pose = Pose.rest(skeleton)
        pose.rotations[:] = rng.normal(0.0, sigma, size=pose.rotations.shape)
        out.append(pose)
    return out


def lattice_vs_skin(ch, lat, poses) -> np.ndarray:
    """(P, V) distances between the lattice-posed mesh and the asset's own LBS."""
    b = lat.bind(ch.vertices)
    out = []
    for pose in poses:
        M = ch.skeleton.bone_transforms(pose)
        ref = linear_blend(ch.vertices, ch.skin_joints, ch.skin_weights, M)
        out.append(np.linalg.norm(b.apply(skin_lattice(lat, M)) - ref, axis=1))
    return np.array(out)


@pytest.fixture(scope="module")
def mannequin_lattice(mannequin):
    mannequin.lattice = None
    rest = mannequin.posed_vertices(Pose.rest(mannequin.skeleton))     # built with defaults
    np.testing.assert_allclose(rest, mannequin.vertices, atol=1e-12)   # rest: exact
    return mannequin.lattice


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


def two_legs(gap: float = 0.02, bridge: bool = False):
    """Two vertical tubes (radius 3 cm, 0.5 m long) ``gap`` apart, each rigidly skinned to
    its own bone, children of a root with no skin (the legs of a T-pose). ``bridge`` adds one
    triangle joining their bottom rings: a connected mesh across two unrelated bones."""
    from lattice_helpers import ArmCharacter, translation, tube
    from vdanim.skeleton import Skeleton

    V0, F0 = tube(length=0.5, radius=0.03, n_around=12, n_along=21)
    V0 = V0[:, [1, 0, 2]] * [1.0, -1.0, 1.0]                       # along −y
    off = 0.03 + gap / 2
    n = V0.shape[0]
    V = np.concatenate([V0 + [off, 0.0, 0.0], V0 - [off, 0.0, 0.0]])
    F = np.concatenate([F0, F0 + n])
    if bridge:
        bottom = np.flatnonzero(np.isclose(V0[:, 1], -0.5))[:12]    # the last ring
        i = bottom[np.argmin(V0[bottom, 0])]                       # left tube, inner side
        k = bottom[np.argsort(V0[bottom, 0])[1]]
        j = n + bottom[np.argmax(V0[bottom, 0])]                   # right tube, inner side
        F = np.concatenate([F, [[i, j, k]]])
    sj = np.repeat([[1], [2]], n, axis=0)
    rest = np.stack([translation([0.0, 0.0, 0.0]), translation([off, 0.0, 0.0]),
                     translation([-off, 0.0, 0.0])])
    sk = Skeleton(["root", "left", "right"], np.array([-1, 0, 0]), rest)
    return ArmCharacter(V, F, sk, sj, np.ones((2 * n, 1)))


def legs_pose(sk):
    pose = Pose.rest(sk)
    pose.rotations[1] = [0.5, 0.0, 0.3]
    pose.rotations[2] = [-0.4, 0.2, 0.0]
    return pose


def test_cells_are_copied_between_limbs_that_touch():
    ch = two_legs()
    kw = dict(faces=ch.faces, skin_joints=ch.skin_joints, skin_weights=ch.skin_weights,
              resolution=8)
    lat = build_lattice(ch.vertices, ch.skeleton, **kw)
    plain = build_lattice(ch.vertices, ch.skeleton, separate="none", refine_error=None, **kw)
    cells = build_lattice(ch.vertices, ch.skeleton, weights="cells", **kw)
    assert lat.n_vertices > plain.n_vertices                       # vertices between legs
    assert lat.n_cells == plain.n_cells == cells.n_cells            # split, cells the same
    np.testing.assert_array_equal(lat.cell_bones, cells.cell_bones)  # not copied: same bone
    np.testing.assert_array_equal(lat.vertices[lat.tets], plain.vertices[plain.tets])
    # each leg is carried by its own copies: the rigid skin is reproduced exactly
    err = lattice_vs_skin(ch, lat, [legs_pose(ch.skeleton)])
    assert err.max() < 1e-12
    assert lattice_vs_skin(ch, plain, [legs_pose(ch.skeleton)]).max() > 0.05
    assert lattice_vs_skin(ch, cells, [legs_pose(ch.skeleton)]).max() > 0.05


def test_copies_never_tear_a_connected_mesh():
    ch = two_legs(bridge=True)
    kw = dict(faces=ch.faces, skin_joints=ch.skin_joints, skin_weights=ch.skin_weights,
              resolution=8)
    lat = build_lattice(ch.vertices, ch.skeleton, refine_error=None, **kw)
    b = lat.bind(ch.vertices)
    # wherever two cells holding the two ends of a mesh edge meet, they share the lattice
    # vertex there: the piecewise-linear map is continuous along every edge
    from vdanim.lattice.skin_fit import mesh_edges

    E = mesh_edges(ch.faces)
    ca, cb = lat.tets[b.cells[E[:, 0]]], lat.tets[b.cells[E[:, 1]]]
    pa, pb = lat.vertices[ca], lat.vertices[cb]
    same_place = np.all(pa[:, :, None] == pb[:, None, :], axis=3)   # (E, 4, 4)
    same_index = ca[:, :, None] == cb[:, None, :]
    assert np.array_equal(same_place, same_index)
    plain = build_lattice(ch.vertices, ch.skeleton, separate="none", refine_error=None, **kw)
    assert lat.n_vertices > plain.n_vertices                       # still cut elsewhere
    # the bridge cannot follow both legs in a coarse cell; refinement narrows what it drags
    coarse = lattice_vs_skin(ch, lat, [legs_pose(ch.skeleton)]).max()
    fine = build_lattice(ch.vertices, ch.skeleton, **kw)
    assert lattice_vs_skin(ch, fine, [legs_pose(ch.skeleton)]).max() < 0.2 * coarse


def test_limbs_mode_keeps_a_chain_continuous(mannequin):
    ch = mannequin
    kw = dict(faces=ch.faces, skin_joints=ch.skin_joints, skin_weights=ch.skin_weights,
              refine_error=None)
    skin = build_lattice(ch.vertices, ch.skeleton, **kw)
    limbs = build_lattice(ch.vertices, ch.skeleton, separate="limbs", **kw)
    none = build_lattice(ch.vertices, ch.skeleton, separate="none", **kw)
    assert none.n_vertices < limbs.n_vertices < skin.n_vertices

    def split_along_the_leg(lat):
        """Nodes where a thigh cell and a shin cell use different lattice vertices."""
        hip, knee = ch.skeleton.index("L_Hip"), ch.skeleton.index("L_Knee")
        corner = lat.tets.ravel()
        bone = np.repeat(lat.cell_bones, 4)
        node = lat.nodes[corner]
        thigh = {(n, v) for n, v in zip(node[bone == hip], corner[bone == hip], strict=True)}
        shin = {(n, v) for n, v in zip(node[bone == knee], corner[bone == knee], strict=True)}
        by_node: dict = {}
        for n, v in thigh | shin:
            by_node.setdefault(n, set()).add(v)
        both = {n for n, _ in thigh} & {n for n, _ in shin}
        return sum(len(by_node[n]) > 1 and not ({v for m, v in thigh if m == n}
                                                & {v for m, v in shin if m == n})
                   for n in both)

    assert split_along_the_leg(limbs) == 0 < split_along_the_leg(skin)


def test_fitted_weights_follow_a_smooth_skin_better_than_volume_fractions(arm, arm_lattice):
    assert arm_lattice.weights_from == "skin" and arm_lattice.grid is not None  # not refined
    W = arm_lattice.weights
    assert np.all(W >= 0)
    np.testing.assert_allclose(W.sum(axis=1), 1.0, atol=1e-12)
    # a smooth skin is already followed well by the volume fractions (measured rms error at
    # resolution 4 / 8 / 12: 0.77 / 0.73 / 0.86 of theirs); the fit still does better
    kw = dict(faces=arm.faces, skin_joints=arm.skin_joints, skin_weights=arm.skin_weights,
              resolution=8, refine_error=None)
    fitted = build_lattice(arm.vertices, arm.skeleton, **kw)
    cells = build_lattice(arm.vertices, arm.skeleton, weights="cells", **kw)
    poses = random_poses(arm.skeleton, 0.3, 8, seed=3)
    rms = [np.sqrt((lattice_vs_skin(arm, lat, poses) ** 2).mean()) for lat in (fitted, cells)]
    assert rms[0] < 0.85 * rms[1]


def test_first_order_error_estimate_matches_small_rotations(arm, arm_lattice):
    """skin_error is sqrt(Σ over joints and three orthogonal axes of |d(error)/dθ|²)."""
    from vdanim.lattice.skin_fit import skin_error, skin_matrix

    lat = arm_lattice
    b = lat.bind(arm.vertices)
    S = skin_matrix(arm.skin_joints, arm.skin_weights, lat.n_bones)
    est = skin_error(lat.vertices, lat.weights, b.bary, b.corners, arm.vertices, S,
                     arm.skeleton)
    t = 1e-6
    total = np.zeros(arm.vertices.shape[0])
    for j in range(arm.skeleton.n_joints):
        for axis in np.eye(3):
            pose = Pose.rest(arm.skeleton)
            pose.rotations[j] = t * axis
            total += (lattice_vs_skin(arm, lat, [pose])[0] / t) ** 2
    assert est.max() > 1e-3                                         # something to compare
    np.testing.assert_allclose(np.sqrt(total), est, rtol=1e-4, atol=1e-7)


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


def test_splitting_unrelated_bones_separates_touching_limbs():
    from vdanim.lattice import split_unrelated_bones

    # two cubes side by side: left cells bone 1, right cells bone 2, both children of bone 0
    cubes = np.array([[0, 0, 0], [1, 0, 0]])
    V = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1, 2)], float)
    key = {tuple(p): i for i, p in enumerate(V.astype(int).tolist())}
    T = np.array([[key[tuple((c + o).tolist())] for o in KUHN_CORNERS[k]]
                  for c in cubes for k in range(6)])
    cb = np.repeat([1, 2], 6)
    parents = np.array([-1, 0, 0])
    V2, T2 = split_unrelated_bones(V, T, cb, parents)
    assert V2.shape[0] == V.shape[0] + 4                            # the shared face's 4
    assert not set(T2[:6].ravel()) & set(T2[6:].ravel())
    np.testing.assert_array_equal(V2[T2], V[T])                    # same geometry
    cb[0] = 0                                                       # a parent cell joins them
    V3, _ = split_unrelated_bones(V, T, cb, parents)
    assert V3.shape[0] < V2.shape[0]


def test_a_lattice_does_not_freeze_the_callers_arrays(arm):
    nodes = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    tets = np.array([[0, 1, 2, 3]])
    lat = lattice_from_tetrahedra(nodes, tets, arm.skeleton, cell_bones=np.array([0]))
    nodes[0, 0] = -0.5                                              # still writable
    assert lat.vertices[0, 0] == 0.0


# -- rigid motions, edits and files on the default (copied, refined) lattice ------------------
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


def test_edits_are_saved_and_loaded(tmp_path, mannequin, mannequin_lattice):
    ch, lat = mannequin, mannequin_lattice
    cell = int(lat.mesh_cells[100])
    corner = int(lat.tets[cell, 0])
    group = np.flatnonzero(lat.nodes == lat.nodes[corner])
    target = lat.vertices[corner] + 0.2 * (lat.centroids[cell] - lat.vertices[corner])
    edited = lat.moved(group, np.tile(target, (group.size, 1)))
    edited = edited.with_cell_bones([cell], ch.skeleton.index("Spine1"))
    edited = edited.refined((lat.centroids[cell], 0.1), rounds=3)
    assert edited.n_cells > lat.n_cells and edited.cell_bones[
        edited.mesh_cells[100]] == ch.skeleton.index("Spine1")
    back = load_lattice(save_lattice(edited, tmp_path / "edited.npz"))
    for name in ("vertices", "tets", "cell_bones", "weights", "mesh_vertices", "mesh_cells"):
        np.testing.assert_array_equal(getattr(back, name), getattr(edited, name))
    assert back.weights_from == edited.weights_from
    pose = random_poses(ch.skeleton, 0.3, 1, seed=13)[0]
    M = ch.skeleton.bone_transforms(pose)
    for blend in ("linear", "dual_quaternion"):
        np.testing.assert_array_equal(
            back.bind(ch.vertices).apply(skin_lattice(back, M, blend)),
            edited.bind(ch.vertices).apply(skin_lattice(edited, M, blend)))
    np.testing.assert_allclose(back.bind(ch.vertices).apply(back.vertices), ch.vertices,
                               atol=1e-12)


# -- user-supplied lattices through meshio ------------------------------------------------------
def test_any_meshio_volume_format_is_a_user_lattice(tmp_path, arm, arm_cells):
    try:                                  # an optional extra of vdanim; this test needs it
        import meshio
    except ImportError:
        pytest.fail("meshio is not installed: pip install meshio (vdanim's [dev] extra)")
    cells = [("tetra", arm_cells.tets)]
    for name in ("arm.vtu", "arm.msh"):
        path = tmp_path / name
        data = {"bone": [arm_cells.cell_bones.astype(float)]} if name.endswith("vtu") else \
            {"gmsh:physical": [arm_cells.cell_bones], "gmsh:geometrical": [arm_cells.cell_bones]}
        kw = {"file_format": "gmsh22", "binary": False} if name.endswith("msh") else {}
        meshio.write_points_cells(path, arm_cells.vertices, cells, cell_data=data, **kw)
        nodes, tets, attrs = read_tetrahedra(path)
        np.testing.assert_allclose(nodes, arm_cells.vertices, atol=1e-12)
        np.testing.assert_array_equal(tets, arm_cells.tets)
        np.testing.assert_array_equal(attrs, arm_cells.cell_bones)
        user = lattice_from_file(path, arm.skeleton, cell_bones="attribute")
        assert user.grid is None
        np.testing.assert_allclose(user.weights, arm_cells.weights, atol=1e-12)
        b = user.bind(arm.vertices)                                # general point location
        np.testing.assert_allclose(b.apply(user.vertices), arm.vertices, atol=1e-12)
    # 10-node tetrahedra: the corners are the lattice, the mid-edge nodes are dropped
    T = arm_cells.tets
    pairs = np.array([[0, 1], [1, 2], [0, 2], [0, 3], [1, 3], [2, 3]])
    P = arm_cells.vertices
    mids = 0.5 * (P[T[:, pairs[:, 0]]] + P[T[:, pairs[:, 1]]]).reshape(-1, 3)
    T10 = np.concatenate([T, P.shape[0] + np.arange(6 * T.shape[0]).reshape(-1, 6)], axis=1)
    meshio.write_points_cells(tmp_path / "arm10.vtu", np.concatenate([P, mids]),
                              [("tetra10", T10)])
    nodes, tets, attrs = read_tetrahedra(tmp_path / "arm10.vtu")
    assert attrs is None
    np.testing.assert_array_equal(nodes, P)
    np.testing.assert_array_equal(tets, T)
    # a file with no tetrahedra, and a broken one, are errors that say so
    meshio.write_points_cells(tmp_path / "tri.vtu", P, [("triangle", T[:, :3])])
    with pytest.raises(AssetError, match="no tetrahedra"):
        read_tetrahedra(tmp_path / "tri.vtu")
    (tmp_path / "broken.vtu").write_text("<VTKFile>not xml")
    with pytest.raises(AssetError, match="meshio could not read"):
        lattice_from_file(tmp_path / "broken.vtu", arm.skeleton)


def test_without_meshio_other_formats_are_refused(tmp_path, monkeypatch):
    import sys

    (tmp_path / "mesh.vtu").write_text("<VTKFile/>")
    monkeypatch.setitem(sys.modules, "meshio", None)               # import meshio fails
    with pytest.raises(InputError, match="pip install meshio"):
        read_tetrahedra(tmp_path / "mesh.vtu")


# -- bad input -------------------------------------------------------------------------------
def test_truncated_or_corrupt_lattice_files_are_refused(tmp_path, arm_lattice):
    import json

    path = save_lattice(arm_lattice, tmp_path / "good.npz")
    data = path.read_bytes()
    cases = {"truncated.npz": data[: len(data) // 2], "tail.npz": data[:-40], "empty.npz": b""}
    corrupt = bytearray(data)
    for k in range(200, 900, 7):
        corrupt[k] ^= 0xFF
    cases["corrupt.npz"] = bytes(corrupt)
    for name, blob in cases.items():
        (tmp_path / name).write_bytes(blob)
        with pytest.raises(AssetError, match="truncated or corrupt"):
            load_lattice(tmp_path / name)
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(str(arrays.pop("header")))

    def variant(name, head=None, **changes):
        a = {**arrays, **{k: v for k, v in changes.items() if v is not None}}
        for k, v in changes.items():
            if v is None:
                del a[k]
        h = dict(header, **(head or {}))
        h = {k: v for k, v in h.items() if v is not None}
        np.savez(tmp_path / name, header=np.array(json.dumps(h)), **a)
        return tmp_path / name

    bad = {
        "bone_names": variant("b1.npz", {"bone_names": None}),
        "bone_names ": variant("b2.npz", {"bone_names": 5}),
        "version": variant("b3.npz", {"version": "two"}),
        "smoothing": variant("b4.npz", {"smoothing": "x"}),
        "weights_from": variant("b5.npz", {"weights_from": "magic"}),
        "grid_cubes": variant("b6.npz", grid_cubes=None),
        "grid must": variant("b7.npz", {"grid": {"origin": [0, 0], "spacing": "x"}}),
        "does not match its cells": variant("b8.npz", grid_cubes=arrays["grid_cubes"][::-1]),
        "lie in the grid": variant("b9.npz", grid_cubes=arrays["grid_cubes"] + 1000),
        "tets must be integers": variant("b10.npz", tets=arrays["tets"] + 0.5),
        "index vertices": variant("b11.npz", tets=arrays["tets"] + 10**6),
        "sum to 1": variant("b12.npz", weights=-arrays["weights"]),
        "max_influences": variant("b13.npz", {"max_influences": -3}),
        "cell bones": variant("b14.npz", cell_bones=arrays["cell_bones"] + 50),
    }
    for match, p in bad.items():
        with pytest.raises(AssetError, match=match.strip()):
            load_lattice(p)
    with pytest.raises(InputError, match="file name"):
        load_lattice(None)


def test_bad_tetgen_files_and_user_lattices_are_refused(tmp_path, arm, arm_cells):
    write_tetgen(tmp_path / "t", arm_cells.vertices, arm_cells.tets, arm_cells.cell_bones)
    node = (tmp_path / "t.node").read_text()
    ele = (tmp_path / "t.ele").read_text().splitlines()

    def with_row(name, row, node_text=node):
        (tmp_path / f"{name}.node").write_text(node_text)
        (tmp_path / f"{name}.ele").write_text("\n".join(ele[:2] + [row] + ele[3:]) + "\n")
        return tmp_path / f"{name}.node"

    first = ele[2].split()
    cases = [
        ("refers to a point", with_row("oob", f"{first[0]} 1 2 3 999999 0")),
        ("refers to a point", with_row("zero", f"{first[0]} 0 2 3 4 0")),
        ("not a whole number", with_row("frac", f"{first[0]} 1 2 3 3.5 0")),
        ("zero volume", with_row("repeat", f"{first[0]} 1 1 3 4 0")),
        ("joint numbers 0..2; cell 0 has -1", with_row("neg", " ".join(first[:5]) + " -1")),
        ("joint numbers 0..2; cell 0 has 77", with_row("big", " ".join(first[:5]) + " 77")),
        ("must be joint numbers \\(integers\\)",
         with_row("half", " ".join(first[:5]) + " 0.5")),
        ("header must give", with_row("count", ele[2],
                                      "\n".join(["-5 3 0 0"] + node.splitlines()[2:]))),
    ]
    for match, p in cases:
        with pytest.raises((AssetError, DegenerateInputError), match=match):
            lattice_from_file(p, arm.skeleton, cell_bones="attribute")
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


def test_bad_build_and_edit_options_are_refused(arm, arm_lattice):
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
