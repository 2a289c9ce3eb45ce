"""Tests of vdanim.io.meshfile (OBJ/PLY) and vdanim.atomic."""

from __future__ import annotations

import os

import numpy as np
import pytest

from vdanim.atomic import atomic_path, atomic_write_bytes, atomic_write_text
from vdanim.errors import AssetError
from vdanim.io.meshfile import read_mesh, read_obj, read_ply, write_obj, write_ply

QUAD_V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 1]])


def test_obj_corners_polygons_and_negative_indices(tmp_path):
    p = tmp_path / "m.obj"
    p.write_text(
        "# comment\nmtllib x.mtl\no thing\n"
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
        "f 1/1/1 2/1/1 3/1/1 4/1/1\n"        # a quad → 2 triangles
        "v 0.5 0.5 1.0 1.0\n"                 # w coordinate ignored
        "f -1//1 -5//1 -4//1\n"               # relative indices
        "l 1 2\n"
    )
    V, F = read_obj(p)
    np.testing.assert_array_equal(V, QUAD_V)
    assert F.tolist() == [[0, 1, 2], [0, 2, 3], [4, 0, 1]]


def test_obj_errors_name_the_line(tmp_path):
    p = tmp_path / "bad.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nf 1 2 3\n")
    with pytest.raises(AssetError, match=r"bad\.obj:3: face corner 3 references a missing"):
        read_obj(p)
    p.write_text("v 0 0 zero\n")
    with pytest.raises(AssetError, match=r"bad\.obj:1: bad vertex"):
        read_obj(p)
    p.write_text("v 0 0 0\n")
    with pytest.raises(AssetError, match="no faces"):
        read_obj(p)


@pytest.mark.parametrize("binary", [True, False])
def test_ply_round_trip(tmp_path, binary):
    rng = np.random.default_rng(0)
    V = rng.normal(size=(30, 3))
    F = rng.integers(0, 30, size=(40, 3))
    path = write_ply(tmp_path / "m.ply", V, F, binary=binary)
    V2, F2 = read_mesh(path)
    np.testing.assert_array_equal(V2, V)
    np.testing.assert_array_equal(F2, F)


def test_ply_big_endian_polygons_and_extra_elements(tmp_path):
    header = (
        b"ply\nformat binary_big_endian 1.0\ncomment test\n"
        b"element vertex 5\nproperty float x\nproperty float y\nproperty float z\n"
        b"property uchar red\n"
        b"element face 2\nproperty list uchar int vertex_indices\nproperty short flags\n"
        b"element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n"
    )
    vt = np.zeros(5, dtype=[("x", ">f4"), ("y", ">f4"), ("z", ">f4"), ("r", "u1")])
    vt["x"], vt["y"], vt["z"] = QUAD_V.T
    body = vt.tobytes()
    body += np.array([4], ">u1").tobytes() + np.array([0, 1, 2, 3], ">i4").tobytes()
    body += np.array([7], ">i2").tobytes()
    body += np.array([3], ">u1").tobytes() + np.array([4, 0, 1], ">i4").tobytes()
    body += np.array([7], ">i2").tobytes()
    body += np.array([0, 1], ">i4").tobytes()
    (tmp_path / "be.ply").write_bytes(header + body)
    V, F = read_ply(tmp_path / "be.ply")
    np.testing.assert_array_equal(V, QUAD_V)
    assert F.tolist() == [[0, 1, 2], [0, 2, 3], [4, 0, 1]]


def test_ply_ascii_polygons(tmp_path):
    (tmp_path / "a.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 5\nproperty double x\nproperty double y\n"
        "property double z\nelement face 2\nproperty list uchar uint vertex_index\nend_header\n"
        + "\n".join(" ".join(map(str, v)) for v in QUAD_V) + "\n4 0 1 2 3\n3 4 0 1\n"
    )
    V, F = read_ply(tmp_path / "a.ply")
    np.testing.assert_array_equal(V, QUAD_V)
    assert F.tolist() == [[0, 1, 2], [0, 2, 3], [4, 0, 1]]


