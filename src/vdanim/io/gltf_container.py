"""glTF 2.0 as stored: the JSON document or GLB container, its fields checked, and the files an
asset references — read under the rules of :mod:`vdanim.io.files`.

:mod:`vdanim.io.gltf` builds characters on top of this; nothing here interprets geometry.

What an asset may reference
---------------------------
A buffer or image ``uri`` is one of

- a ``data:`` URI with base64 payload (buffers; images may use any ``data:`` URI);
- a **relative path** (percent-encoded as URIs are: ``tex/skin%20tone.png``) to a **regular
  file inside the asset's folder** or a subfolder of it, at most :data:`MAX_BUFFER_BYTES`.

Refused, with an :class:`~vdanim.errors.InputError` naming the asset, the buffer or image
and the rule — before the file is opened, so nothing of an outside file (its size, its
contents) is ever read or shown: an absolute path (``/etc/passwd``, ``C:\\x``), a URL
(``file:``, ``http:``), a ``..`` part (``../../etc/passwd``), a symbolic link that leads out
of the folder, and anything that is not a regular file (``/dev/zero``, a FIFO, a folder). A
buffer is read only up to its declared ``byteLength`` (at most :data:`MAX_BUFFER_BYTES`);
a file shorter than that is refused. A missing image is allowed when loading (vdanim does not
read textures) but :func:`gltf_dependencies`, which lists the files to copy with the asset,
refuses it.

Checked fields
--------------
Every index (``buffer``, ``bufferView``, ``accessor``, node, mesh, skin, scene) must be an
integer naming an existing item; every ``byteOffset``/``byteLength``/``count`` an integer ≥ 0
(``byteLength``, ``count`` ≥ 1); ``byteStride`` 4–252; a bufferView must lie inside its
buffer; node transforms must be lists of 3/4/3/16 numbers (their finiteness is checked where
the node is named). A violation is an :class:`~vdanim.errors.AssetError` naming the asset and
the field (e.g. ``bufferViews[2].byteOffset is -4``). The GLB container (§4.4 "Binary glTF
Layout") is parsed here: a ``glTF`` magic, version 2, a first chunk of JSON and an optional
BIN chunk, every length inside the file. The JSON goes through
:func:`vdanim.io.jsonfile.parse_json` (UTF-8, nesting, number limits).
"""

from __future__ import annotations

import base64
import binascii
import os
import struct
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vdanim.errors import AssetError, InputError
from vdanim.io.files import (
    check_regular,
    format_bytes,
    read_regular,
    reference_path,
    resolve_inside,
)
from vdanim.io.jsonfile import parse_json

__all__ = ["GltfContainer", "JsonView", "read_container", "gltf_dependencies", "Reference",
           "MAX_GLTF_FILE_BYTES", "MAX_BUFFER_BYTES", "COMPONENTS", "WIDTH"]

#: largest .gltf or .glb file read (a GLB holds its binary buffer)
MAX_GLTF_FILE_BYTES = 1 * 2**30
#: largest buffer (declared ``byteLength``) and largest file an asset may reference
MAX_BUFFER_BYTES = 1 * 2**30
#: accessor component types (§3.6.2.2) → little-endian numpy dtypes
COMPONENTS = {
    5120: np.dtype("<i1"), 5121: np.dtype("<u1"), 5122: np.dtype("<i2"),
    5123: np.dtype("<u2"), 5125: np.dtype("<u4"), 5126: np.dtype("<f4"),
}
#: components per element of each accessor type
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}

_GLB_MAGIC = b"glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942
_MAX_INDEX = 2**31 - 1
_MAX_SIZE = 2**53       # byte offsets and counts: checked against the buffers they read


class JsonView:
    """Read-only attribute access to a checked JSON object: ``view.byteOffset`` is
    ``obj.get("byteOffset")``, a nested object is a view, a list a list of views, a missing
    field None (the spec's camelCase names, as pygltflib spells them). Lists are built once
    and kept, so ``view.nodes[n]`` in a loop stays cheap."""

    __slots__ = ("_obj", "_cache")

    def __init__(self, obj: dict[str, Any]):
        object.__setattr__(self, "_obj", obj)
        object.__setattr__(self, "_cache", {})

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        cache = self._cache
        if name not in cache:
            cache[name] = _as_view(self._obj.get(name))
        return cache[name]

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("a JsonView is read-only")


def _as_view(v: Any) -> Any:
    if isinstance(v, dict):
        return JsonView(v)
    if isinstance(v, list):
        return [_as_view(x) for x in v]
    return v


@dataclass(frozen=True)
class Reference:
    """An external file an asset names: ``kind`` ``"buffer"`` or ``"image"``, its ``index``,
    the ``uri`` as written, the decoded ``relative`` path and the ``resolved`` absolute path
    (inside the asset's folder)."""

    kind: str
    index: int
    uri: str
    relative: Path
    resolved: Path


