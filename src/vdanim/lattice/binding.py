"""Point location in tetrahedral lattices and the barycentric binding of a mesh to one.

Array forms: points ``(N, 3)`` metres; lattice ``vertices (L, 3)`` and ``tets (T, 4)``;
barycentric coordinates ``bary (N, 4)`` in the order of each cell's vertices; the binding
matrix ``B (V, L)`` (scipy.sparse CSR, ≤ 4 entries per row, rows sum to 1), so that the mesh
is ``B @ lattice_vertices`` (paper §4.3.1; HHK92's parametrisation with a tetrahedral basis).

A lattice built around a mesh records each mesh vertex's cell (its cells may be copied, and
copies overlap): :func:`bind_in_cells` binds those vertices in their recorded cells, with the
same barycentric coordinates a locator would find there.

Two locators:

- **Kuhn grid, O(1)** (:func:`vdanim.lattice.grid.locate_grid`), on a lattice whose cells
  are still the Kuhn tetrahedra of its grid.
- **General** (:class:`TetLocator`): a k-d tree on the cell centroids proposes the 8 nearest
  cells (then the next 24 for the few points none of those holds); each is tested with
  λ = [b−a, c−a, d−a]⁻¹ (p − a), λ₀ = 1 − Σλ (inside when every λ ≥ −tol.inside). A point
  no proposal contains is tested against every cell whose centroid lies within the largest
  centroid-to-vertex distance of any cell, which is exact: a point inside a cell is that close
  to its centroid.

:func:`bind` and :func:`bind_in_cells` read a lattice through :class:`LatticeCells` (what
:class:`vdanim.lattice.Lattice` provides), so this module sits below the ``Lattice`` class.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from vdanim.errors import DegenerateInputError, as_flag, as_points
from vdanim.lattice.grid import GridInfo, locate_grid
from vdanim.tolerances import tol

__all__ = [
    "Binding",
    "LatticeCells",
    "OutsideLatticeError",
    "TetLocator",
    "barycentric",
    "bind",
    "bind_in_cells",
    "locate",
    "locate_in_children",
]


class LatticeCells(Protocol):
    """What binding reads of a lattice (a :class:`vdanim.lattice.Lattice` has all of it):
    ``vertices (L, 3)``, ``tets (T, 4)``, its Kuhn ``grid`` or None, ``n_vertices``, the
    ``nodes (L,)`` copies of one rest position share, and its general ``locator``."""

    @property
    def vertices(self) -> np.ndarray: ...

    @property
    def tets(self) -> np.ndarray: ...

    @property
    def grid(self) -> GridInfo | None: ...

    @property
    def n_vertices(self) -> int: ...

    @property
    def nodes(self) -> np.ndarray: ...

    @property
    def locator(self) -> TetLocator: ...


class OutsideLatticeError(DegenerateInputError):
    """Some points lie in no lattice cell. ``indices`` (N,) and ``positions`` (N, 3) say which."""

    def __init__(self, indices: np.ndarray, positions: np.ndarray, n_points: int) -> None:
        self.indices = indices
        self.positions = positions
        shown = ", ".join(
            f"{int(i)} at ({p[0]:.3g}, {p[1]:.3g}, {p[2]:.3g})"
            for i, p in zip(indices[:5], positions[:5], strict=False))
        more = " …" if indices.size > 5 else ""
        super().__init__(
            f"{indices.size} of {n_points} points lie outside every lattice cell: {shown}{more}; "
            "rebuild the lattice around them (more dilation, or include them), or bind with "
            "clamp=True to snap them to the nearest cell"
        )


@dataclass(frozen=True, eq=False)
class Binding:
    """Each bound point's cell and barycentric coordinates in it.

    cells: (V,) int cell of each point. bary: (V, 4) barycentric coordinates (rows sum to 1,
    all ≥ 0 up to rounding). corners: (V, 4) int the lattice vertices of each point's cell.
    n_lattice: L. clamped: (V,) bool, the points that lay outside and were snapped.
    """

    cells: np.ndarray
    bary: np.ndarray
    corners: np.ndarray
    n_lattice: int
    clamped: np.ndarray

    @property
    def n_points(self) -> int:
        return int(self.cells.shape[0])

    @cached_property
    def matrix(self) -> sp.csr_matrix:
        """(V, L) sparse barycentric matrix B: mesh = B @ lattice vertices."""
        V = self.n_points
        return sp.csr_matrix(
            (self.bary.ravel(), self.corners.ravel(), np.arange(0, 4 * V + 1, 4)),
            shape=(V, self.n_lattice))

    def apply(self, lattice_positions: np.ndarray) -> np.ndarray:
        """(V, 3) bound points carried by lattice vertices at ``lattice_positions`` (L, 3)."""
        Lp = as_points("lattice_positions", lattice_positions, (self.n_lattice, 3))
        return np.einsum("vk,vkd->vd", self.bary, Lp[self.corners])

    def rows(self, indices: np.ndarray) -> sp.csr_matrix:
        """(N, L) the rows of B for points ``indices`` (N,)."""
        return self.matrix[np.asarray(indices, dtype=np.int64)]


def bind(lattice: LatticeCells, points: np.ndarray, *, clamp: bool = False) -> Binding:
    """Bind ``points`` (V, 3) to ``lattice``: each point's cell and barycentric coordinates.

    Points in no cell raise :class:`OutsideLatticeError` (it counts and locates them) unless
    ``clamp``: then each goes to the nearest cell (of the 16 with the nearest centroids), its
    barycentric coordinates clamped to ≥ 0 and renormalised.
    """
    pts = as_points("points", points, (None, 3))
    clamp = as_flag("clamp", clamp)
    cells, bary, outside = locate(lattice.vertices, lattice.tets, pts, grid=lattice.grid,
                                  locator=lambda: lattice.locator)
    if np.any(outside):
        out = np.flatnonzero(outside)
        if not clamp:
            raise OutsideLatticeError(out, pts[out], pts.shape[0])
        c, b = lattice.locator.nearest(pts[out])
        cells[out], bary[out] = c, b
    return Binding(cells, bary, lattice.tets[cells], lattice.n_vertices, outside)


def bind_in_cells(lattice: LatticeCells, points: np.ndarray, cells: np.ndarray, *,
                  clamp: bool = False) -> Binding:
    """Bind ``points`` (V, 3) in the given ``cells`` (V,) (a lattice's recorded mesh cells).

    Each point's barycentric coordinates are computed in its cell. A point that is no longer
    inside it (the lattice was edited with :meth:`~vdanim.lattice.Lattice.moved`) goes to the
    cell that holds it where the lattice has no copies (each corner of that cell the only
    lattice vertex at its node: the map stays continuous). Where cells are copied it keeps
    its own cell, its coordinates extrapolated (some < 0; the point is still reproduced
    exactly): the cell holding it may be another part's copy, or meet its mesh neighbours'
    cells at a split node, and binding it there would tear its piece of the mesh. A point in
    no cell at all raises :class:`OutsideLatticeError` unless ``clamp``.
    """
    pts = as_points("points", points, (None, 3))
    clamp = as_flag("clamp", clamp)
    cells = np.asarray(cells, dtype=np.int64).copy()
    bary = _bary_in_cells(lattice.vertices, lattice.tets, cells, pts)
    low = np.minimum(np.minimum(bary[:, 0], bary[:, 1]), np.minimum(bary[:, 2], bary[:, 3]))
    out = np.flatnonzero(low < -tol.inside)
    clamped = np.zeros(pts.shape[0], dtype=bool)
    extrapolated = np.zeros(0, dtype=np.int64)
    if out.size:
        # locate the point. Where the lattice has no copies (every corner of the cell that
        # holds it is the only lattice vertex at its node), the point moves to that cell: the
        # map stays continuous. Where it has copies, the point keeps its own cell with its
        # coordinates extrapolated (some < 0; it is still reproduced exactly): another cell
        # could be another part's copy, or meet the cells of the point's mesh neighbours at
        # a split node, and tear its piece of the mesh.
        c0, _, far = locate(lattice.vertices, lattice.tets, pts[out], grid=lattice.grid,
                            locator=lambda: lattice.locator)
        nodes = lattice.nodes
        single = np.bincount(nodes)[nodes] == 1                     # (L,) not copied
        plain = ~far & single[lattice.tets[c0]].all(axis=1)
        go = out[plain]
        cells[go] = c0[plain]
        bary[go] = _bary_in_cells(lattice.vertices, lattice.tets, cells[go], pts[go])
        extrapolated = out[~far & ~plain]
        lost = out[far]
        if lost.size:
            if not clamp:
                raise OutsideLatticeError(lost, pts[lost], pts.shape[0])
            cells[lost], bary[lost] = lattice.locator.nearest(pts[lost])
            clamped[lost] = True
    keep = np.ones(pts.shape[0], dtype=bool)
    keep[extrapolated] = False
    bary[keep] = np.clip(bary[keep], 0.0, None)
    bary[keep] /= bary[keep].sum(axis=1, keepdims=True)
    return Binding(cells, bary, lattice.tets[cells], lattice.n_vertices, clamped)


def locate_in_children(vertices: np.ndarray, tets: np.ndarray, parent: np.ndarray,
                       points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """(N,) for points (N, 3) that lay in ``cells`` (N,) of a lattice since subdivided, the
    new cell among the children of each (``parent`` (T′,): the old cell of each new cell)
    that holds it best."""
    parent = np.asarray(parent, dtype=np.int64)
    cells = np.asarray(cells, dtype=np.int64)
    n_old = int(max(parent.max(initial=-1), cells.max(initial=-1))) + 1
    order = np.argsort(parent, kind="stable")
    counts = np.bincount(parent, minlength=n_old)
    starts = np.r_[0, np.cumsum(counts)]
    out = order[np.minimum(starts[cells], order.size - 1)]          # the only child, if one
    split = np.flatnonzero(counts[cells] > 1)
    if split.size:
        lengths = counts[cells[split]]
        owner = np.repeat(np.arange(split.size), lengths)
        offset = np.arange(owner.size) - np.repeat(np.cumsum(lengths) - lengths, lengths)
        tid = order[starts[cells[split]][owner] + offset]
        c, _, _ = _best_of(np.asarray(vertices, dtype=np.float64), np.asarray(tets, np.int64),
                           np.asarray(points, dtype=np.float64)[split], owner, tid)
        out[split] = c
    return out


def _best_of(vertices: np.ndarray, tets: np.ndarray, points: np.ndarray, owner: np.ndarray,
             tid: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per point (N, 3), of its candidate cells ``tid`` (pairs with ``owner``, sorted by
    owner), the one whose smallest barycentric coordinate is largest: ``cells (N,)``,
    ``bary (N, 4)``, ``inside (N,)`` (that coordinate ≥ −tol.inside)."""
    n = points.shape[0]
    lengths = np.bincount(owner, minlength=n)
    b = _bary_in_cells(vertices, tets, tid, points[owner])
    score = np.minimum(np.minimum(b[:, 0], b[:, 1]), np.minimum(b[:, 2], b[:, 3]))
    order = np.lexsort((-score, owner))
    first = order[np.r_[0, np.flatnonzero(np.diff(owner[order])) + 1]] if tid.size else order
    cells = np.zeros(n, dtype=np.int64)
    bary = np.zeros((n, 4))
    inside = np.zeros(n, dtype=bool)
    has = lengths > 0
    cells[has], bary[has] = tid[first], b[first]
    inside[has] = score[first] >= -tol.inside
    return cells, bary, inside


def _bary_in_cells(vertices: np.ndarray, tets: np.ndarray, cells: np.ndarray,
                   points: np.ndarray) -> np.ndarray:
    """(N, 4) barycentric coordinates of points (N, 3) in ``cells`` (N,) of a lattice of
    cells with non-zero volume: each distinct cell's edge matrix is inverted once."""
    uc, inv = np.unique(cells, return_inverse=True)
    C = vertices[tets[uc]]
    Einv = np.linalg.inv(np.swapaxes(C[:, 1:] - C[:, :1], 1, 2))    # (U, 3, 3)
    lam = np.einsum("nij,nj->ni", Einv[inv], points - C[inv, 0])
    return np.concatenate([1.0 - lam.sum(axis=1, keepdims=True), lam], axis=1)


def locate(
    vertices: np.ndarray,
    tets: np.ndarray,
    points: np.ndarray,
    *,
    grid: GridInfo | None = None,
    locator: TetLocator | None | object = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cell, barycentric coordinates and outside flag of each point (N, 3).

    Returns ``cells (N,)`` int (0 where outside), ``bary (N, 4)`` and ``outside (N,)`` bool.
    With ``grid`` (an intact Kuhn-grid lattice) location is O(1) per point; points it leaves
    unresolved (outside, or on the lattice's boundary within tolerance) go to the general
    locator (``locator`` or a callable returning one; built here when None).
    """
    pts = np.asarray(points, dtype=np.float64)
    n = pts.shape[0]
    cells = np.zeros(n, dtype=np.int64)
    bary = np.zeros((n, 4))
    todo = np.ones(n, dtype=bool)
    if grid is not None and n:
        c, b, ok = locate_grid(grid, pts)
        cells[ok], bary[ok] = c[ok], b[ok]
        todo = ~ok
    outside = np.zeros(n, dtype=bool)
    if np.any(todo):
        loc = locator() if callable(locator) else locator
        if loc is None:
            loc = TetLocator(vertices, tets)
        idx = np.flatnonzero(todo)
        c, b, out = loc.locate(pts[idx])
        cells[idx], bary[idx], outside[idx] = c, b, out
    return cells, bary, outside


def barycentric(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """(N, 4) barycentric coordinates of ``points`` (N, 3) in tetrahedra ``corners`` (N, 4, 3):
    λ₁₂₃ = [b−a, c−a, d−a]⁻¹ (p − a), λ₀ = 1 − λ₁ − λ₂ − λ₃. Flat tetrahedra raise."""
    p = as_points("points", points, (None, 3))
    C = as_points("corners", corners, (p.shape[0], 4, 3))
    E = np.swapaxes(C[:, 1:] - C[:, :1], 1, 2)                      # columns b−a, c−a, d−a
    det = np.linalg.det(E)
    scale = np.abs(E).max(axis=(1, 2)) ** 3 + tol.zero
    if np.any(np.abs(det) <= tol.zero * scale):
        raise DegenerateInputError("a tetrahedron has zero volume; barycentric coordinates "
                                   "are undefined")
    lam = np.linalg.solve(E, (p - C[:, 0])[..., None])[..., 0]
    return np.concatenate([1.0 - lam.sum(axis=1, keepdims=True), lam], axis=1)


class TetLocator:
    """General point location in any tetrahedral mesh (see the module docstring).

    vertices: (L, 3); tets: (T, 4) cells of non-zero volume. Precomputes the cell centroids'
    k-d tree and the inverse edge matrices once; :meth:`locate` is then vectorised.
    """

    K_NEAREST = 8
    K_RETRY = 32
    K_CLAMP = 16
    CHUNK = 65_536

    def __init__(self, vertices: np.ndarray, tets: np.ndarray) -> None:
        V = np.asarray(vertices, dtype=np.float64)
        T = np.asarray(tets, dtype=np.int64)
        if T.shape[0] == 0:
            raise DegenerateInputError("the lattice has no cells")
        C = V[T]
        self.tets = T
        self.corners = C
        self.a = C[:, 0]
        E = np.swapaxes(C[:, 1:] - C[:, :1], 1, 2)
        det = np.linalg.det(E)
        flat = np.flatnonzero(np.abs(det) <= tol.zero * (np.abs(E).max(axis=(1, 2)) ** 3
                                                          + tol.zero))
        if flat.size:
            raise DegenerateInputError(
                f"{flat.size} lattice cells have zero volume (first: "
                f"{', '.join(str(int(i)) for i in flat[:6])})")
        self.inv = np.linalg.inv(E)                                # (T, 3, 3)
        self.centroids = C.mean(axis=1)
        self.radius = float(np.linalg.norm(C - self.centroids[:, None], axis=2).max())
        self.tree = cKDTree(self.centroids)

    @property
    def n_cells(self) -> int:
        return int(self.tets.shape[0])

    def _bary(self, points: np.ndarray, cand: np.ndarray) -> np.ndarray:
        """(N, k, 4) barycentric coordinates of points (N, 3) in candidate cells (N, k)."""
        lam = np.einsum("nkij,nkj->nki", self.inv[cand], points[:, None, :] - self.a[cand])
        return np.concatenate([1.0 - lam.sum(axis=2, keepdims=True), lam], axis=2)

    def locate(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``cells (N,)``, ``bary (N, 4)``, ``outside (N,)`` of points (N, 3)."""
        pts = np.asarray(points, dtype=np.float64)
        if pts.shape[0] > self.CHUNK:                 # bounds the (N, k, 3, 3) temporaries
            parts = [self.locate(pts[s:s + self.CHUNK])
                     for s in range(0, pts.shape[0], self.CHUNK)]
            return tuple(np.concatenate(x) for x in zip(*parts, strict=True))  # type: ignore
        n = pts.shape[0]
        cells = np.zeros(n, dtype=np.int64)
        bary = np.zeros((n, 4))
        if n == 0:
            return cells, bary, np.zeros(0, dtype=bool)
        k = min(self.K_NEAREST, self.n_cells)
        _, cand = self.tree.query(pts, k=k)
        # by cell number, so that of overlapping copies of a cell (equal scores) the first
        # copy wins whatever order the tree returns them in
        cand = np.sort(cand.reshape(n, k), axis=1)
        b = self._bary(pts, cand)
        score = b.min(axis=2)                                      # ≥ −tol: inside
        best = np.argmax(score, axis=1)
        rows = np.arange(n)
        found = score[rows, best] >= -tol.inside
        cells[found] = cand[rows, best][found]
        bary[found] = b[rows, best][found]
        miss = np.flatnonzero(~found)
        k2 = min(self.K_RETRY, self.n_cells)
        if miss.size and k2 > k:                  # the next nearest cells (small, graded
            _, c2 = self.tree.query(pts[miss], k=k2)      # cells leave a few misses)
            c2 = np.sort(c2.reshape(miss.size, k2)[:, k:], axis=1)
            b2 = self._bary(pts[miss], c2)
            s2 = b2.min(axis=2)
            best2 = np.argmax(s2, axis=1)
            r2 = np.arange(miss.size)
            ok = s2[r2, best2] >= -tol.inside
            cells[miss[ok]] = c2[r2, best2][ok]
            bary[miss[ok]] = b2[r2, best2][ok]
            found[miss[ok]] = True
            miss = miss[~ok]
        if miss.size:
            lists = self.tree.query_ball_point(pts[miss], r=self.radius * (1 + 1e-9))
            lengths = np.fromiter((len(x) for x in lists), dtype=np.int64, count=miss.size)
            if lengths.sum():
                owner = np.repeat(np.arange(miss.size), lengths)
                tid = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists if len(x)])
                bb = self._bary(pts[miss][owner], tid[:, None])[:, 0]
                sc = bb.min(axis=1)
                # per point, the candidate with the largest score
                order = np.lexsort((tid, -sc, owner))
                first = np.r_[0, np.flatnonzero(np.diff(owner[order])) + 1]
                pick = order[first]
                pts_with = owner[pick]
                ok = sc[pick] >= -tol.inside
                sel = miss[pts_with[ok]]
                cells[sel] = tid[pick[ok]]
                bary[sel] = bb[pick[ok]]
                found[sel] = True
        b_clean = bary[found]
        bary[found] = np.clip(b_clean, 0.0, None) / np.clip(b_clean, 0.0, None).sum(
            axis=1, keepdims=True)
        return cells, bary, ~found

    def nearest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clamp points (N, 3) to a nearby cell: of the cells with the 16 nearest centroids,
        the one whose clamped, renormalised barycentric point lies closest. Returns
        ``cells (N,)`` and ``bary (N, 4)`` (all ≥ 0, rows summing to 1)."""
        pts = np.asarray(points, dtype=np.float64)
        n = pts.shape[0]
        if n == 0:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 4))
        k = min(self.K_CLAMP, self.n_cells)
        _, cand = self.tree.query(pts, k=k)
        cand = cand.reshape(n, k)
        b = np.clip(self._bary(pts, cand), 0.0, None)
        b /= b.sum(axis=2, keepdims=True)
        q = np.einsum("nki,nkid->nkd", b, self.corners[cand])
        d = np.linalg.norm(q - pts[:, None], axis=2)
        best = np.argmin(d, axis=1)
        rows = np.arange(n)
        return cand[rows, best], b[rows, best]
