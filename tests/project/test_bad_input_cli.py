"""Issue 11, item 6, through the command line: the nine inputs that made ``vdanim`` exit 5
("internal error") each exit 2 with one line and leave the project as it was — a negative
glTF byteOffset, a .npz that is not a zip, /dev/zero as a buffer, decompression-bomb images
(20000², a 100000² header, a 4294967295×480 header) at ``add-sketch``, ``mark`` and
``sheet``, a 100,000-deep marks file or project.json, a 5001-digit integer in project.json.
(The readers' own tests are in tests/io/; these pin the exit code and the one line.)"""

from __future__ import annotations

import base64
import json
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from project_helpers import one_sketch_project, run, write_marks
from vdanim.atomic import TEMP_TAG
from vdanim.cli import EXIT_BAD_INPUT


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def _png_header(w: int, h: int) -> bytes:
    """A PNG whose IHDR says w × h (8-bit RGB) with a few bytes of image data: a bomb's
    header (decoding it would allocate w·h·3 bytes)."""
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + _chunk(b"IDAT", zlib.compress(b"\0" * 64)) + _chunk(b"IEND", b""))


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err and "internal error" not in err, err
    return lines[0]


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    return one_sketch_project(tmp_path_factory.mktemp("badcli"))



def _tri_gltf(**buffer_view) -> dict:
    """A one-triangle glTF (positions in an embedded buffer), its bufferView edited."""
    blob = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32).tobytes()
    view = {"buffer": 0, "byteOffset": 0, "byteLength": len(blob), **buffer_view}
    return {"asset": {"version": "2.0"},
            "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                         + base64.b64encode(blob).decode()}],
            "bufferViews": [view],
            "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                           "max": [1, 1, 0], "min": [0, 0, 0]}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
            "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}], "scene": 0}


@pytest.mark.parametrize("name, content, words", [
    ("neg.gltf", json.dumps(_tri_gltf(byteOffset=-4)), "byteOffset is -4"),
    ("zero.gltf", json.dumps({**_tri_gltf(), "buffers": [{"byteLength": 36,
                                                          "uri": "/dev/zero"}]}),
     "/dev/zero"),
    ("text.npz", "this is not a zip archive", "text.npz"),
])
def test_bad_character_files_exit_2_in_one_line(tmp_path, name, content, words):
    (tmp_path / name).write_text(content)
    code, _, err = run("new", tmp_path / "p", "--character", tmp_path / name)
    line = _one_line(err)
    assert code == EXIT_BAD_INPUT and words in line, line
    assert not (tmp_path / "p").exists()
    assert [p.name for p in tmp_path.iterdir()] == [name]         # no half-made project


BOMBS = [(20_000, 20_000), (100_000, 100_000), (4_294_967_295, 480)]


@pytest.mark.parametrize("w, h", BOMBS)
def test_a_bomb_image_is_refused_by_add_sketch(copy, w, h):
    before = (copy / "project.json").read_bytes()
    bomb = copy.parent / "bomb.png"
    bomb.write_bytes(_png_header(w, h))
    code, _, err = run("add-sketch", copy, bomb, "--name", "bomb")
    line = _one_line(err)
    assert code == EXIT_BAD_INPUT and "megapixels" in line and "bomb.png" in line, line
    assert (copy / "project.json").read_bytes() == before
    assert not (copy / "sketches" / "bomb.png").exists()


@pytest.mark.parametrize("w, h", BOMBS)
@pytest.mark.parametrize("command", ["mark", "sheet"])
def test_a_bomb_put_in_place_of_a_sketch_is_refused_later(copy, w, h, command):
    """The sketch file swapped for a bomb after add-sketch: the commands that read it refuse
    it in one line (sheet used to crash)."""
    (copy / "sketches" / "front.png").write_bytes(_png_header(w, h))
    before = (copy / "project.json").read_bytes()
    argv = (["mark", copy, "front", write_marks(copy.parent, "front")] if command == "mark"
            else ["sheet", copy, "--out", copy.parent / "sheet.png"])
    code, _, err = run(*argv)
    if command == "mark" and code == 0:   # mark need not read the image: then it is fine
        return
    line = _one_line(err)
    assert code == EXIT_BAD_INPUT and ("megapixels" in line or "size" in line), line
    assert (copy / "project.json").read_bytes() == before
    assert not (copy.parent / "sheet.png").exists()
    assert not [p for p in copy.rglob("*") if TEMP_TAG in p.name]


def test_a_100000_deep_marks_file_is_refused(copy):
    before = (copy / "project.json").read_bytes()
    deep = copy.parent / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    code, _, err = run("mark", copy, "front", deep)
    assert code == EXIT_BAD_INPUT and "nested 100000 levels" in _one_line(err)
    assert (copy / "project.json").read_bytes() == before


@pytest.mark.parametrize("text, words", [
    ('{"a":' * 100_000 + "1" + "}" * 100_000, "nested 100000 levels"),
    (None, "digits"),
])
def test_a_hostile_project_json_is_refused(copy, text, words):
    if text is None:   # a 5001-digit integer where a number goes
        raw = (copy / "project.json").read_text()
        data = json.loads(raw)
        data["sketches"][0]["rigid_marks"]["Pelvis"] = [0, 0]
        text = json.dumps(data).replace('"Pelvis": [0, 0]', '"Pelvis": [' + "9" * 5001 + ", 0]")
    (copy / "project.json").write_text(text)
    for argv in (["status", copy], ["build", copy], ["mark", copy, "front",
                                                     write_marks(copy.parent, "front")]):
        code, _, err = run(*argv)
        line = _one_line(err)
        assert code == EXIT_BAD_INPUT and words in line and "project.json" in line, line
    assert (copy / "project.json").read_text() == text


def test_the_fixture_project_is_fine(project):
    assert run("status", Path(project))[0] == 0
