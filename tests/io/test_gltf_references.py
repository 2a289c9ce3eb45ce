"""glTF assets that reach for files they should not, or lie about their buffers: every one a
clear vdanim error naming the URI or field and the rule, and nothing outside the asset's
folder opened (recorded with tests/_audit.py)."""

from __future__ import annotations

import base64
import json
import os
import struct
from pathlib import Path

import numpy as np
import pytest
from test_gltf import build_cylinder

from _audit import assert_opened_only_inside, opened_files
from vdanim.errors import AssetError, InputError, VdanimError
from vdanim.io import load_character
from vdanim.io.gltf import GltfFile, gltf_dependencies
from vdanim.io.gltf_container import MAX_BUFFER_BYTES

SECRET_SIZE = 31337


@pytest.fixture(scope="module")
def cylinder_doc(tmp_path_factory) -> tuple[dict, bytes]:
    """The test_gltf cylinder's JSON with its buffer taken out of the data URI."""
    d = tmp_path_factory.mktemp("doc")
    build_cylinder(d / "c.gltf")
    doc = json.loads((d / "c.gltf").read_text())
    blob = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1])
    return doc, blob


@pytest.fixture
def scene(tmp_path, cylinder_doc):
    """tmp/asset/ holding hero.bin (the cylinder's buffer), tmp/outside/ holding a copy of it
    and a secret file; ``write(doc)`` saves tmp/asset/hero.gltf."""
    doc, blob = cylinder_doc
    asset, out = tmp_path / "asset", tmp_path / "outside"
    asset.mkdir()
    out.mkdir()
    (asset / "hero.bin").write_bytes(blob)
    (out / "hero.bin").write_bytes(blob)
    (out / "secret.bin").write_bytes(b"s" * SECRET_SIZE)

    def write(edit=None) -> Path:
        d = json.loads(json.dumps(doc))
        d["buffers"][0]["uri"] = "hero.bin"
        if edit is not None:
            edit(d)
        (asset / "hero.gltf").write_text(json.dumps(d))
        return asset / "hero.gltf"

    return asset, out, write


def _load_audited(path: Path, exc: type[Exception], match: str) -> VdanimError:
    """load_character and gltf_dependencies both raise ``exc`` matching ``match``, name the
    asset once, and open nothing outside its folder."""
    for fn in (load_character, gltf_dependencies):
        with opened_files() as log, pytest.raises(exc, match=match) as info:
            fn(path)
        assert_opened_only_inside(log, path.parent)
        msg = str(info.value)
        assert msg.count(str(path)) == 1, msg          # the path once, at the start
        assert msg.startswith(f"{path}: ")
        assert str(SECRET_SIZE) not in msg and "ssss" not in msg
    return info.value


def test_an_external_buffer_loads_like_the_data_uri(scene, cylinder_doc, tmp_path):
    asset, _, write = scene
    path = write()
    with opened_files() as log:
        ch = load_character(path)
    assert_opened_only_inside(log, asset)
    assert set(log) == {path.resolve(), (asset / "hero.bin").resolve()}
    doc, _ = cylinder_doc
    (tmp_path / "inline.gltf").write_text(json.dumps(doc))
    np.testing.assert_array_equal(ch.vertices, load_character(tmp_path / "inline.gltf").vertices)
    assert gltf_dependencies(path) == [Path("hero.bin")]


@pytest.mark.parametrize("uri, rule", [
    ("../../../../etc/passwd", "has a '..' part"),
    ("../outside/secret.bin", "has a '..' part"),
    ("%2e%2e/outside/secret.bin", "has a '..' part"),       # percent-encoded '..'
    ("/etc/passwd", "is an absolute path"),
    ("/proc/self/environ", "is an absolute path"),
    ("/dev/zero", "is an absolute path"),
    ("file:///etc/passwd", "is a URL"),
    ("https://example.com/hero.bin", "is a URL"),
])
def test_a_buffer_uri_outside_the_folder_is_refused_unopened(scene, uri, rule):
    _, _, write = scene
    path = write(lambda d: d["buffers"][0].update(uri=uri))
    err = _load_audited(path, InputError, "buffer 0 uri")
    assert rule in str(err) and repr(uri) in str(err)


