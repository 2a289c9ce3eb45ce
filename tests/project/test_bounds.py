"""Issue 11, item 7 (bounds): numbers far beyond any real character or sketch are refused up
front with a message naming them — a ±3e38 m vertex (a float32 at its limit), a size of 10³⁰
px in project.json or a marks file, a joint mark at 10¹² px."""

from __future__ import annotations

import json

import numpy as np
import pytest

from project_helpers import one_line, one_sketch_project, run
from vdanim.character import MAX_COORDINATE_M, Character
from vdanim.cli import EXIT_BAD_INPUT
from vdanim.errors import AssetError
from vdanim.project import load_project
from vdanim.project.schema import MAX_SIZE_PX
from vdanim.skeleton import Skeleton

SKELETON = ('{"joints": [{"name": "base", "parent": null, "head": [0, 0, 0]},'
            '{"name": "top", "parent": "base", "head": [0, 1, 0]}]}')


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    return one_sketch_project(tmp_path_factory.mktemp("bounds"))




@pytest.mark.parametrize("y", ["3e38", "-3.4e38", "2e6"])
def test_a_mesh_vertex_beyond_a_million_metres_is_refused_by_new(tmp_path, y):
    (tmp_path / "m.obj").write_text(f"v 0 0 0\nv 1 0 0\nv 0 {y} 0\nf 1 2 3\n")
    (tmp_path / "s.json").write_text(SKELETON)
    code, _, err = run("new", tmp_path / "p", "--character", tmp_path / "m.obj",
                       "--skeleton", tmp_path / "s.json")
    line = one_line(err)
    assert code == EXIT_BAD_INPUT and "m.obj" in line and "vertex 2 is at" in line
    assert "beyond ±1e+06 m" in line and "units" in line
    assert not (tmp_path / "p").exists()


def test_the_bound_is_in_the_character_itself():
    rest = np.tile(np.eye(4), (2, 1, 1))
    rest[1, :3, 3] = (0, 1, 0)
    sk = Skeleton(["a", "b"], [-1, 0], rest)
    V = np.eye(3)
    Character(V * MAX_COORDINATE_M, [[0, 1, 2]], sk)              # at the bound: fine
    with pytest.raises(AssetError, match=r"vertex 1 is at \[0\.0, 3e\+38, 0\.0\] m.*"
                                         r"\(and 1 more\)"):
        Character(np.array([[0, 0, 0], [0, 3e38, 0], [-3e38, 0, 0.0]]), [[0, 1, 2]], sk)
    far = rest.copy()
    far[1, :3, 3] = (0, 3e38, 0)
    with pytest.raises(AssetError, match=r"joint 'b' is at .* beyond ±1e\+06 m"):
        Character(V, [[0, 1, 2]], Skeleton(["a", "b"], [-1, 0], far))


@pytest.mark.parametrize("field", ["sketch", "render"])
@pytest.mark.parametrize("size", [[10 ** 30, 300], [400, MAX_SIZE_PX + 1]])
def test_a_size_beyond_the_limit_in_project_json_is_refused(copy, field, size):
    data = json.loads((copy / "project.json").read_text())
    if field == "sketch":
        data["sketches"][0]["size"] = size
    else:
        data["render"] = {"size": size}
    (copy / "project.json").write_text(json.dumps(data))
    code, _, err = run("status", copy)
    line = one_line(err)
    assert code == EXIT_BAD_INPUT and f"more than {MAX_SIZE_PX} on a side" in line
    assert ("sketches[0].size" if field == "sketch" else "render.size") in line


def test_a_size_at_the_limit_loads(copy):
    data = json.loads((copy / "project.json").read_text())
    data["render"] = {"size": [MAX_SIZE_PX, 2]}
    (copy / "project.json").write_text(json.dumps(data))
    assert load_project(copy).render["size"] == [MAX_SIZE_PX, 2]


@pytest.mark.parametrize("marks", [
    {"image_size": [10 ** 30, 300], "joints": {"L_Wrist": [5.0, 5.0]}},
    {"joints": {"L_Wrist": [1e12, 5.0]}},
    {"joints": {"L_Wrist": [5.0, -1e12]}},
])
def test_marks_far_outside_any_sketch_are_refused_by_mark(copy, marks):
    before = (copy / "project.json").read_bytes()
    (copy.parent / "m.json").write_text(json.dumps(marks))
    code, _, err = run("mark", copy, "front", copy.parent / "m.json")
    line = one_line(err)
    assert code == EXIT_BAD_INPUT and "m.json" in line
    assert "more than 100000 on a side" in line or "outside the 400×300 px sketch" in line
    assert (copy / "project.json").read_bytes() == before
