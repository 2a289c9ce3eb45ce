"""Property tests (Hypothesis): the readers of untrusted files, fed mutated glTF JSON, GLB bytes,
images, JSON text and .npz files, either return a result or raise one of vdanim's own errors
(a VdanimError: exit 2 from the CLI) — never a traceback from deep inside — and never open a
file outside the folder they were given.

The folder holds lures: a symlink out of it, a FIFO (opening it would hang a blocking reader)
and, beside it, an "outside" folder with a valid copy of the buffer and a secret file. Runs
are derandomised (the same examples every run); set ``VDANIM_FUZZ_EXAMPLES`` for more, and
``VDANIM_FUZZ_RANDOM=1`` (with ``--hypothesis-seed=N``) for other examples.
"""

from __future__ import annotations

import base64
import io
import json
import os
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image
from test_gltf import build_cylinder

from _audit import assert_opened_only_inside, opened_files
from vdanim.errors import VdanimError
from vdanim.io import load_character, save_character
from vdanim.io.image import MAX_IMAGE_PIXELS, read_image
from vdanim.io.jsonfile import parse_json

FUZZ = settings(
    max_examples=int(os.environ.get("VDANIM_FUZZ_EXAMPLES", "120")),
    deadline=None,
    derandomize="VDANIM_FUZZ_RANDOM" not in os.environ,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)

LURES = ["../outside/secret.bin", "../outside/hero.bin", "/etc/passwd", "/proc/self/environ",
         "/dev/zero", "link.bin", "pipe.bin", "file:///etc/passwd", "%2e%2e/outside/hero.bin",
         "hero.bin", "sub", "data:application/octet-stream;base64,AAAAAAAA",
         "data:text/plain,abc", ""]


@pytest.fixture(scope="module")
def lair(tmp_path_factory):
    """(asset folder, the cylinder doc with an external buffer, its GLB bytes)."""
    root = tmp_path_factory.mktemp("fuzz")
    build_cylinder(root / "base.gltf")
    doc = json.loads((root / "base.gltf").read_text())
    blob = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1])
    asset, out = root / "asset", root / "outside"
    asset.mkdir()
    out.mkdir()
    (asset / "hero.bin").write_bytes(blob)
    (asset / "sub").mkdir()
    (out / "hero.bin").write_bytes(blob)
    (out / "secret.bin").write_bytes(b"s" * 4096)
    (asset / "link.bin").symlink_to(out / "hero.bin")
    os.mkfifo(asset / "pipe.bin")
    doc["buffers"][0]["uri"] = "hero.bin"
    d = json.loads(json.dumps(doc))
    del d["buffers"][0]["uri"]
    js = json.dumps(d).encode()
    js += b" " * (-len(js) % 4)
    chunks = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(blob),
                                                                        0x004E4942) + blob
    glb = b"glTF" + struct.pack("<II", 2, 12 + len(chunks)) + chunks
    return asset, doc, glb


def _load(path: Path) -> None:
    """load_character(path) returns a Character or raises a VdanimError, opening nothing
    outside path's folder."""
    with opened_files() as log, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            load_character(path)
        except VdanimError:
            pass
    assert_opened_only_inside(log, path.parent)


# -- glTF JSON, mutated field by field --------------------------------------------------------
json_leaf = st.one_of(
    st.none(), st.booleans(),
    st.integers(-2**40, 2**40), st.sampled_from([-1, 0, 1, 2, 3, 4, 5, 2**31, 2**63, 10**30]),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(LURES), st.text(max_size=8),
)
json_value = st.recursive(json_leaf, lambda kids: st.one_of(
    st.lists(kids, max_size=4), st.dictionaries(st.sampled_from(
        ["uri", "byteLength", "byteOffset", "count", "buffer", "bufferView", "children",
         "componentType", "type", "matrix", "sparse", "indices", "values", "x"]), kids,
        max_size=4)), max_leaves=12)


