"""Triangle meshes from OBJ and PLY files: ``V (V, 3) float64``, ``F (F, 3) int64``.

Small hand-written readers (no trimesh dependency: vdanim needs only positions and faces):

- **OBJ** (Wavefront): ``v x y z`` and ``f`` records; face corners ``i``, ``i/t``, ``i//n``,
  ``i/t/n``, 1-based, negative = relative to the end. Polygons are fan-triangulated; texture
  coordinates, normals, groups, materials, lines and points are ignored.
- **PLY** (Stanford): ``ascii``, ``binary_little_endian`` and ``binary_big_endian``; element
  ``vertex`` with properties ``x y z`` (any numeric type) and element ``face`` with a list
  property ``vertex_indices`` (or ``vertex_index``); other elements and properties are read
  past and ignored. Polygons are fan-triangulated.

Files carry no frame or unit: the coordinates are taken to be vdanim's (metres, +Y up, facing
+Z). Errors are :class:`~vdanim.errors.AssetError` naming the file and the line or element.
A file is read only if it is a regular file of at most :data:`MAX_MESH_BYTES`
(:mod:`vdanim.io.files`).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from vdanim.atomic import atomic_write_bytes, atomic_write_text
from vdanim.errors import AssetError, InputError, as_points
from vdanim.io.files import read_regular

__all__ = ["read_mesh", "read_obj", "read_ply", "write_obj", "write_ply", "MAX_MESH_BYTES"]

#: largest OBJ or PLY file read (bytes)
MAX_MESH_BYTES = 1 * 2**30


def read_mesh(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """``(V, F)`` from an ``.obj`` or ``.ply`` file (by extension)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".obj":
        return read_obj(p)
    if suffix == ".ply":
        return read_ply(p)
    raise InputError(f"{p}: unknown mesh format {suffix!r}; use .obj or .ply")


def _fan(polys: list[list[int]]) -> np.ndarray:
    tris = [(poly[0], poly[k], poly[k + 1]) for poly in polys for k in range(1, len(poly) - 1)]
    return np.asarray(tris, dtype=np.int64).reshape(-1, 3)


