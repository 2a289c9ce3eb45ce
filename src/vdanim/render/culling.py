"""Which triangles of a mesh ``F (F, 3)`` the renderer may cull when they face away.

Back-face culling halves the triangles llvmpipe sets up (its single-threaded triangle set-up
is most of a frame's cost, docs/rendering.md), but it is only invisible where a back face is
always hidden: on a *closed* surface (every edge shared by exactly two faces) wound
*consistently* (the two faces run along their shared edge in opposite directions), seen from
outside. So the faces are split by connected component (faces joined through shared edges):

- a closed, consistently wound component is culled; if its signed volume is negative (wound
  inward) its faces are flipped first, so that they face outward;
- any other component (open, non-manifold, or with a flipped face) is drawn two-sided.

The orientation is fixed by the rest shape given here; posing and deforming the mesh keep
it (a lattice deformation that turns part of a closed surface inside out would show a hole
there — the renderer's two-sided shading would otherwise have shown its back).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components

__all__ = ["CullOrder", "cull_order"]


@dataclass(frozen=True)
class CullOrder:
    """``faces`` (F, 3) int32: the mesh's faces reordered — the ``n_closed`` faces of closed,
    consistently wound components first, each turned to face outward, then the rest as
    given. ``index`` (F,): the original face of each row."""

    faces: np.ndarray
    n_closed: int
    index: np.ndarray


def cull_order(faces: np.ndarray, vertices: np.ndarray) -> CullOrder:
    """Split ``faces`` (F, 3) int into cullable and two-sided ones (see the module docstring).

    ``vertices`` (V, 3): positions, metres, for the signed volume of each closed component
    (only its sign is used).
    """
    F = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    n = F.shape[0]
    if n == 0:
        return CullOrder(np.zeros((0, 3), np.int32), 0, np.zeros(0, np.int64))
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])   # directed edges
    face_of = np.tile(np.arange(n), 3)
    lo, hi = e.min(axis=1), e.max(axis=1)
    _, edge, count = np.unique(lo * (int(F.max()) + 1) + hi, return_inverse=True,
                               return_counts=True)
    edge = edge.reshape(-1)
    direction = np.where(e[:, 0] < e[:, 1], 1, -1)
    balance = np.bincount(edge, weights=direction, minlength=count.size)
    degenerate = lo == hi
    good = (count[edge] == 2) & (balance[edge] == 0) & ~degenerate
    # components: faces joined through their edges
    incidence = sparse.coo_matrix((np.ones(e.shape[0]), (face_of, edge)),
                                  shape=(n, count.size)).tocsr()
    n_comp, label = connected_components(incidence @ incidence.T, directed=False)
    bad = np.zeros(n_comp, bool)
    np.logical_or.at(bad, label[face_of[~good]], True)
    V = np.asarray(vertices, dtype=np.float64)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    volume = np.bincount(label, weights=np.einsum("ij,ij->i", a, np.cross(b, c)),
                         minlength=n_comp)
    closed = ~bad & (volume != 0.0)
    cull = closed[label]
    order = np.concatenate([np.flatnonzero(cull), np.flatnonzero(~cull)])
    out = F[order].copy()
    inward = (volume < 0.0)[label[order]] & cull[order]
    out[inward] = out[inward][:, [0, 2, 1]]
    return CullOrder(np.ascontiguousarray(out, dtype=np.int32), int(cull.sum()), order)