def test_an_absolute_uri_to_a_valid_buffer_is_refused(scene):
    _, out, write = scene
    path = write(lambda d: d["buffers"][0].update(uri=str(out / "hero.bin")))
    _load_audited(path, InputError, r"buffer 0 uri '/.*hero\.bin': is an absolute path")
    path = write(lambda d: d["buffers"][0].update(uri=(out / "hero.bin").as_uri()))
    _load_audited(path, InputError, r"is a URL")


def test_a_symlink_out_of_the_folder_is_refused_and_one_inside_followed(scene):
    asset, out, write = scene
    (asset / "link.bin").symlink_to(out / "hero.bin")
    (asset / "etc").symlink_to("/etc", target_is_directory=True)
    path = write(lambda d: d["buffers"][0].update(uri="link.bin"))
    _load_audited(path, InputError, "buffer 0 uri 'link.bin': is a symbolic link that leads "
                                    "outside the folder")
    path = write(lambda d: d["buffers"][0].update(uri="etc/passwd"))
    _load_audited(path, InputError, "symbolic link that leads outside")
    (asset / "data").mkdir()
    (asset / "hero.bin").rename(asset / "data" / "real.bin")
    (asset / "hero.bin").symlink_to("data/real.bin")
    path = write()
    with opened_files() as log:
        load_character(path)
    assert_opened_only_inside(log, asset)
    assert gltf_dependencies(path) == [Path("hero.bin")]


def test_only_regular_files_are_read(scene):
    asset, _, write = scene
    os.mkfifo(asset / "pipe.bin")
    (asset / "dir.bin").mkdir()
    path = write(lambda d: d["buffers"][0].update(uri="pipe.bin"))
    with opened_files() as log:
        _load_audited(path, InputError, "pipe.bin': is a device, FIFO or socket, not a regular")
    assert (asset / "pipe.bin").resolve() not in log     # refused by stat, never opened
    path = write(lambda d: d["buffers"][0].update(uri="dir.bin"))
    _load_audited(path, InputError, "dir.bin': is a folder, not a regular file")
    path = write(lambda d: d["buffers"][0].update(uri="gone.bin"))
    _load_audited(path, InputError, "buffer 0 uri 'gone.bin': no such file")


def test_a_buffer_is_read_only_up_to_its_byte_length(scene, cylinder_doc):
    asset, _, write = scene
    _, blob = cylinder_doc
    (asset / "hero.bin").write_bytes(blob + b"\xff" * 100_000)   # a longer file
    doc = GltfFile(write())
    assert len(doc.buffers[0]) == len(blob) and bytes(doc.buffers[0]) == blob
    (asset / "hero.bin").write_bytes(blob[:-10])
    _load_audited(write(), InputError, rf"hero.bin': has {len(blob) - 10} bytes")
    path = write(lambda d: d["buffers"][0].update(byteLength=MAX_BUFFER_BYTES + 1))
    _load_audited(path, AssetError, r"buffers\[0\].byteLength is 1073741825, more than 1 GiB")


def _bv(i, **kw):
    return lambda d: d["bufferViews"][i].update(**kw)


def _acc(i, **kw):
    return lambda d: d["accessors"][i].update(**kw)


