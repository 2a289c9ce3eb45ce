"""The lattice solve of the silhouette fit: Algorithm 2's DFFD over the rig's lattice unknowns,
with a smoothness term and the marks held.

Array forms: ``g (L,)`` int, the unknown each lattice vertex belongs to (copies of one node
that move as one, :meth:`vdanim.lattice.Lattice.unknowns`), G unknowns; rows ``(S, G)``
sparse — a point's barycentric coordinates in the lattice summed per unknown; displacements
``(S, 3)`` / ``(G, 3)`` / ``(L, 3)`` metres.

The displacement d (G, 3) of the unknowns minimises (ALGORITHMS.md, "Silhouette fitting")

    (1/S) Σᵢ wᵢ ‖aᵢ d − rᵢ‖²  +  μ (1/G) ‖Λ d‖²  +  ε (1/G) ‖d‖²  +  κ Σₖ ‖cₖ d − r′ₖ‖²

— the contour samples' rows aᵢ moved by rᵢ (to their targets on the outline's rays, Eq. 4),
a smoothness term on the lattice graph (Λ = I − D⁻¹A, the random-walk Laplacian of the
graph whose edges are the cells' edges between unknowns: ‖Λ d‖ is small where each node
moves as the mean of its neighbours, so the mesh bulges rather than creases), a small
Tikhonov term that keeps the lattice still where nothing pulls (the null space of Λ), and the
marks' rows cₖ held to their displacements r′ₖ by a stiff penalty κ (they are constraints,
not free: κ = 10⁶ holds them to micrometres while the data pull with weights of order 1/S).
The three coordinates share the matrix, which is sparse and positive definite: one sparse
LU factorisation (``scipy.sparse.linalg.splu`` with a symmetric minimum-degree ordering and
no pivoting, as for a Cholesky factor) per solve, three right-hand sides.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from vdanim.errors import DegenerateInputError
from vdanim.lattice.binding import Binding
from vdanim.rig import Rig

__all__ = ["LatticeSystem", "lattice_system"]


@dataclass(frozen=True, eq=False)
class LatticeSystem:
    """A rig's lattice as the unknowns of the fit. unknowns: (L,) int, lattice vertex →
    unknown. n_unknowns: G. laplacian: (G, G) sparse Λ. smooth: (G, G) ΛᵀΛ."""

    unknowns: np.ndarray
    n_unknowns: int
    laplacian: sp.csr_matrix
    smooth: sp.csr_matrix

    def vertex_rows(self, binding: Binding, a: np.ndarray, b: np.ndarray, t: np.ndarray
                    ) -> sp.csr_matrix:
        """(N, G) rows of the points ``(1 − t) V[a] + t V[b]`` of the bound mesh (a, b (N,)
        vertex indices, t (N,))."""
        n = a.shape[0]
        g = self.unknowns
        cols = np.concatenate([g[binding.corners[a]], g[binding.corners[b]]], axis=1)
        vals = np.concatenate([(1 - t)[:, None] * binding.bary[a],
                               t[:, None] * binding.bary[b]], axis=1)
        rows = np.repeat(np.arange(n), 8)
        return sp.csr_matrix((vals.ravel(), (rows, cols.ravel())),
                             shape=(n, self.n_unknowns))

    def lattice_rows(self, rows: sp.spmatrix) -> sp.csr_matrix:
        """(S, G) the lattice rows ``rows`` (S, L) summed per unknown."""
        R = sp.coo_matrix(rows)
        return sp.csr_matrix((R.data, (R.row, self.unknowns[R.col])),
                             shape=(R.shape[0], self.n_unknowns))

    def expand(self, d: np.ndarray) -> np.ndarray:
        """(L, 3) lattice offsets of the unknowns' displacement ``d`` (G, 3)."""
        return d[self.unknowns]

    def solve(self, A: sp.csr_matrix, r: np.ndarray, *, smoothness: float, damping: float,
              C: sp.csr_matrix | None = None, c: np.ndarray | None = None,
              stiffness: float = 1e6, weights: np.ndarray | None = None) -> np.ndarray:
        """(G, 3) the displacement minimising the energy of the module docstring: data rows
        ``A`` (S, G) and displacements ``r`` (S, 3), μ = ``smoothness``, ε = ``damping``,
        marks ``C`` (K, G) held to ``c`` (K, 3) with κ = ``stiffness``, data ``weights``
        (S,) (default 1)."""
        G = self.n_unknowns
        S = max(A.shape[0], 1)
        w = np.ones(A.shape[0]) if weights is None else weights
        Aw = sp.diags(w / S) @ A
        M = (A.T @ Aw + (smoothness / G) * self.smooth
             + (damping / G) * sp.identity(G, format="csr"))
        rhs = np.asarray(Aw.T @ r)
        if C is not None and C.shape[0]:
            M = M + stiffness * (C.T @ C)
            rhs = rhs + stiffness * np.asarray(C.T @ c)
        try:
            # symmetric positive definite: a symmetric ordering and no pivoting
            lu = splu(sp.csc_matrix(M), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                      options={"SymmetricMode": True})
        except RuntimeError:
            raise DegenerateInputError("the silhouette fit's lattice system is singular; give "
                                       "damping > 0") from None
        out = lu.solve(np.ascontiguousarray(rhs))
        if not np.all(np.isfinite(out)):
            raise DegenerateInputError("the silhouette fit's lattice solve did not give finite "
                                       "offsets; give damping > 0")
        return out


def lattice_system(rig: Rig, copies: str = "limbs") -> LatticeSystem:
    """The :class:`LatticeSystem` of ``rig``'s lattice, with copies of a node treated as
    ``copies`` (see :meth:`vdanim.lattice.Lattice.unknowns`)."""
    lat = rig.lattice
    g = np.asarray(lat.unknowns(copies, rig.skeleton), dtype=np.int64)
    G = int(g.max()) + 1 if g.size else 0
    T = g[lat.tets]
    pairs = np.concatenate([T[:, [i, j]] for i in range(4) for j in range(i + 1, 4)])
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    pairs = np.unique(np.sort(pairs, axis=1), axis=0)
    A = sp.coo_matrix((np.ones(2 * pairs.shape[0]),
                       (np.r_[pairs[:, 0], pairs[:, 1]], np.r_[pairs[:, 1], pairs[:, 0]])),
                      shape=(G, G)).tocsr()
    deg = np.asarray(A.sum(axis=1)).ravel()
    inv = np.where(deg > 0, 1.0 / np.where(deg > 0, deg, 1.0), 0.0)
    lap = sp.csr_matrix(sp.identity(G) - sp.diags(inv) @ A)
    lap = sp.csr_matrix(lap.multiply((deg > 0)[:, None]))   # an isolated unknown: no term
    return LatticeSystem(g, G, lap, sp.csr_matrix(lap.T @ lap))