@dataclass
class GltfContainer:
    """A read glTF file: ``path``; ``doc`` the checked JSON document (a dict); ``binary``
    the GLB BIN chunk (None for .gltf or a GLB without one); ``references`` the external files
    (checked against the rules, not opened)."""

    path: Path
    doc: dict[str, Any]
    binary: memoryview | None
    references: list[Reference] = field(default_factory=list)

    def error(self, message: str) -> AssetError:
        return AssetError(f"{self.path}: {message}")

    def buffer(self, i: int) -> memoryview | bytes:
        """The bytes of buffer ``i`` (exactly its ``byteLength``): the GLB chunk, a decoded
        data URI, or the referenced file (read under the module's rules)."""
        b = self.doc["buffers"][i]
        n = b["byteLength"]
        uri = b.get("uri")
        if uri is None:
            if i != 0 or self.binary is None:
                raise self.error(f"buffer {i} has no uri and there is no GLB binary chunk")
            data: memoryview | bytes = self.binary
        elif uri.startswith("data:"):
            head, _, payload = uri.partition(",")
            if not head.endswith(";base64"):
                raise self.error(f"buffer {i}: only base64 data URIs are supported")
            try:
                data = base64.b64decode(payload, validate=False)
            except (ValueError, binascii.Error) as exc:
                raise self.error(f"buffer {i}: bad base64 data ({exc})") from None
        else:
            ref = next(r for r in self.references if r.kind == "buffer" and r.index == i)
            return read_regular(ref.resolved, what=_ref_what(self.path, ref),
                                max_bytes=MAX_BUFFER_BYTES, length=n)
        if len(data) < n:
            raise self.error(f"buffer {i} has {len(data)} bytes, byteLength says {n}")
        return data[:n]


def _ref_what(path: Path, ref: Reference) -> str:
    return f"{path}: {ref.kind} {ref.index} uri {ref.uri!r}"


# -- field checks ------------------------------------------------------------------------
class _Check:
    """Field checks of one document; ``fail`` names the asset once."""

    def __init__(self, path: Path, doc: dict[str, Any]):
        self.path, self.doc = path, doc

    def fail(self, message: str) -> AssetError:
        return AssetError(f"{self.path}: {message}")

    def items(self, key: str) -> list[dict[str, Any]]:
        v = self.doc.get(key, [])
        if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
            raise self.fail(f"{key} must be a list of objects")
        return v

    def int(self, d: dict[str, Any], key: str, where: str, *, lo: int = 0,
            hi: int = _MAX_SIZE, required: bool = False) -> int | None:
        v = d.get(key)
        if v is None:
            if required:
                raise self.fail(f"{where}.{key} is missing")
            return None
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(f"{where}.{key} must be an integer, got {_short(v)}")
        if v < lo:
            raise self.fail(f"{where}.{key} is {_short(v)}; it must be ≥ {lo}")
        if v > hi:
            raise self.fail(f"{where}.{key} is {_short(v)}, more than {format_bytes(hi)}"
                            if "byte" in key else
                            f"{where}.{key} is {_short(v)}; it must be at most {hi}")
        return v

    def index(self, d: dict[str, Any], key: str, where: str, target: str, *,
              required: bool = False) -> int | None:
        n = len(self.doc.get(target) or [])
        v = self.int(d, key, where, hi=_MAX_INDEX, required=required)
        if v is not None and v >= n:
            raise self.fail(f"{where}.{key} is {v}, but there are {n} {target}")
        return v

    def index_list(self, d: dict[str, Any], key: str, where: str, target: str) -> None:
        v = d.get(key, [])
        n = len(self.doc.get(target) or [])
        if not isinstance(v, list):
            raise self.fail(f"{where}.{key} must be a list of {target} indices")
        for k, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, int) or not 0 <= x < n:
                raise self.fail(f"{where}.{key}[{k}] is {_short(x)}, not one of the {n} "
                                f"{target}")

    def numbers(self, d: dict[str, Any], key: str, where: str, n: int) -> None:
        v = d.get(key)
        if v is None:
            return
        ok = isinstance(v, list) and len(v) == n and all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in v)
        if not ok:   # finiteness: node_local_matrix, which names the node
            raise self.fail(f"{where}.{key} must be {n} numbers, got {_short(v)}")


def _short(v: Any) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "…"