@pytest.mark.parametrize("edit, match", [
    (_bv(0, byteOffset=-4), r"bufferViews\[0\].byteOffset is -4; it must be ≥ 0$"),
    (_bv(0, byteOffset=1.5), r"bufferViews\[0\].byteOffset must be an integer, got 1.5"),
    (_bv(0, byteLength="96"), r"bufferViews\[0\].byteLength must be an integer, got '96'"),
    (_bv(0, byteLength=0), r"bufferViews\[0\].byteLength is 0; it must be ≥ 1"),
    (_bv(0, byteLength=10**9), r"bufferViews\[0\] \(bytes 0\.\.1000000000\) reaches past "
                               r"the end of buffer 0"),
    (_bv(0, byteStride=2), r"bufferViews\[0\].byteStride is 2; it must be ≥ 4"),
    (_bv(0, byteStride=4), r"byteStride 4, less than one VEC3 element \(12 bytes\)"),
    (_bv(0, buffer=7), r"bufferViews\[0\].buffer is 7, but there are 1 buffers"),
    (_bv(0, buffer=True), r"bufferViews\[0\].buffer must be an integer, got True"),
    (_acc(0, byteOffset=-12), r"accessors\[0\].byteOffset is -12"),
    (_acc(0, byteOffset=10**6), r"accessor 0 .*reads past the end of bufferView 0"),
    (_acc(0, count=-1), r"accessors\[0\].count is -1; it must be ≥ 1"),
    (_acc(0, count=2.5), r"accessors\[0\].count must be an integer, got 2.5"),
    (_acc(0, count=10**6), r"accessor 0 .*reads past the end of bufferView"),
    (_acc(0, bufferView=None, count=10**12), r"accessors\[0\] holds more than 1 GiB"),
    (_acc(0, count=int("9" * 30)), r"accessors\[0\].count is 9999.*; it must be at most "
                                   r"9007199254740992"),
    (_acc(0, componentType=5130), r"componentType 5130 is not a glTF component type"),
    (_acc(0, type=["VEC3"]), r"accessors\[0\].type must be one of SCALAR"),
    (_acc(0, bufferView=99), r"accessors\[0\].bufferView is 99, but there are \d+ bufferViews"),
    (lambda d: d["nodes"][1].update(children=[2, "3"]), r"nodes\[1\].children\[1\] is '3'"),
    (lambda d: d["nodes"][1].update(children=[-1]), r"nodes\[1\].children\[0\] is -1"),
    (lambda d: d["nodes"][3].update(translation=[0, "1", 0]), r"nodes\[3\].translation must "
                                                              r"be 3 numbers"),
    (lambda d: d["skins"][0].update(joints=[4, 1, 300]), r"skins\[0\].joints\[2\] is 300"),
    (lambda d: d["meshes"][0]["primitives"][0].update(mode=9),
     r"primitives\[0\].mode is 9; it must be at most 6"),
    (lambda d: d["meshes"][0]["primitives"][0]["attributes"].update(POSITION=-1),
     r"attributes.POSITION is -1"),
    (lambda d: (d["nodes"][0].update(scale=[1e200] * 3), d["nodes"][2].update(
        scale=[1e200] * 3)), r"the world transform of node 2 \('offset'\) overflows"),
    (lambda d: d["nodes"][0].update(scale=[1e-300] * 3), r"joint node 1 \('root_bone'\) has "
                                                          r"a degenerate world transform"),
    (lambda d: d.update(buffers={"uri": "hero.bin"}), r"buffers must be a list of objects"),
    (lambda d: d.update(meshes=1), r"meshes must be a list of objects"),     # found by fuzzing
    (lambda d: d.update(extensionsRequired="KHR_draco"), r"extensionsRequired must be a list"),
])
def test_bad_numbers_are_asset_errors_naming_the_field(scene, edit, match):
    _, _, write = scene
    path = write(edit)
    with opened_files() as log, pytest.raises(AssetError, match=match) as info:
        load_character(path)
    assert_opened_only_inside(log, path.parent)
    assert str(info.value).count(str(path)) == 1