def test_ply_errors(tmp_path):
    p = tmp_path / "bad.ply"
    p.write_bytes(b"not a ply")
    with pytest.raises(AssetError, match=r"bad\.ply: not a PLY file"):
        read_ply(p)
    write_ply(p, QUAD_V, [[0, 1, 9]])
    with pytest.raises(AssetError, match=r"face 0 references a vertex outside 0\.\.4"):
        read_ply(p)
    data = p.read_bytes()
    p.write_bytes(data[:-6])
    with pytest.raises(AssetError, match="ends inside element 'face'"):
        read_ply(p)


def test_obj_write_read_is_exact(tmp_path):
    V = np.random.default_rng(2).normal(size=(10, 3))
    F = np.array([[0, 1, 2], [3, 4, 5]])
    V2, F2 = read_obj(write_obj(tmp_path / "x.obj", V, F))
    np.testing.assert_array_equal(V2, V)
    np.testing.assert_array_equal(F2, F)


# -- atomic writes ---------------------------------------------------------------------------
def test_atomic_write_replaces_and_leaves_no_temp_file(tmp_path):
    p = tmp_path / "f.txt"
    atomic_write_text(p, "one")
    os.chmod(p, 0o640)
    atomic_write_bytes(p, b"two")
    assert p.read_bytes() == b"two"
    assert (p.stat().st_mode & 0o777) == 0o640  # permissions kept
    assert sorted(x.name for x in tmp_path.iterdir()) == ["f.txt"]


def test_atomic_write_failure_keeps_the_old_file(tmp_path):
    p = tmp_path / "f.txt"
    atomic_write_text(p, "old")

    class Boom:
        def __len__(self):
            return 3

    with pytest.raises(TypeError):
        atomic_write_bytes(p, Boom())  # type: ignore[arg-type]
    assert p.read_text() == "old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["f.txt"]


def test_atomic_path_renames_on_success_with_the_mode_and_extension(tmp_path):
    p = tmp_path / "clip.mp4"
    with atomic_path(p) as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".clip.mp4.")
        assert tmp.suffix == ".mp4" and not p.exists()
        tmp.write_bytes(b"new")            # a writer that opens the file by name
    assert p.read_bytes() == b"new"
    assert (p.stat().st_mode & 0o777) == 0o644  # a new file is readable by all
    os.chmod(p, 0o600)
    with atomic_path(p) as tmp:
        tmp.write_bytes(b"newer")
    assert p.read_bytes() == b"newer" and (p.stat().st_mode & 0o777) == 0o600  # mode kept
    assert sorted(x.name for x in tmp_path.iterdir()) == ["clip.mp4"]


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_atomic_path_failure_keeps_the_old_file(tmp_path, exc):
    p = tmp_path / "f.png"
    p.write_bytes(b"old")
    with pytest.raises(exc), atomic_path(p) as tmp:
        tmp.write_bytes(b"half")
        raise exc("interrupted")
    assert p.read_bytes() == b"old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["f.png"]
    with pytest.raises(Exception, match="does not exist"), atomic_path(tmp_path / "no" / "f"):
        pass
    with pytest.raises(Exception, match="is a folder"), atomic_path(tmp_path):
        pass


def test_mesh_readers_read_regular_files_only(tmp_path):
    os.mkfifo(tmp_path / "pipe.obj")
    os.mkfifo(tmp_path / "pipe.ply")
    (tmp_path / "dir.obj").mkdir()
    for name, match in (("pipe.obj", "FIFO"), ("pipe.ply", "FIFO"), ("dir.obj", "a folder"),
                        ("gone.ply", "no such file")):
        with pytest.raises(AssetError, match=f"{name}: .*{match}"):   # and no hang on a FIFO
            read_mesh(tmp_path / name)