def _check_document(path: Path, doc: Any) -> None:
    """Raise :class:`AssetError` for the first field the module docstring's rules refuse."""
    if not isinstance(doc, dict):
        raise AssetError(f"{path}: the glTF JSON must be an object, got {type(doc).__name__}")
    c = _Check(path, doc)
    for key in ("buffers", "bufferViews", "accessors", "nodes", "meshes", "skins", "scenes",
                "images"):
        c.items(key)    # every list is a list of objects before indices into it are checked
    if not isinstance(doc.get("asset", {}), dict):
        raise c.fail("asset must be an object")
    for key in ("extensionsRequired", "extensionsUsed"):
        v = doc.get(key, [])
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise c.fail(f"{key} must be a list of strings")
    buffers = c.items("buffers")
    for i, b in enumerate(buffers):
        c.int(b, "byteLength", f"buffers[{i}]", lo=1, hi=MAX_BUFFER_BYTES, required=True)
        if not isinstance(b.get("uri", ""), str):
            raise c.fail(f"buffers[{i}].uri must be a string")
    for i, v in enumerate(c.items("bufferViews")):
        w = f"bufferViews[{i}]"
        buf = c.index(v, "buffer", w, "buffers", required=True)
        off = c.int(v, "byteOffset", w) or 0
        n = c.int(v, "byteLength", w, lo=1, required=True)
        c.int(v, "byteStride", w, lo=4, hi=252)
        if off + n > buffers[buf]["byteLength"]:
            raise c.fail(f"{w} (bytes {off}..{off + n}) reaches past the end of buffer {buf} "
                         f"({buffers[buf]['byteLength']} bytes)")
    for i, a in enumerate(c.items("accessors")):
        w = f"accessors[{i}]"
        c.index(a, "bufferView", w, "bufferViews")
        c.int(a, "byteOffset", w)
        ct = c.int(a, "componentType", w, required=True)
        if ct not in COMPONENTS:
            raise c.fail(f"{w}.componentType {ct} is not a glTF component type")
        count = c.int(a, "count", w, lo=1, required=True)
        if not isinstance(a.get("type"), str) or a["type"] not in WIDTH:
            raise c.fail(f"{w}.type must be one of {', '.join(WIDTH)}, got {_short(a.get('type'))}")
        if count * WIDTH[a["type"]] * COMPONENTS[ct].itemsize > MAX_BUFFER_BYTES:
            raise c.fail(f"{w} holds more than {format_bytes(MAX_BUFFER_BYTES)}")
        if not isinstance(a.get("normalized", False), bool):
            raise c.fail(f"{w}.normalized must be true or false")
        sp = a.get("sparse")
        if sp is not None:
            if not isinstance(sp, dict) or not isinstance(sp.get("indices"), dict) or \
                    not isinstance(sp.get("values"), dict):
                raise c.fail(f"{w}.sparse must be an object with indices and values")
            c.int(sp, "count", f"{w}.sparse", lo=1, hi=count, required=True)
            for part in ("indices", "values"):
                c.index(sp[part], "bufferView", f"{w}.sparse.{part}", "bufferViews",
                        required=True)
                c.int(sp[part], "byteOffset", f"{w}.sparse.{part}")
            if sp["indices"].get("componentType") not in (5121, 5123, 5125):
                raise c.fail(f"{w}.sparse.indices.componentType must be 5121, 5123 or 5125")
    for i, nd in enumerate(c.items("nodes")):
        w = f"nodes[{i}]"
        c.index_list(nd, "children", w, "nodes")
        c.index(nd, "mesh", w, "meshes")
        c.index(nd, "skin", w, "skins")
        for key, n in (("matrix", 16), ("translation", 3), ("rotation", 4), ("scale", 3)):
            c.numbers(nd, key, w, n)
    for i, m in enumerate(c.items("meshes")):
        prims = m.get("primitives")
        if not isinstance(prims, list) or not prims or \
                not all(isinstance(p, dict) for p in prims):
            raise c.fail(f"meshes[{i}].primitives must be a non-empty list of objects")
        for k, p in enumerate(prims):
            w = f"meshes[{i}].primitives[{k}]"
            attrs = p.get("attributes")
            if not isinstance(attrs, dict):
                raise c.fail(f"{w}.attributes must be an object")
            for name in attrs:
                c.index(attrs, name, f"{w}.attributes", "accessors", required=True)
            c.index(p, "indices", w, "accessors")
            c.int(p, "mode", w, hi=6)
    for i, s in enumerate(c.items("skins")):
        w = f"skins[{i}]"
        c.index_list(s, "joints", w, "nodes")
        c.index(s, "inverseBindMatrices", w, "accessors")
        c.index(s, "skeleton", w, "nodes")
    for i, s in enumerate(c.items("scenes")):
        c.index_list(s, "nodes", f"scenes[{i}]", "nodes")
    c.index(doc, "scene", "the document", "scenes")
    for i, im in enumerate(c.items("images")):
        if not isinstance(im.get("uri", ""), str):
            raise c.fail(f"images[{i}].uri must be a string")
        c.index(im, "bufferView", f"images[{i}]", "bufferViews")


