"""Lattice: Kuhn cells, build, cell bones and weights, bones blending, edits, files."""

from __future__ import annotations

import os

import numpy as np
import pytest

from lattice_helpers import make_arm
from vdanim.character import load_character
from vdanim.errors import AssetError, DegenerateInputError, InputError
from vdanim.io.tetgen import read_tetgen, read_tetrahedra, write_tetgen
from vdanim.lattice import (
    KUHN_CORNERS,
    build_lattice,
    lattice_from_file,
    lattice_from_tetrahedra,
    lattice_rotations,
    load_lattice,
    posed_vertices,
    skin_lattice,
    tet_volumes,
)
from vdanim.pose import Pose
from vdanim.skinning import dual_quaternion_blend, linear_blend


@pytest.fixture(scope="module")
def arm():
    return make_arm()


@pytest.fixture(scope="module")
def arm_lattice(arm):
    return build_lattice(arm.vertices, arm.skeleton, faces=arm.faces,
                         skin_joints=arm.skin_joints, skin_weights=arm.skin_weights,
                         resolution=12)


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


def test_weights_come_from_the_cells_that_share_the_vertex(arm_lattice):
    lat = arm_lattice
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
    path = arm_lattice.save(tmp_path / "sub" / "arm.lattice.npz")
    assert sorted(os.listdir(path.parent)) == ["arm.lattice.npz"]   # no temp file left
    back = load_lattice(path)
    for name in ("vertices", "tets", "cell_bones", "weights"):
        np.testing.assert_array_equal(getattr(back, name), getattr(arm_lattice, name))
    assert back.bone_names == arm_lattice.bone_names
    np.testing.assert_array_equal(back.grid.cubes, arm_lattice.grid.cubes)
    b1, b2 = back.bind(arm.vertices), arm_lattice.bind(arm.vertices)
    np.testing.assert_array_equal(b1.cells, b2.cells)
    fine = arm_lattice.refined(np.arange(10), rounds=1)
    back = load_lattice(fine.save(tmp_path / "fine.npz"))
    assert back.grid is None and back.n_cells == fine.n_cells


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


def test_tetgen_round_trip_and_user_lattice(tmp_path, arm, arm_lattice):
    write_tetgen(tmp_path / "arm", arm_lattice.vertices, arm_lattice.tets,
                 arm_lattice.cell_bones)
    nodes, tets, attrs = read_tetgen(tmp_path / "arm.ele")
    np.testing.assert_array_equal(nodes, arm_lattice.vertices)
    np.testing.assert_array_equal(tets, arm_lattice.tets)
    np.testing.assert_array_equal(attrs, arm_lattice.cell_bones)
    user = lattice_from_file(tmp_path / "arm.node", arm.skeleton, cell_bones="attribute")
    assert user.grid is None
    np.testing.assert_array_equal(user.weights, arm_lattice.weights)
    b = user.bind(arm.vertices)                                    # general point location
    np.testing.assert_allclose(b.apply(user.vertices), arm.vertices, atol=1e-12)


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
    with pytest.raises(InputError, match="meshio"):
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


def test_mannequin_default_lattice_and_artist_skin_fidelity(mannequin):
    ch = mannequin
    ch.lattice = None
    rest = ch.posed_vertices(Pose.rest(ch.skeleton))
    lat = ch.lattice
    assert 1_000 <= lat.n_cells <= 10_000
    np.testing.assert_allclose(rest, ch.vertices, atol=1e-12)
    height = float(np.ptp(ch.vertices[:, 1]))
    rng = np.random.default_rng(0)
    means = []
    for _ in range(4):
        pose = Pose.rest(ch.skeleton)
        pose.rotations[:] = rng.normal(0.0, 0.2, size=pose.rotations.shape)
        d = np.linalg.norm(ch.posed_vertices(pose) - ch.skinned_vertices(pose), axis=1)
        means.append(d.mean() / height)
    assert np.mean(means) < 0.01                                   # < 1 % of the height


def test_refining_where_bones_meet_follows_the_artist_skin_closer(mannequin):
    ch = mannequin
    kw = dict(faces=ch.faces, skin_joints=ch.skin_joints, skin_weights=ch.skin_weights,
              resolution=12)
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
