"""Tetrahedral meshes from files: TetGen's ``.node``/``.ele`` pair (read and write), and any
volume format meshio reads when meshio is installed (optional).

Returns ``nodes (L, 3)`` float64, ``tets (T, 4)`` int64 (0-based) and ``attributes (T,)``
float64 or None (TetGen's per-tetrahedron region attribute, e.g. a bone number);
:func:`lattice_from_file` makes a :class:`~vdanim.lattice.Lattice` of them.

TetGen's file formats (TetGen manual, §5.2.1 ``.node``, §5.2.4 ``.ele``): ``#`` starts a
comment; the ``.node`` header is ``<#points> <dimension = 3> <#attributes> <boundary marker
0|1>`` followed by ``<index> <x> <y> <z> [attributes] [marker]`` rows; the ``.ele`` header is
``<#tets> <nodes per tet = 4|10> <region attribute 0|1>`` followed by ``<index> <n1> … <n4>
[…] [attribute]`` rows. Indices start at 0 or 1: the first point's index says which. Only
the 4 corner nodes of 10-node tetrahedra are kept.
"""

from __future__ import annotations

import contextlib
import io
import os
from pathlib import Path
from typing import Any

import numpy as np

from vdanim.atomic import atomic_write_text
from vdanim.errors import AssetError, DegenerateInputError, InputError
from vdanim.lattice.build import lattice_from_tetrahedra
from vdanim.lattice.model import Lattice
from vdanim.skeleton import Skeleton

__all__ = ["read_tetgen", "write_tetgen", "read_tetrahedra", "lattice_from_file"]


def _stem(path: str | os.PathLike[str]) -> Path:
    p = Path(path)
    return p.with_suffix("") if p.suffix.lower() in (".node", ".ele") else p


def _table(path: Path) -> tuple[list[str], np.ndarray]:
    """Header tokens and body rows (as one float array) of a TetGen file."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InputError(f"no such file: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise AssetError(f"cannot read {path}: {exc}") from None
    lines = [ln.split("#", 1)[0].strip() for ln in text.splitlines()]
    lines = [ln for ln in lines if ln]
    if not lines:
        raise AssetError(f"{path} is empty")
    header = lines[0].split()
    try:
        body = np.array(" ".join(lines[1:]).split(), dtype=np.float64)
    except ValueError:
        raise AssetError(f"{path} has a non-numeric entry") from None
    return header, body


def _header_ints(path: Path, header: list[str], n: int, what: str) -> list[int]:
    try:
        vals = [int(h) for h in header[:n]]
    except ValueError:
        raise AssetError(f"{path}: the header must be {what}, got {' '.join(header)}") from None
    if len(vals) < n:
        vals += [0] * (n - len(vals))
    return vals


def read_tetgen(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Read ``<stem>.node`` and ``<stem>.ele`` (``path`` is the stem or either file)."""
    stem = _stem(path)
    node_path, ele_path = stem.with_suffix(".node"), stem.with_suffix(".ele")
    header, body = _table(node_path)
    n, dim, n_attr, marker = _header_ints(node_path, header, 4, "<#points> 3 <#attributes> "
                                          "<boundary marker>")
    if dim != 3:
        raise AssetError(f"{node_path}: points must be 3-dimensional, header says {dim}")
    if n < 1 or n_attr < 0:
        raise AssetError(f"{node_path}: the header must give ≥ 1 points and ≥ 0 attributes, "
                         f"got {' '.join(header)}")
    cols = 1 + 3 + n_attr + (1 if marker else 0)
    if body.size != n * cols:
        raise AssetError(f"{node_path}: expected {n} rows of {cols} numbers, got {body.size} "
                         "numbers")
    rows = body.reshape(n, cols)
    base = int(rows[0, 0])
    if base not in (0, 1):
        raise AssetError(f"{node_path}: the first point index must be 0 or 1, got {base}")
    if not np.array_equal(rows[:, 0], np.arange(n) + base):
        raise AssetError(f"{node_path}: point indices must run {base}..{n - 1 + base} in order")
    nodes = rows[:, 1:4].copy()

    header, body = _table(ele_path)
    t, per, region = _header_ints(ele_path, header, 3, "<#tets> <4|10> <region attribute>")
    if per not in (4, 10):
        raise AssetError(f"{ele_path}: nodes per tetrahedron must be 4 or 10, got {per}")
    if t < 1:
        raise AssetError(f"{ele_path}: the header must give ≥ 1 tetrahedra, got {t}")
    cols = 1 + per + (1 if region else 0)
    if body.size != t * cols:
        raise AssetError(f"{ele_path}: expected {t} rows of {cols} numbers, got {body.size} "
                         "numbers")
    rows = body.reshape(t, cols)
    if not np.all(rows[:, :1 + per] == np.round(rows[:, :1 + per])):
        bad = int(np.flatnonzero((rows[:, :1 + per] != np.round(rows[:, :1 + per])).any(1))[0])
        raise AssetError(f"{ele_path}: row {bad + 1} has a point index that is not a whole "
                         "number")
    tets = rows[:, 1:5].astype(np.int64) - base
    if tets.min() < 0 or tets.max() >= n:
        bad = int(np.flatnonzero((tets < 0).any(1) | (tets >= n).any(1))[0])
        raise AssetError(f"{ele_path}: tetrahedron {bad + base} refers to a point that "
                         f"{node_path.name} does not have")
    attrs = rows[:, -1].copy() if region else None
    return nodes, tets, attrs