def _mutate(doc, data) -> object:
    """Replace one value somewhere in ``doc`` (a deep copy) by a drawn JSON value."""
    doc = json.loads(json.dumps(doc))
    parent, key = None, None
    node = doc
    for _ in range(data.draw(st.integers(0, 6), label="depth")):
        if isinstance(node, dict) and node:
            k = data.draw(st.sampled_from(sorted(node)), label="key")
        elif isinstance(node, list) and node:
            k = data.draw(st.integers(0, len(node) - 1), label="index")
        else:
            break
        parent, key, node = node, k, node[k]
    value = data.draw(json_value, label="value")
    if parent is None:
        return value
    parent[key] = value
    return doc


@FUZZ
@given(data=st.data())
def test_gltf_json_fuzz(lair, data):
    asset, doc, _ = lair
    d = doc
    for _ in range(data.draw(st.integers(1, 3), label="mutations")):
        d = _mutate(d, data)
    path = asset / "fuzz.gltf"
    path.write_text(json.dumps(d))
    _load(path)


# -- bytes, mutated ---------------------------------------------------------------------------
def _mutated_bytes(base: bytes):
    """Strategy: ``base`` with a few byte flips, a cut, or an inserted run."""
    def apply(edits):
        b = bytearray(base)
        for kind, pos, val in edits:
            if not b:
                break
            i = pos % len(b)
            if kind == "flip":
                b[i] = val
            elif kind == "cut":
                del b[i:]
            elif kind == "insert":
                b[i:i] = bytes([val]) * (1 + pos % 7)
            else:   # a 32-bit field set to an extreme
                b[i:i + 4] = struct.pack("<I", [0, 0xFFFFFFFF, 0x7FFFFFFF, 1][val % 4])
        return bytes(b)

    edit = st.tuples(st.sampled_from(["flip", "flip", "cut", "insert", "word"]),
                     st.integers(0, 2**20), st.integers(0, 255))
    return st.lists(edit, min_size=1, max_size=6).map(apply)


@pytest.fixture(scope="module")
def images():
    rng = np.random.default_rng(7)
    out = {}
    pix = rng.integers(0, 256, (12, 17, 3), dtype=np.uint8)
    exif = Image.Exif()
    exif[0x0112] = 6
    for fmt, kw in (("PNG", {"exif": exif}), ("JPEG", {"exif": exif, "quality": 80})):
        buf = io.BytesIO()
        Image.fromarray(pix).save(buf, format=fmt, **kw)
        out[fmt] = buf.getvalue()
    buf = io.BytesIO()
    Image.fromarray(np.tile(np.arange(0, 65536, 4096, dtype=np.uint16), (3, 1))).save(
        buf, format="PNG")
    out["PNG16"] = buf.getvalue()
    return out


@FUZZ
@given(data=st.data())
def test_glb_bytes_fuzz(lair, data):
    asset, _, glb = lair
    path = asset / "fuzz.glb"
    path.write_bytes(data.draw(_mutated_bytes(glb), label="glb"))
    _load(path)


@FUZZ
@given(data=st.data())
def test_image_bytes_fuzz(lair, images, data):
    asset, _, _ = lair
    fmt = data.draw(st.sampled_from(sorted(images)), label="format")
    path = asset / "fuzz.png"
    path.write_bytes(data.draw(_mutated_bytes(images[fmt]), label="bytes"))
    with opened_files() as log, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            img = read_image(path)
        except VdanimError:
            img = None
    assert_opened_only_inside(log, asset)
    if img is not None:
        assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
        assert 0 < img.shape[0] * img.shape[1] <= MAX_IMAGE_PIXELS


@FUZZ
@given(data=st.data())
def test_json_text_fuzz(data):
    base = json.dumps({"sketch": "front", "rigid": {"Head": [1.5, 2]}, "points": [[3, [1, 2]]],
                       "image_size": [640, 480]}).encode()
    raw = data.draw(st.one_of(_mutated_bytes(base), st.binary(max_size=64)), label="bytes")
    try:
        parse_json(raw, where="marks.json")
    except VdanimError as exc:
        assert str(exc).startswith("marks.json: ")


@FUZZ
@given(data=st.data())
def test_character_npz_fuzz(lair, data, tmp_path_factory):
    asset, _, _ = lair
    base = asset / "base.npz"
    if not base.exists():
        save_character(load_character(asset.parent / "base.gltf"), base)
    path = asset / "fuzz.npz"
    path.write_bytes(data.draw(_mutated_bytes(base.read_bytes()), label="npz"))
    _load(path)
