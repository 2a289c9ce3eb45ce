"""Bone weights of lattice vertices derived from the bones of their cells (paper §4.3.1),
and their dense and compact forms.

Array forms: dense weights ``W (L, J)`` float64, rows ≥ 0 summing to 1; compact weights
``joints (L, K)`` int64 and ``weights (L, K)`` float64, the non-zero weights of each row,
largest first (padded with weight 0); ``cell_bones (T,)`` int joint numbers of the cells
``tets (T, 4)`` of ``vertices (L, 3)``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from vdanim.errors import DegenerateInputError
from vdanim.lattice.cells import tet_volumes, vertex_adjacency

__all__ = [
    "DEFAULT_MAX_INFLUENCES",
    "cell_weights",
    "compact_weights",
    "keep_largest",
    "normalise_rows",
]

#: bones kept per lattice vertex after blending and smoothing
DEFAULT_MAX_INFLUENCES = 4


def cell_weights(
    vertices: np.ndarray,
    tets: np.ndarray,
    cell_bones: np.ndarray,
    n_bones: int,
    *,
    smoothing: int = 0,
    max_influences: int = DEFAULT_MAX_INFLUENCES,
) -> np.ndarray:
    """(L, J) bone weights of lattice vertices from the bones of the cells that share them.

    Paper §4.3.1: a lattice vertex shared by cells of several bones is influenced by each of
    them; its weight for bone j is the volume of its cells of bone j over the volume of all
    its cells (on a uniform grid: the fraction of its cells). ``smoothing`` rounds of
    ``W ← ½ W + ½ mean(W of edge neighbours)`` then widen the blend; finally each row keeps
    its ``max_influences`` largest weights and is renormalised.
    """
    L = vertices.shape[0]
    T = tets.shape[0]
    vol = np.abs(tet_volumes(vertices, tets))
    rows = tets.ravel()
    cols = np.repeat(cell_bones, 4)
    W = sp.coo_matrix((np.repeat(vol, 4), (rows, cols)), shape=(L, n_bones)).toarray()
    if T == 0:
        return W
    if smoothing:
        A = vertex_adjacency(tets, L)
        deg = np.asarray(A.sum(axis=1)).ravel()
        deg[deg == 0] = 1.0
        W = normalise_rows(W)
        for _ in range(int(smoothing)):
            W = 0.5 * W + 0.5 * (A @ W) / deg[:, None]
    W = normalise_rows(W)
    if max_influences and max_influences < n_bones:
        k = int(max_influences)
        drop = np.argsort(-W, axis=1, kind="stable")[:, k:]
        np.put_along_axis(W, drop, 0.0, axis=1)
        W = normalise_rows(W)
    return W


def compact_weights(W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(L, J) dense weights → ``joints (L, K)``, ``weights (L, K)``, largest first."""
    K = max(int((W > 0).sum(axis=1).max(initial=1)), 1)
    order = np.argsort(-W, axis=1, kind="stable")[:, :K]
    w = np.take_along_axis(W, order, axis=1)
    joints = np.where(w > 0, order, order[:, :1]).astype(np.int64)
    return joints, w


def keep_largest(W: np.ndarray, max_influences: int) -> np.ndarray:
    """Rows of ``W`` (L, J) with only their ``max_influences`` largest entries, renormalised."""
    W = normalise_rows(W)
    if max_influences and max_influences < W.shape[1] and \
            int((W > 0).sum(axis=1).max(initial=0)) > max_influences:
        drop = np.argsort(-W, axis=1, kind="stable")[:, int(max_influences):]
        W = W.copy()
        np.put_along_axis(W, drop, 0.0, axis=1)
        W = normalise_rows(W)
    return W


def normalise_rows(W: np.ndarray) -> np.ndarray:
    """``W`` (L, J) with each row divided by its sum; a row summing to ≤ 0 (a lattice vertex
    with no bone weight) is a :class:`DegenerateInputError` naming the vertices."""
    s = W.sum(axis=1, keepdims=True)
    if np.any(s <= 0):
        bad = np.flatnonzero(s[:, 0] <= 0)
        raise DegenerateInputError(
            f"{bad.size} lattice vertices have no bone weight (first: "
            f"{', '.join(str(int(b)) for b in bad[:6])}); every vertex needs a cell")
    return W / s