def write_tetgen(path: str | os.PathLike[str], nodes: np.ndarray, tets: np.ndarray,
                 attributes: np.ndarray | None = None) -> tuple[Path, Path]:
    """Write ``<stem>.node`` and ``<stem>.ele`` atomically, 1-based as TetGen writes them.

    nodes: (L, 3) metres; tets: (T, 4) 0-based; attributes: (T,) region attribute or None.
    """
    stem = _stem(path)
    P = np.asarray(nodes, dtype=np.float64)
    T = np.asarray(tets, dtype=np.int64)
    node_buf = io.StringIO()
    np.savetxt(node_buf, np.column_stack([np.arange(1, P.shape[0] + 1), P]),
               fmt=["%d", "%.17g", "%.17g", "%.17g"])
    node_txt = f"# written by vdanim\n{P.shape[0]} 3 0 0\n{node_buf.getvalue()}"
    ele_buf = io.StringIO()
    idx = np.column_stack([np.arange(1, T.shape[0] + 1), T + 1])
    if attributes is None:
        np.savetxt(ele_buf, idx, fmt="%d")
    else:
        A = np.asarray(attributes, dtype=np.float64).reshape(-1, 1)
        np.savetxt(ele_buf, np.column_stack([idx, A]), fmt=["%d"] * 5 + ["%.17g"])
    ele_txt = (f"# written by vdanim\n{T.shape[0]} 4 {int(attributes is not None)}\n"
               + ele_buf.getvalue())
    stem.parent.mkdir(parents=True, exist_ok=True)
    return (atomic_write_text(stem.with_suffix(".node"), node_txt),
            atomic_write_text(stem.with_suffix(".ele"), ele_txt))