def test_image_uris_follow_the_same_rules(scene):
    asset, _, write = scene
    (asset / "tex").mkdir()
    (asset / "tex" / "skin tone.png").write_bytes(b"\x89PNG fake")

    def images(*uris):
        return lambda d: d.update(images=[{"uri": u} for u in uris])

    path = write(images("tex/skin%20tone.png", "data:image/png;base64,AA==",
                        "./tex//skin%20tone.png", "tex\\skin tone.png"))
    assert gltf_dependencies(path) == [Path("hero.bin"), Path("tex/skin tone.png")]
    load_character(path)
    for uri, rule in (("../outside/secret.bin", "'..' part"), ("/etc/passwd", "absolute path"),
                      ("https://example.com/x.png", "URL")):
        path = write(images(uri))
        err = _load_audited(path, InputError, "image 0 uri")
        assert rule in str(err)
    # a missing texture does not stop loading (vdanim reads no textures), but it cannot be
    # copied with the asset
    path = write(images("tex/missing.png"))
    load_character(path)
    with pytest.raises(InputError, match="image 0 uri 'tex/missing.png': no such file"):
        gltf_dependencies(path)


# -- GLB containers ------------------------------------------------------------------------
def _glb(json_bytes: bytes, bin_bytes: bytes | None, *, version=2, length=None) -> bytes:
    json_bytes += b" " * (-len(json_bytes) % 4)
    chunks = struct.pack("<II", len(json_bytes), 0x4E4F534A) + json_bytes
    if bin_bytes is not None:
        bin_bytes += b"\0" * (-len(bin_bytes) % 4)
        chunks += struct.pack("<II", len(bin_bytes), 0x004E4942) + bin_bytes
    total = 12 + len(chunks) if length is None else length
    return b"glTF" + struct.pack("<II", version, total) + chunks


def test_glb_containers(tmp_path, cylinder_doc):
    doc, blob = cylinder_doc
    d = json.loads(json.dumps(doc))
    del d["buffers"][0]["uri"]
    js = json.dumps(d).encode()
    (tmp_path / "x.glb").write_bytes(_glb(js, blob))
    ch = load_character(tmp_path / "x.glb")
    (tmp_path / "x.gltf").write_text(json.dumps(doc))
    np.testing.assert_array_equal(ch.vertices, load_character(tmp_path / "x.gltf").vertices)
    cases = [
        (_glb(js, blob)[:-40], r"a truncated GLB file \(its header says \d+ bytes, the file "
                               r"has \d+\)"),
        (_glb(js, blob, length=10**6), r"a truncated GLB file \(its header says 1000000 bytes"),
        (_glb(js, blob, version=1), "GLB version 1; vdanim reads glTF 2.0"),
        (_glb(js, None), "buffer 0 has no uri and there is no GLB binary chunk"),
        (_glb(js, blob[:100]), r"buffer 0 has 100 bytes, byteLength says"),
        (b"glTF\x02\0\0", r"a truncated GLB file \(7 bytes\)"),
        (b"PK\x03\x04 not a glb", "not a GLB file"),
        (_glb(b"[" * 5000 + b"]" * 5000, None), "JSON nested 5000 levels"),
        (_glb(b'{"asset": "\xff"}', None), "not UTF-8 text"),
    ]
    for data, match in cases:
        (tmp_path / "bad.glb").write_bytes(data)
        with pytest.raises(AssetError, match=match) as info:
            load_character(tmp_path / "bad.glb")
        assert str(info.value).count(str(tmp_path / "bad.glb")) == 1


def test_a_long_node_chain_is_checked_in_linear_time(tmp_path):
    # 3,000 nodes in one chain: the cycle check used to walk every chain from every node
    # (4.5 million steps here), and pygltflib's decoding took 6 ms a node
    n = 3_000
    nodes = [{"children": [i + 1]} for i in range(n - 1)] + [{}]
    (tmp_path / "chain.gltf").write_text(json.dumps({"asset": {"version": "2.0"},
                                                     "nodes": nodes}))
    doc = GltfFile(tmp_path / "chain.gltf")
    assert doc.parents[-1] == n - 2 and doc.parents[0] == -1
    nodes[-1] = {"children": [0]}
    (tmp_path / "chain.gltf").write_text(json.dumps({"asset": {"version": "2.0"},
                                                     "nodes": nodes}))
    with pytest.raises(AssetError, match="the node hierarchy has a cycle through node"):
        GltfFile(tmp_path / "chain.gltf")
