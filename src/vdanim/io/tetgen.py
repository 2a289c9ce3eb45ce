"""Tetrahedral meshes from files: TetGen's ``.node``/``.ele`` pair (read and write), and any
volume format meshio reads when meshio is installed (optional).

Returns ``nodes (L, 3)`` float64, ``tets (T, 4)`` int64 (0-based) and ``attributes (T,)``
float64 or None (TetGen's per-tetrahedron region attribute, e.g. a bone number).

TetGen's file formats (TetGen manual, §5.2.1 ``.node``, §5.2.4 ``.ele``): ``#`` starts a
comment; the ``.node`` header is ``<#points> <dimension = 3> <#attributes> <boundary marker
0|1>`` followed by ``<index> <x> <y> <z> [attributes] [marker]`` rows; the ``.ele`` header is
``<#tets> <nodes per tet = 4|10> <region attribute 0|1>`` followed by ``<index> <n1> … <n4>
[…] [attribute]`` rows. Indices start at 0 or 1: the first point's index says which. Only
the 4 corner nodes of 10-node tetrahedra are kept.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from vdanim.errors import AssetError, InputError
from vdanim.io.atomic import atomic_write_text

__all__ = ["read_tetgen", "write_tetgen", "read_tetrahedra"]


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
    cols = 1 + 3 + n_attr + (1 if marker else 0)
    if n < 1 or body.size != n * cols:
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
    cols = 1 + per + (1 if region else 0)
    if t < 1 or body.size != t * cols:
        raise AssetError(f"{ele_path}: expected {t} rows of {cols} numbers, got {body.size} "
                         "numbers")
    rows = body.reshape(t, cols)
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
    through meshio (optional dependency; its ``tetra`` cells, and a ``cell_data`` array named
    ``bone`` or ``gmsh:physical`` as the attributes)."""
    p = Path(path)
    if p.suffix.lower() in (".node", ".ele") or p.with_suffix(".node").is_file() and not p.suffix:
        return read_tetgen(p)
    try:
        import meshio  # type: ignore[import-not-found]
    except ImportError:
        raise InputError(
            f"reading {p.suffix or p.name} tetrahedral meshes needs meshio "
            "(pip install meshio); TetGen .node/.ele files are read without it") from None
    try:
        mesh = meshio.read(p)
    except Exception as exc:  # meshio raises many types for bad files
        raise AssetError(f"meshio could not read {p}: {exc}") from None
    blocks = [(k, c) for k, c in enumerate(mesh.cells) if c.type == "tetra"]
    if not blocks:
        raise AssetError(f"{p} has no tetrahedra (cell types: "
                         f"{', '.join(c.type for c in mesh.cells)})")
    tets = np.concatenate([c.data for _, c in blocks]).astype(np.int64)
    attrs = None
    for name in ("bone", "gmsh:physical"):
        if name in mesh.cell_data:
            attrs = np.concatenate([np.asarray(mesh.cell_data[name][k]) for k, _ in blocks])
            break
    return np.asarray(mesh.points, dtype=np.float64)[:, :3], tets, attrs