def read_tetrahedra(path: str | os.PathLike[str]
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Read a tetrahedral mesh: TetGen (``.node``/``.ele``/stem) natively, anything else
    through meshio (optional dependency, ``pip install meshio``): its ``tetra`` cells (the
    4 corner nodes of ``tetra10`` cells), and a ``cell_data`` array named ``bone`` or
    ``gmsh:physical`` as the attributes. Cells of other types (a surface's triangles, say)
    are left out, and so are nodes that no tetrahedron uses (the mid-edge nodes of 10-node
    tetrahedra, a surface's own points): the nodes returned are the used ones, in file
    order (so when every node is used, node i of the file is lattice vertex i)."""
    try:
        p = Path(path)
    except TypeError:
        raise InputError(f"path must be a file name, got {type(path).__name__}") from None
    if p.suffix.lower() in (".node", ".ele") or p.with_suffix(".node").is_file() and not p.suffix:
        return _used_nodes(*read_tetgen(p))
    if not p.is_file():
        raise InputError(f"no such file: {p}")
    try:
        import meshio  # type: ignore[import-not-found]  # optional dependency
    except ImportError:
        raise InputError(
            f"reading {p.suffix or p.name} tetrahedral meshes needs meshio "
            "(pip install meshio); TetGen .node/.ele files are read without it") from None
    said = io.StringIO()
    try:
        # meshio prints its complaints and, for some bad files, calls sys.exit
        with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
            mesh = meshio.read(p)
    except (Exception, SystemExit) as exc:  # meshio raises many types for bad files
        detail = " ".join(said.getvalue().split()) or f"{type(exc).__name__}: {exc}"
        raise AssetError(f"meshio could not read {p}: {detail}") from None
    blocks = [(k, c) for k, c in enumerate(mesh.cells) if c.type in ("tetra", "tetra10")]
    if not blocks:
        raise AssetError(f"{p} has no tetrahedra (cell types: "
                         f"{', '.join(c.type for c in mesh.cells) or 'none'})")
    tets = np.concatenate([np.asarray(c.data)[:, :4] for _, c in blocks]).astype(np.int64)
    points = np.asarray(mesh.points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise AssetError(f"{p}: a tetrahedral lattice needs 3D points, got {points.shape}")
    attrs = None
    for name in ("bone", "gmsh:physical"):
        if name in mesh.cell_data:
            attrs = np.concatenate([np.asarray(mesh.cell_data[name][k], dtype=np.float64)
                                    .reshape(-1) for k, _ in blocks])
            break
    if tets.size == 0:
        raise AssetError(f"{p} has no tetrahedra (its tetra blocks are empty)")
    if tets.min() < 0 or tets.max() >= points.shape[0]:
        raise AssetError(f"{p}: a tetrahedron refers to a point the file does not have")
    return _used_nodes(points, tets, attrs)


def _used_nodes(nodes: np.ndarray, tets: np.ndarray, attrs: np.ndarray | None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Drop the nodes no tetrahedron uses, keeping the others in order."""
    used = np.zeros(nodes.shape[0], dtype=bool)
    used[tets.ravel()] = True
    if used.all():
        return nodes, tets, attrs
    new = np.cumsum(used) - 1
    return nodes[used], new[tets], attrs


def lattice_from_file(
    path: str | os.PathLike[str],
    skeleton: Skeleton,
    *,
    cell_bones: Any = "auto",
    **options: Any,
) -> Lattice:
    """A lattice from a tetrahedral mesh file: TetGen ``.node``/``.ele`` (or their stem), or
    any volume mesh meshio reads (optional), through :func:`read_tetrahedra`.
    ``cell_bones="attribute"`` takes each cell's bone from the file's region attribute
    (TetGen) or ``bone`` cell data; other values and ``options`` are as in
    :func:`vdanim.lattice.lattice_from_tetrahedra`. Errors name the file."""
    nodes, tets, attrs = read_tetrahedra(path)
    if isinstance(cell_bones, str) and cell_bones == "attribute":
        if attrs is None:
            raise AssetError(f"{path} has no per-cell attribute to take the bones from; "
                             "use cell_bones='auto'")
        if not np.all(np.isfinite(attrs) & (attrs == np.round(attrs))):
            raise AssetError(f"{path}: cell attributes must be joint numbers (integers)")
        cell_bones = attrs.astype(np.int64)
    try:
        return lattice_from_tetrahedra(nodes, tets, skeleton, cell_bones=cell_bones,
                                       **options)
    except (AssetError, DegenerateInputError, InputError) as exc:
        if type(exc) in (AssetError, DegenerateInputError, InputError):   # say which file
            raise type(exc)(f"{path}: {exc}") from None
        raise
