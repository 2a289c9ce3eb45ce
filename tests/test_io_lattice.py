"""Lattice files: the .npz round trip (edits included, version 1 still read), TetGen and
meshio tetrahedral meshes as user lattices, and truncated, corrupt or malformed files
refused (vdanim.io.lattice_npz, vdanim.io.tetgen)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from lattice_helpers import (  # noqa: F401  (the arm, arm_lattice, arm_cells, mannequin fixtures)
    arm_cells_fixture,
    arm_fixture,
    arm_lattice_fixture,
    lattice_vs_skin,
    mannequin_lattice_fixture,
    random_poses,
)
from vdanim.errors import AssetError, DegenerateInputError, InputError
from vdanim.io.lattice_npz import load_lattice, save_lattice
from vdanim.io.tetgen import lattice_from_file, read_tetgen, read_tetrahedra, write_tetgen
from vdanim.lattice import lattice_from_tetrahedra, skin_lattice


# -- the .npz file -------------------------------------------------------------------------------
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


def test_only_a_lattice_is_saved(tmp_path, arm_lattice):
    with pytest.raises(InputError, match="expected a vdanim Lattice, got dict"):
        save_lattice({"vertices": arm_lattice.vertices}, tmp_path / "x.npz")
    assert not (tmp_path / "x.npz").exists()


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


# -- TetGen and meshio tetrahedral meshes --------------------------------------------------------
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


def test_bad_tetgen_files_are_refused(tmp_path, arm, arm_cells):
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