def _finish(p: Path, V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if V.shape[0] == 0:
        raise AssetError(f"{p}: no vertices")
    if F.shape[0] == 0:
        raise AssetError(f"{p}: no faces (vdanim needs a triangle mesh, not a point cloud)")
    bad = np.flatnonzero(~np.all(np.isfinite(V), axis=1))
    if bad.size:
        raise AssetError(f"{p}: vertex {int(bad[0])} has NaN or inf coordinates")
    out = np.flatnonzero(((F < 0) | (F >= V.shape[0])).any(axis=1))
    if out.size:
        raise AssetError(f"{p}: face {int(out[0])} references a vertex outside "
                         f"0..{V.shape[0] - 1}: {F[out[0]].tolist()}")
    return V, F


# ----------------------------------------------------------------------------------------
# OBJ
# ----------------------------------------------------------------------------------------
def read_obj(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """``(V, F)`` from a Wavefront OBJ file; polygons fan-triangulated."""
    p = Path(path)
    text = read_regular(p, what=str(p), max_bytes=MAX_MESH_BYTES, error=AssetError).decode(
        "utf-8", errors="replace")
    verts: list[tuple[float, float, float]] = []
    polys: list[list[int]] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line or line[0] not in "vf":
            continue
        parts = line.split()
        if not parts:
            continue
        tag = parts[0]
        if tag == "v":
            try:
                verts.append((float(parts[1]), float(parts[2]), float(parts[3])))
            except (IndexError, ValueError):
                raise AssetError(f"{p}:{lineno}: bad vertex record {line.strip()!r}") from None
        elif tag == "f":
            if len(parts) < 4:
                raise AssetError(f"{p}:{lineno}: a face needs at least 3 corners")
            poly = []
            n = len(verts)
            for corner in parts[1:]:
                try:
                    k = int(corner.split("/", 1)[0])
                except ValueError:
                    raise AssetError(f"{p}:{lineno}: bad face corner {corner!r}") from None
                if k == 0 or k > n or k < -n:
                    raise AssetError(f"{p}:{lineno}: face corner {k} references a missing "
                                     f"vertex (there are {n} so far)")
                poly.append(k - 1 if k > 0 else n + k)
            polys.append(poly)
    V = np.asarray(verts, dtype=np.float64).reshape(-1, 3)
    return _finish(p, V, _fan(polys))


def _check_mesh(vertices: object, faces: object) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) finite float64 vertices and (F, 3) int64 faces, or InputError. (Face indices
    are not range-checked: the readers check them, and tests write bad files on purpose.)"""
    V = as_points("vertices", vertices, (None, 3))
    F = np.asarray(faces)
    if F.ndim != 2 or F.shape[1] != 3 or (F.size and F.dtype.kind not in "iu"):
        raise InputError(f"faces must be an (F, 3) int array, got {F.dtype} {F.shape}")
    return V, F.astype(np.int64)


def write_obj(path: str | os.PathLike[str], vertices: np.ndarray, faces: np.ndarray) -> Path:
    """Write ``vertices (V, 3)`` and ``faces (F, 3)`` as OBJ (exact float repr), atomically."""
    V, F = _check_mesh(vertices, faces)
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in F.tolist()]
    return atomic_write_text(path, "\n".join(lines) + "\n")


# ----------------------------------------------------------------------------------------
# PLY
# ----------------------------------------------------------------------------------------
_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


def _ply_header(p: Path, data: bytes) -> tuple[str, list[tuple[str, int, list]], int]:
    end = re.search(rb"end_header[ \t]*\r?\n", data)
    if not data.startswith(b"ply") or end is None:
        raise AssetError(f"{p}: not a PLY file (no 'ply' magic or no 'end_header')")
    header = data[: end.start()].decode("ascii", errors="replace").splitlines()
    fmt = None
    elements: list[tuple[str, int, list]] = []
    for line in header[1:]:
        w = line.split()
        if not w or w[0] in ("comment", "obj_info"):
            continue
        if w[0] == "format":
            fmt = w[1] if len(w) > 1 else None
        elif w[0] == "element":
            try:
                elements.append((w[1], int(w[2]), []))
            except (IndexError, ValueError):
                raise AssetError(f"{p}: bad PLY header line {line!r}") from None
        elif w[0] == "property":
            if not elements:
                raise AssetError(f"{p}: PLY property before any element: {line!r}")
            if len(w) >= 5 and w[1] == "list":
                if w[2] not in _PLY_TYPES or w[3] not in _PLY_TYPES:
                    raise AssetError(f"{p}: unknown PLY type in {line!r}")
                elements[-1][2].append((w[4], "list", _PLY_TYPES[w[2]], _PLY_TYPES[w[3]]))
            elif len(w) >= 3 and w[1] in _PLY_TYPES:
                elements[-1][2].append((w[2], "scalar", _PLY_TYPES[w[1]], None))
            else:
                raise AssetError(f"{p}: bad PLY property line {line!r}")
        else:
            raise AssetError(f"{p}: unknown PLY header line {line!r}")
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise AssetError(f"{p}: unsupported PLY format {fmt!r}")
    return fmt, elements, end.end()


def read_ply(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """``(V, F)`` from a PLY file (ascii or binary, either endianness)."""
    p = Path(path)
    data = read_regular(p, what=str(p), max_bytes=MAX_MESH_BYTES, error=AssetError)
    fmt, elements, offset = _ply_header(p, data)
    names = [e[0] for e in elements]
    if "vertex" not in names:
        raise AssetError(f"{p}: PLY file has no 'vertex' element")
    if fmt == "ascii":
        read = _read_ply_ascii(p, data[offset:], elements)
    else:
        read = _read_ply_binary(p, data, offset, elements, "<" if "little" in fmt else ">")
    vtx = read["vertex"]
    missing = [c for c in "xyz" if c not in vtx]
    if missing:
        raise AssetError(f"{p}: PLY vertex element lacks properties {missing}")
    V = np.stack([np.asarray(vtx[c], dtype=np.float64) for c in "xyz"], axis=1)
    face = read.get("face", {})
    lists = face.get("vertex_indices", face.get("vertex_index"))
    if lists is None:
        raise AssetError(f"{p}: PLY file has no face element with a vertex_indices list")
    if isinstance(lists, np.ndarray) and lists.ndim == 2 and lists.shape[1] == 3:
        F = lists.astype(np.int64)
    else:
        F = _fan([[int(i) for i in poly] for poly in lists])
    return _finish(p, V, F)


def _read_ply_ascii(p: Path, body: bytes, elements) -> dict[str, dict]:
    tokens = body.split()
    pos = 0
    out: dict[str, dict] = {}
    for name, count, props in elements:
        cols: dict[str, list] = {prop[0]: [] for prop in props}
        if all(kind == "scalar" for _, kind, _, _ in props):
            n = count * len(props)
            if pos + n > len(tokens):
                raise AssetError(f"{p}: PLY data ends inside element {name!r}")
            block = np.asarray(tokens[pos:pos + n], dtype=np.float64).reshape(count, len(props))
            pos += n
            out[name] = {prop[0]: block[:, k] for k, prop in enumerate(props)}
            continue
        try:
            for _ in range(count):
                for pname, kind, _, _ in props:
                    if kind == "scalar":
                        cols[pname].append(float(tokens[pos]))
                        pos += 1
                    else:
                        m = int(tokens[pos])
                        cols[pname].append([int(t) for t in tokens[pos + 1:pos + 1 + m]])
                        if len(cols[pname][-1]) != m:
                            raise IndexError
                        pos += 1 + m
        except (IndexError, ValueError):
            raise AssetError(f"{p}: bad or truncated PLY data in element {name!r}") from None
        out[name] = cols
    return out


def _read_ply_binary(p: Path, data: bytes, offset: int, elements, order: str) -> dict:
    out: dict[str, dict] = {}
    for name, count, props in elements:
        if all(kind == "scalar" for _, kind, _, _ in props):
            dt = np.dtype([(pn, order + t) for pn, _, t, _ in props])
            end = offset + dt.itemsize * count
            if end > len(data):
                raise AssetError(f"{p}: PLY data ends inside element {name!r}")
            rec = np.frombuffer(data, dtype=dt, count=count, offset=offset)
            out[name] = {pn: rec[pn] for pn, _, _, _ in props}
            offset = end
            continue
        # fast path: every list has the same length as the first row's (e.g. all triangles)
        first_fields, row_size, probe = [], 0, offset
        for pn, kind, t, it in props:
            if kind == "scalar":
                first_fields.append((pn, order + t))
                probe += np.dtype(t).itemsize
            else:
                if probe + np.dtype(t).itemsize > len(data):
                    raise AssetError(f"{p}: PLY data ends inside element {name!r}")
                m = int(np.frombuffer(data, dtype=order + t, count=1, offset=probe)[0])
                first_fields += [(pn + "#n", order + t), (pn, order + it, (m,))]
                probe += np.dtype(t).itemsize + m * np.dtype(it).itemsize
        dt = np.dtype(first_fields)
        row_size = dt.itemsize
        if count == 0:
            out[name] = {}
            continue
        if offset + row_size * count <= len(data):
            rec = np.frombuffer(data, dtype=dt, count=count, offset=offset)
            uniform = all(
                np.all(rec[pn + "#n"] == rec.dtype[pn].shape[0])
                for pn, kind, _, _ in props if kind == "list"
            )
            if uniform:
                out[name] = {pn: rec[pn] for pn, _, _, _ in props}
                offset += row_size * count
                continue
        # general path: row by row
        cols: dict[str, list] = {pn: [] for pn, _, _, _ in props}
        try:
            for _ in range(count):
                for pn, kind, t, it in props:
                    if kind == "scalar":
                        cols[pn].append(np.frombuffer(data, order + t, 1, offset)[0])
                        offset += np.dtype(t).itemsize
                    else:
                        m = int(np.frombuffer(data, order + t, 1, offset)[0])
                        offset += np.dtype(t).itemsize
                        cols[pn].append(np.frombuffer(data, order + it, m, offset))
                        offset += m * np.dtype(it).itemsize
        except ValueError:
            raise AssetError(f"{p}: PLY data ends inside element {name!r}") from None
        out[name] = cols
    return out


def write_ply(
    path: str | os.PathLike[str], vertices: np.ndarray, faces: np.ndarray, *, binary: bool = True
) -> Path:
    """Write ``vertices (V, 3)`` (float64) and ``faces (F, 3)`` as PLY, atomically.

    binary: little-endian binary (default) or ascii.
    """
    V, F = _check_mesh(vertices, faces)
    fmt = "binary_little_endian" if binary else "ascii"
    header = (
        f"ply\nformat {fmt} 1.0\ncomment written by vdanim\n"
        f"element vertex {len(V)}\nproperty double x\nproperty double y\nproperty double z\n"
        f"element face {len(F)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode("ascii")
    if binary:
        rec = np.zeros(len(F), dtype=[("n", "u1"), ("i", "<i4", (3,))])
        rec["n"] = 3
        rec["i"] = F
        body = V.astype("<f8").tobytes() + rec.tobytes()
    else:
        rows = [f"{x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
        rows += [f"3 {a} {b} {c}" for a, b, c in F.tolist()]
        body = ("\n".join(rows) + "\n").encode("ascii")
    return atomic_write_bytes(path, header + body)