# -- the container --------------------------------------------------------------------------
def _glb(path: Path, data: bytes) -> tuple[bytes, memoryview | None]:
    """The JSON chunk and the BIN chunk (or None) of a GLB file (§4.4)."""
    if len(data) < 12:
        raise AssetError(f"{path}: a truncated GLB file ({len(data)} bytes)")
    _, version, length = struct.unpack("<4sII", data[:12])
    if version != 2:
        raise AssetError(f"{path}: GLB version {version}; vdanim reads glTF 2.0")
    if length > len(data):
        raise AssetError(f"{path}: a truncated GLB file (its header says {length} bytes, the "
                         f"file has {len(data)})")
    view = memoryview(data)
    chunks: list[tuple[int, memoryview]] = []
    off = 12
    while off + 8 <= length:
        n, kind = struct.unpack("<II", data[off:off + 8])
        off += 8
        if off + n > length:
            raise AssetError(f"{path}: a truncated GLB file (chunk {len(chunks)} of {n} bytes "
                             "reaches past the end)")
        chunks.append((kind, view[off:off + n]))
        off += n
    if not chunks or chunks[0][0] != _CHUNK_JSON:
        raise AssetError(f"{path}: a damaged GLB file (its first chunk is not JSON)")
    bins = [c for k, c in chunks[1:] if k == _CHUNK_BIN]
    if len(bins) > 1:
        raise AssetError(f"{path}: a GLB file with {len(bins)} BIN chunks; glTF allows one")
    return bytes(chunks[0][1]), (bins[0] if bins else None)


def _references(path: Path, doc: dict[str, Any]) -> list[Reference]:
    """Every external file ``doc`` names, resolved inside ``path``'s folder (module rules;
    :class:`InputError` for a violation). Nothing is opened."""
    refs = []
    for kind, key in (("buffer", "buffers"), ("image", "images")):
        for i, item in enumerate(doc.get(key) or []):
            uri = item.get("uri")
            if uri is None or uri.startswith("data:"):
                continue
            what = f"{path}: {kind} {i} uri {uri!r}"
            rel = urllib.parse.unquote(uri)
            resolved = resolve_inside(path.parent, rel, what=what)
            refs.append(Reference(kind, i, uri, Path(reference_path(rel)), resolved))
    return refs


def read_container(path: str | os.PathLike[str]) -> GltfContainer:
    """Read a ``.gltf`` or ``.glb`` file (told apart by the GLB magic), parse and check its
    JSON (module docstring) and check its references; buffers are read later, by
    :meth:`GltfContainer.buffer`. :class:`AssetError` for a malformed file,
    :class:`InputError` for a reference the rules refuse or a file that is not a regular one
    of at most :data:`MAX_GLTF_FILE_BYTES`."""
    p = Path(path)
    data = read_regular(p, what=str(p), max_bytes=MAX_GLTF_FILE_BYTES)
    binary = None
    if data[:4] == _GLB_MAGIC:
        raw, binary = _glb(p, data)
    elif p.suffix.lower() == ".glb":
        raise AssetError(f"{p}: not a GLB file (it does not start with 'glTF')")
    else:
        raw = data
    # NaN is let through to the checks that name the node or accessor holding it
    doc = parse_json(raw, where=str(p), error=AssetError, allow_nan=True)
    _check_document(p, doc)
    return GltfContainer(p, doc, binary, _references(p, doc))


def gltf_dependencies(path: str | os.PathLike[str]) -> list[Path]:
    """The files a ``.gltf``/``.glb`` asset references (buffers and images), as paths
    relative to the asset's folder, in the order the document names them, without repeats:
    copy ``folder / rel`` to ``destination / rel`` to move the asset with them.

    Each one is checked: inside the folder (module rules), an existing regular file of at
    most :data:`MAX_BUFFER_BYTES`, and for a buffer at least its ``byteLength``. Raises
    :class:`InputError` naming the asset, the buffer or image and the rule, else
    :class:`AssetError` for a malformed asset. ``data:`` URIs and the GLB chunk are no files.
    """
    c = read_container(path)
    out: list[Path] = []
    for ref in c.references:
        what = _ref_what(c.path, ref)
        size = check_regular(ref.resolved, what=what, max_bytes=MAX_BUFFER_BYTES)
        need = c.doc["buffers"][ref.index]["byteLength"] if ref.kind == "buffer" else 0
        if size < need:
            raise InputError(f"{what}: has {size} bytes, byteLength says {need}")
        if ref.relative not in out:
            out.append(ref.relative)
    return out
