"""Tetrahedral cells as index arrays: checked input, volumes, vertex adjacency, and
conforming longest-edge bisection.

Array forms: ``vertices (L, 3)`` float64 metres; ``tets (T, 4)`` int64 indices into
``vertices``; per-cell arrays ``(T,)``; per-vertex rows ``(L, …)``. Nothing here knows
about bones or skins: these are the cell-complex operations the lattice is built from.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from vdanim.errors import InputError

__all__ = [
    "EDGE_PAIRS",
    "as_int_array",
    "tet_volumes",
    "vertex_adjacency",
    "relabel",
    "bisect_marked",
]

#: (6, 2) int: the corner pairs of a tetrahedron's 6 edges
EDGE_PAIRS = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])


def as_int_array(name: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    """``value`` as an int64 array of ``shape`` (None: any length): integer dtypes, or
    floats that are all whole numbers; anything else is an :class:`InputError` naming
    ``name``."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be an integer array, could not convert it ({exc})") \
            from None
    if arr.dtype.kind == "f" and arr.size and np.all(np.isfinite(arr)) and \
            np.all(arr == np.round(arr)):
        arr = arr.astype(np.int64)
    elif arr.dtype.kind == "f" and arr.size == 0:
        arr = arr.astype(np.int64)
    if arr.dtype.kind not in "iu":
        raise InputError(f"{name} must be integers, got {arr.dtype}"
                         + (" with fractional or non-finite entries" if arr.dtype.kind == "f"
                            else ""))
    if len(shape) == 1 and arr.ndim == 2 and arr.shape[1:] == (1,):
        arr = arr.reshape(-1)
    if arr.ndim != len(shape) or any(s is not None and a != s
                                     for a, s in zip(arr.shape, shape, strict=False)):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + \
            ("," if len(shape) == 1 else "") + ")"
        raise InputError(f"{name} must have shape {want}, got {arr.shape}")
    return arr.astype(np.int64)


def tet_volumes(vertices: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """(T,) signed volumes det[b−a, c−a, d−a] / 6 of tetrahedra (a, b, c, d), cubic metres."""
    P = vertices[tets]
    E = P[:, 1:] - P[:, :1]
    return np.linalg.det(np.swapaxes(E, 1, 2)) / 6.0 if tets.shape[0] else np.zeros(0)


def vertex_adjacency(tets: np.ndarray, n_vertices: int) -> sp.csr_matrix:
    """(L, L) 0/1 symmetric adjacency of the ``n_vertices`` lattice vertices joined by an edge
    of a cell of ``tets`` (T, 4)."""
    L = n_vertices
    a = tets[:, EDGE_PAIRS[:, 0]].ravel()
    b = tets[:, EDGE_PAIRS[:, 1]].ravel()
    A = sp.coo_matrix((np.ones(a.size * 2), (np.r_[a, b], np.r_[b, a])), shape=(L, L)).tocsr()
    A.data[:] = 1.0
    return A


def relabel(labels: np.ndarray) -> np.ndarray:
    """(N,) int labels renumbered 0, 1, … in order of first appearance."""
    _, first, inv = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(first.size, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(first.size)
    return rank[inv.reshape(-1)]


def bisect_marked(V: np.ndarray, T: np.ndarray, cb: np.ndarray, marked: np.ndarray,
                  W: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """One round of conforming longest-edge bisection (after Rivara 1984).

    V (L, 3), T (T, 4): the cells; cb (T,): a per-cell label (the cell bones) the children
    inherit; marked (T,) bool: the cells to cut. Every marked cell picks its longest edge
    (ties broken by vertex numbers, so cells that share an edge agree). A set of those edges
    no two of which lie in one cell is split at their midpoints, and *every* cell around a
    split edge, marked or not, is cut in two, so no hanging vertex arises. Marked cells not
    yet cut pick again, until each has been cut once. Returns the new vertices, cells, cell
    labels, each new cell's parent in the input, and ``W`` (per-vertex rows, e.g. weights)
    interpolated at the new vertices (None if None).
    """
    parent = np.arange(T.shape[0])
    todo = marked.copy()
    big = np.iinfo(np.int64).max
    while np.any(todo):
        nV = V.shape[0]
        ends = T[:, EDGE_PAIRS]                                    # (T, 6, 2)
        P = V[T]
        lens = np.round(np.linalg.norm(P[:, EDGE_PAIRS[:, 0]] - P[:, EDGE_PAIRS[:, 1]],
                                       axis=2), 12)
        key = ends.min(axis=2) * nV + ends.max(axis=2)             # (T, 6), one per edge
        longest = np.where(lens == lens.max(axis=1, keepdims=True), key, big).min(axis=1)
        chosen = np.unique(longest[todo])
        is_chosen = np.isin(key, chosen)
        # an edge waits if a cell holds it together with a chosen edge of smaller key
        masked = np.where(is_chosen, key, big)
        waiting = np.unique(masked[is_chosen & (masked != masked.min(axis=1, keepdims=True))])
        split = np.setdiff1d(chosen, waiting, assume_unique=True)  # never empty: holds min
        is_split = np.isin(key, split)
        cut = is_split.any(axis=1)
        V = np.concatenate([V, 0.5 * (V[split // nV] + V[split % nV])])
        if W is not None:
            W = np.concatenate([W, 0.5 * (W[split // nV] + W[split % nV])])
        tc = np.flatnonzero(cut)
        e = np.argmax(is_split[tc], axis=1)
        mid = nV + np.searchsorted(split, key[tc, e])
        rows = np.arange(tc.size)
        child_a = T[tc].copy()
        child_b = T[tc].copy()
        child_a[rows, EDGE_PAIRS[e, 1]] = mid                      # keeps the edge's end a
        child_b[rows, EDGE_PAIRS[e, 0]] = mid                      # keeps the edge's end b
        keep = ~cut
        T = np.concatenate([T[keep], child_a, child_b])
        cb = np.concatenate([cb[keep], cb[tc], cb[tc]])
        parent = np.concatenate([parent[keep], parent[tc], parent[tc]])
        todo = np.concatenate([todo[keep], np.zeros(2 * tc.size, dtype=bool)])
    return V, T, cb, parent, W
