"""``Lattice``: the tetrahedral cells that enclose a character's mesh and carry it with the
skeleton (paper §4.3.1): its arrays, cell bones and vertex weights, the nodes its copied
cells share, bindings, and its edits.

Array forms (glossary in :mod:`vdanim`):

- ``vertices`` (L, 3) float64: lattice vertex rest positions, world, metres.
- ``tets`` (T, 4) int64: cells, indices into ``vertices``, positively oriented.
- ``cell_bones`` (T,) int64: the one bone (joint number) each cell is associated with.
- ``weights`` (L, J) float64: bone weights of every lattice vertex, rows sum to 1; their
  compact form ``influences`` is ``joints (L, K)`` int and ``weights (L, K)`` float.
- ``mesh_vertices`` (V, 3) float64 and ``mesh_cells`` (V,) int64, optional: the mesh the
  lattice was built around and the cell each of its vertices is associated with.

A lattice is immutable: its edits (:meth:`Lattice.moved`, :meth:`Lattice.with_cell_bones`,
:meth:`Lattice.refined`) return a new lattice, so bindings cached on it stay valid. Building
one is :mod:`vdanim.lattice.build`; posing one is :mod:`vdanim.lattice.posed`; files are
:mod:`vdanim.io.lattice_npz`.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from vdanim.errors import (
    AssetError,
    DegenerateInputError,
    InputError,
    as_flag,
    as_int,
    as_number,
    as_points,
)
from vdanim.lattice.binding import Binding, TetLocator, bind, bind_in_cells, locate_in_children
from vdanim.lattice.bones import skinned_ancestor
from vdanim.lattice.cells import as_int_array, bisect_marked, relabel, tet_volumes
from vdanim.lattice.grid import GridInfo, check_grid
from vdanim.lattice.weights import (
    DEFAULT_MAX_INFLUENCES,
    cell_weights,
    compact_weights,
    keep_largest,
    normalise_rows,
)
from vdanim.skeleton import Skeleton
from vdanim.tolerances import tol

__all__ = ["Lattice", "WEIGHT_SOURCES", "COPIES"]

#: where lattice vertex weights come from: the cells that share the vertex (the paper's
#: volume fractions), a fit to the artist's skin, or explicit ``with_weights``
WEIGHT_SOURCES = ("cells", "skin", "explicit")
#: how a DFFD solve treats the copies of a lattice node (:meth:`Lattice.unknowns`)
COPIES = ("limbs", "apart", "together")


@dataclass(frozen=True, eq=False)
class Lattice:
    """A tetrahedral lattice whose cells each belong to one bone (paper §4.3.1).

    vertices: (L, 3) rest positions, metres. tets: (T, 4) int cells, positively oriented.
    cell_bones: (T,) int joint number of each cell. weights: (L, J) bone weights of the
    lattice vertices, rows summing to 1. bone_names: the J joint names the bones refer to.
    grid: the regular grid the cells came from (O(1) point location), or None once the cells
    are no longer a Kuhn grid (user-supplied, moved or refined lattices).
    smoothing, max_influences: how ``weights`` were derived from ``cell_bones`` (kept so that
    edits can derive them again the same way).
    mesh_vertices (V, 3), mesh_cells (V,): the mesh the lattice was built around and the cell
    each of its vertices belongs to (paper §4.3.1: every mesh vertex is associated with one
    cell). Needed when cells are copied (they overlap, so location alone cannot tell which
    copy a vertex belongs to); :meth:`bind` uses them for exactly these points.
    weights_from: one of :data:`WEIGHT_SOURCES`.
    """

    vertices: np.ndarray
    tets: np.ndarray
    cell_bones: np.ndarray
    weights: np.ndarray
    bone_names: tuple[str, ...]
    grid: GridInfo | None = None
    smoothing: int = 0
    max_influences: int = DEFAULT_MAX_INFLUENCES
    mesh_vertices: np.ndarray | None = None
    mesh_cells: np.ndarray | None = None
    weights_from: str = "cells"
    #: bindings and the general locator, computed on demand (never saved)
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        V = np.ascontiguousarray(as_points("lattice vertices", self.vertices, (None, 3)))
        T = np.ascontiguousarray(as_int_array("lattice tets", self.tets, (None, 4)))
        if T.size and (T.min() < 0 or T.max() >= V.shape[0]):
            raise AssetError(
                f"lattice tets index vertices 0..{V.shape[0] - 1}; found index "
                f"{int(T.min()) if T.min() < 0 else int(T.max())}"
            )
        if isinstance(self.bone_names, str) or not all(
                isinstance(n, str) for n in np.atleast_1d(np.asarray(self.bone_names,
                                                                     dtype=object))):
            raise InputError(f"bone_names must be a sequence of joint names (str), got "
                             f"{self.bone_names!r:.80}")
        J = len(self.bone_names)
        cb = np.ascontiguousarray(as_int_array("cell_bones", self.cell_bones, (T.shape[0],)))
        if cb.size and (cb.min() < 0 or cb.max() >= J):
            raise AssetError(f"cell bones must be joint numbers 0..{J - 1}")
        W = np.ascontiguousarray(as_points("lattice weights", self.weights, (V.shape[0], J)))
        bad = np.flatnonzero((W < 0).any(axis=1) | (np.abs(W.sum(axis=1) - 1.0) > 1e-9))
        if bad.size:
            raise AssetError(
                f"lattice weights must be ≥ 0 and sum to 1 per vertex; {bad.size} rows do not "
                f"(first: {', '.join(str(int(b)) for b in bad[:6])})")
        arrays = [("vertices", V), ("tets", T), ("cell_bones", cb), ("weights", W)]
        if (self.mesh_vertices is None) != (self.mesh_cells is None):
            raise InputError("give both mesh_vertices and mesh_cells, or neither")
        if self.mesh_vertices is not None:
            MV = np.ascontiguousarray(as_points("mesh_vertices", self.mesh_vertices, (None, 3)))
            MC = np.asarray(self.mesh_cells).reshape(-1)
            if MC.dtype.kind not in "iu" or MC.shape != (MV.shape[0],):
                raise InputError(f"mesh_cells must be ({MV.shape[0]},) ints, got "
                                 f"{MC.dtype} {MC.shape}")
            MC = MC.astype(np.int64)
            if MC.size and (MC.min() < 0 or MC.max() >= T.shape[0]):
                raise AssetError(f"mesh_cells must be cell numbers 0..{T.shape[0] - 1}")
            arrays += [("mesh_vertices", MV), ("mesh_cells", MC)]
        if self.weights_from not in WEIGHT_SOURCES:
            raise InputError(f"weights_from must be one of {', '.join(WEIGHT_SOURCES)}, got "
                             f"{self.weights_from!r}")
        object.__setattr__(self, "smoothing", as_int("smoothing", self.smoothing, minimum=0))
        object.__setattr__(self, "max_influences",
                           as_int("max_influences", self.max_influences, minimum=1))
        if self.grid is not None:
            check_grid(self.grid, V, T)
        for name, arr in arrays:
            arr = arr.copy()                       # never freeze the caller's arrays
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "bone_names", tuple(str(n) for n in self.bone_names))

    # -- sizes -----------------------------------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_cells(self) -> int:
        return int(self.tets.shape[0])

    @property
    def n_bones(self) -> int:
        return len(self.bone_names)

    # -- derived geometry ------------------------------------------------------------------
    @cached_property
    def volumes(self) -> np.ndarray:
        """(T,) signed cell volumes, cubic metres (positive for every valid cell)."""
        return tet_volumes(self.vertices, self.tets)

    @cached_property
    def centroids(self) -> np.ndarray:
        """(T, 3) cell centroids, metres."""
        return self.vertices[self.tets].mean(axis=1)

    @cached_property
    def cell_size(self) -> float:
        """Typical cell size, metres: the grid spacing, or the median cell edge length."""
        if self.grid is not None:
            return float(self.grid.spacing)
        e = self.vertices[self.tets[:, [1, 2, 3, 2, 3, 3]]] - self.vertices[
            self.tets[:, [0, 0, 0, 1, 1, 2]]]
        return float(np.median(np.linalg.norm(e, axis=-1)))

    @cached_property
    def influences(self) -> tuple[np.ndarray, np.ndarray]:
        """Compact bone weights: ``joints (L, K)`` int and ``weights (L, K)`` float, the
        non-zero weights of each lattice vertex, largest first (padded with weight 0)."""
        return compact_weights(self.weights)

    def local_coordinates(self, skeleton: Skeleton) -> np.ndarray:
        """(L, K, 3) each lattice vertex in the rest frame of each of its bones
        (``W_rest[j]⁻¹ · x``), the paper's per-bone coordinates (§4.3.1).

        Bones blending then reads ``x' = Σ_k w_k · W_pose[j_k] · local[k]``, which equals
        :func:`vdanim.lattice.posed.skin_lattice` with ``blend="linear"``.
        """
        self.check_skeleton(skeleton)
        joints, _ = self.influences
        inv = np.linalg.inv(skeleton.rest_world)[joints]           # (L, K, 4, 4)
        xh = np.concatenate([self.vertices, np.ones((self.n_vertices, 1))], axis=1)
        return np.einsum("lkij,lj->lki", inv, xh)[..., :3]

    @cached_property
    def nodes(self) -> np.ndarray:
        """(L,) int: the lattice *node* of each lattice vertex. Copies of a cell
        (:func:`vdanim.lattice.skin_fit.separate_cells`) put several lattice vertices at one rest
        position; they are copies of one node and share its number. Without copies every
        vertex is its own node."""
        _, inv = np.unique(self.vertices, axis=0, return_inverse=True)
        return inv.reshape(-1).astype(np.int64)

    def unknowns(self, copies: str = "limbs", skeleton: Skeleton | None = None) -> np.ndarray:
        """(L,) int: which lattice vertices a DFFD solve moves as one unknown
        (:func:`vdanim.dffd.solve_dffd`, ``unknowns=``).

        Copies of a lattice vertex that are *joined* (one physical node shared by cells of
        one connected part of the mesh) are a single lattice vertex already, so they always
        move together and no connected mesh piece can tear. ``copies`` decides what happens
        to copies that are *split* (parts whose skins share no bone, e.g. a mannequin's
        thigh shell and the knee ball inside it):

        - ``"apart"`` — each lattice vertex is its own unknown: a move of one part never
          drags an overlapping part of another bone.
        - ``"limbs"`` (default) — copies at one node move as one when their cells' bones are
          the same or one is the nearest ancestor (among the bones that own cells) of the
          other, transitively: a move of the thigh drags the knee ball and shin inside its
          cells, but not the other leg. Needs ``skeleton``.
        - ``"together"`` — every copy of a node is one unknown: the DFFD of the lattice
          without copies (the paper's), so every mesh point in an affected cell follows,
          whatever part it belongs to.
        """
        if copies == "apart":
            return np.arange(self.n_vertices, dtype=np.int64)
        if copies == "together":
            return relabel(self.nodes)
        if copies != "limbs":
            raise InputError(f"unknown copies {copies!r}; choose one of {', '.join(COPIES)}")
        if skeleton is None:
            raise InputError("copies='limbs' needs the skeleton (its parents link the bones)")
        self.check_skeleton(skeleton)
        key = "unknowns:limbs:" + hashlib.blake2b(
            np.asarray(skeleton.parents, dtype=np.int64).tobytes(), digest_size=8).hexdigest()
        cached = self._cache.get(key)
        if cached is not None:
            return cached
        J = self.n_bones
        owns = np.zeros(J, dtype=bool)
        owns[self.cell_bones] = True
        anc = skinned_ancestor(np.asarray(skeleton.parents), owns)
        # graph on the L lattice vertices and the hubs (node, bone): a vertex joins the hub
        # of every bone of its cells; a hub joins the hub of its bone's ancestor at that node
        v = self.tets.ravel()
        hub_key = self.nodes[v] * J + np.repeat(self.cell_bones, 4)
        hubs, hub_of = np.unique(hub_key, return_inverse=True)
        hb = hubs % J
        a = anc[hb]
        cand = np.where(a >= 0, (hubs // J) * J + np.maximum(a, 0), -1)
        pos = np.clip(np.searchsorted(hubs, cand), 0, hubs.size - 1)
        linked = (a >= 0) & (hubs[pos] == cand)
        L = self.n_vertices
        ra = np.concatenate([v, L + np.flatnonzero(linked)])
        rb = np.concatenate([L + hub_of.reshape(-1), L + pos[linked]])
        n = L + hubs.size
        G = sp.coo_matrix((np.ones(ra.size), (ra, rb)), shape=(n, n))
        _, label = connected_components(G, directed=False)
        out = relabel(label[:L])
        out.setflags(write=False)
        self._cache[key] = out
        return out

    def check_skeleton(self, skeleton: Skeleton) -> None:
        """Raise :class:`InputError` unless ``skeleton`` has this lattice's bones."""
        if not isinstance(skeleton, Skeleton):
            raise InputError(f"expected a vdanim Skeleton, got {type(skeleton).__name__}")
        if tuple(skeleton.names) != self.bone_names:
            raise InputError(
                f"the lattice was built for a skeleton with {self.n_bones} joints "
                f"({', '.join(self.bone_names[:4])} …) but got one with {skeleton.n_joints} "
                f"({', '.join(skeleton.names[:4])} …); rebuild the lattice for this skeleton"
            )

    # -- binding ---------------------------------------------------------------------------
    def bind(self, points: np.ndarray, *, clamp: bool = False) -> Binding:
        """Barycentric binding of ``points`` (V, 3), cached on this lattice for the same
        points. The mesh the lattice was built around (``mesh_vertices``) is bound in its
        recorded cells (:func:`vdanim.lattice.binding.bind_in_cells`); other points are located
        (:func:`vdanim.lattice.binding.bind`; where cells are copied, a located point gets a cell's
        first copy)."""
        pts = as_points("points", points, (None, 3))
        clamp = as_flag("clamp", clamp)
        key = _binding_key(pts, clamp)
        cached = self._cache.get(key)
        if cached is None:
            if self.is_mesh(pts):
                assert self.mesh_cells is not None
                cached = bind_in_cells(self, pts, self.mesh_cells, clamp=clamp)
            else:
                cached = bind(self, pts, clamp=clamp)
            self._remember(key, cached)
        return cached

    def cache_binding(self, points: np.ndarray, binding: Binding, *,
                      clamp: bool = False) -> None:
        """Keep ``binding`` (computed elsewhere, e.g. while building the lattice) as what
        :meth:`bind` returns for ``points`` (V, 3) and ``clamp``."""
        pts = as_points("points", points, (None, 3))
        if binding.n_points != pts.shape[0] or binding.n_lattice != self.n_vertices:
            raise InputError(f"the binding is of {binding.n_points} points to {binding.n_lattice}"
                             f" lattice vertices; expected {pts.shape[0]} points to "
                             f"{self.n_vertices}")
        self._remember(_binding_key(pts, as_flag("clamp", clamp)), binding)

    def _remember(self, key: tuple, binding: Binding) -> None:
        old = [k for k in self._cache if isinstance(k, tuple)]            # bindings only
        if len(old) >= 8:
            for k in old:
                del self._cache[k]
        self._cache[key] = binding

    @cached_property
    def locator(self) -> TetLocator:
        """The general point locator of the cells (:class:`~vdanim.lattice.binding.TetLocator`),
        built on first use and kept."""
        return TetLocator(self.vertices, self.tets)

    def is_mesh(self, points: np.ndarray) -> bool:
        """True when ``points`` (V, 3) are exactly the mesh the lattice was built around."""
        mv = self.mesh_vertices
        return mv is not None and np.shape(points) == mv.shape and np.array_equal(points, mv)

    def replace(self, **changes: Any) -> Lattice:
        """This lattice with some fields replaced (a new, immutable lattice, checked as any
        other, with no cached bindings): ``vertices``, ``tets``, ``cell_bones``, ``weights``,
        ``bone_names``, ``grid``, ``smoothing``, ``max_influences``, ``mesh_vertices``,
        ``mesh_cells``, ``weights_from``."""
        kw = {name: getattr(self, name) for name in (
            "vertices", "tets", "cell_bones", "weights", "bone_names", "grid", "smoothing",
            "max_influences", "mesh_vertices", "mesh_cells", "weights_from")}
        kw.update(changes)
        return Lattice(**kw)

    # -- edits: each returns a new lattice --------------------------------------------------
    def moved(self, indices: np.ndarray, positions: np.ndarray) -> Lattice:
        """The lattice with vertices ``indices`` (N,) moved to ``positions`` (N, 3), metres.

        This edits the rest lattice (the paper's lattice tool); mesh bindings are recomputed
        against the new cells (:func:`vdanim.lattice.binding.bind_in_cells`: the mesh's
        vertices stay in their recorded cells; one the move leaves outside its cell goes to
        the cell that holds it where the lattice has no copies, and keeps its own cell,
        extrapolated, where it has: a copy there may belong to another part, and the mesh
        would tear). To move a
        lattice node, move all its copies (``np.flatnonzero(lat.nodes == lat.nodes[i])``);
        moving one copy separates it from the others. Raises :class:`DegenerateInputError`
        naming the cells that the move would flatten or turn inside out.
        """
        idx = _as_index_array("indices", indices, self.n_vertices)
        pos = as_points("positions", positions, (idx.shape[0], 3))
        V = self.vertices.copy()
        V[idx] = pos
        vol = tet_volumes(V, self.tets)
        bad = np.flatnonzero(vol <= tol.zero * max(self.cell_size, 1e-300) ** 3)
        if bad.size:
            raise DegenerateInputError(
                f"moving these lattice vertices would flatten or invert {bad.size} cells "
                f"(first: {', '.join(str(int(b)) for b in bad[:6])}); move them less far"
            )
        return self.replace(vertices=V, grid=None)

    def with_cell_bones(self, cells: np.ndarray, bone: int | str | np.ndarray,
                        skeleton: Skeleton | None = None) -> Lattice:
        """The lattice with ``cells`` (N,) reassigned to ``bone`` (a joint number or name, or
        (N,) numbers), vertex weights derived again from the cells (paper §4.3.1). On a
        lattice whose weights were fitted to a skin (or set explicitly) only the corners of
        ``cells`` are derived again; the other vertices keep their weights."""
        idx = _as_index_array("cells", cells, self.n_cells)
        if skeleton is not None:
            self.check_skeleton(skeleton)
        if isinstance(bone, str):
            if bone not in self.bone_names:
                raise InputError(f"no bone named {bone!r} in the lattice's skeleton")
            bone = self.bone_names.index(bone)
        b = as_int_array("bone", bone, ()) if np.ndim(bone) == 0 else \
            as_int_array("bone", bone, (idx.shape[0],))
        b = np.broadcast_to(b, idx.shape)
        if b.size and (b.min() < 0 or b.max() >= self.n_bones):
            raise InputError(f"bone must be a joint number 0..{self.n_bones - 1}")
        cb = self.cell_bones.copy()
        cb[idx] = b
        W = cell_weights(self.vertices, self.tets, cb, self.n_bones,
                         smoothing=self.smoothing, max_influences=self.max_influences)
        if self.weights_from != "cells":
            touched = np.unique(self.tets[idx])
            kept = self.weights.copy()
            kept[touched] = W[touched]
            W = kept
        return self.replace(cell_bones=cb, weights=W)

    def with_weights(self, weights: np.ndarray) -> Lattice:
        """The lattice with explicit vertex bone weights (L, J) (normalised per row)."""
        W = as_points("weights", weights, (self.n_vertices, self.n_bones))
        if np.any(W < 0):
            raise InputError("lattice vertex weights must be ≥ 0")
        return self.replace(weights=normalise_rows(W), weights_from="explicit")

    def refined(self, region: np.ndarray | tuple, rounds: int = 3) -> Lattice:
        """The lattice with the cells of ``region`` subdivided by longest-edge bisection.

        region: (T,) bool mask or (N,) cell numbers, or ``(centre (3,), radius)`` in metres
        (cells whose centroid lies within the ball). Each round bisects the longest edge of
        every cell still in the region; splitting an edge splits *every* cell around it, so
        the lattice stays conforming with no hanging vertices. For Kuhn cells, 3 rounds
        halve the cell size. New cells keep their parent's bone. Weights derived from the
        cells are derived again; weights fitted to a skin or set explicitly are interpolated
        at the new vertices (edge midpoints): the weight field is unchanged, and the posed
        mesh changes only where the weights differ along a split edge (by
        ¼ Σⱼ (W_aj − W_bj) Mⱼ (x_b − x_a) at its midpoint; none for a rigid motion). The
        mesh's vertices move to the child of their cell that holds them.
        """
        return self.refined_with_origin(region, rounds)[0]

    def refined_with_origin(self, region: np.ndarray | tuple, rounds: int = 3
                            ) -> tuple[Lattice, np.ndarray]:
        """:meth:`refined`, and ``origin (T′,)`` int: the cell of this lattice each cell of
        the refined one comes from."""
        mask = self._region_mask(region)
        rounds = as_int("rounds", rounds, minimum=1)
        if not mask.any():
            raise DegenerateInputError("the region to refine holds no cells (a ball holds the "
                                       "cells whose centroid lies within it)")
        V, T, cb = self.vertices, self.tets, self.cell_bones
        interpolate = self.weights_from != "cells"
        Wi = self.weights if interpolate else None
        marked = mask.copy()
        origin = np.arange(self.n_cells)
        for _ in range(int(rounds)):
            V, T, cb, parent, Wi = bisect_marked(V, T, cb, marked, Wi)
            marked = marked[parent]
            origin = origin[parent]
        if interpolate:
            assert Wi is not None
            W = keep_largest(Wi, self.max_influences)
        else:
            W = cell_weights(V, T, cb, self.n_bones, smoothing=self.smoothing,
                             max_influences=self.max_influences)
        mc = None
        if self.mesh_cells is not None:
            mc = locate_in_children(V, T, origin, self.mesh_vertices, self.mesh_cells)
        return self.replace(vertices=V, tets=T, cell_bones=cb, weights=W, grid=None,
                            mesh_cells=mc), origin

    def _region_mask(self, region: np.ndarray | tuple) -> np.ndarray:
        if isinstance(region, tuple) and len(region) == 2 and np.ndim(region[1]) == 0:
            centre = as_points("region centre", region[0], (3,))
            try:
                radius = as_number("region radius", region[1], positive=True)
            except InputError:
                raise InputError(f"region radius must be > 0 metres, got {region[1]!r}") \
                    from None
            return np.linalg.norm(self.centroids - centre, axis=1) <= radius
        arr = np.asarray(region)
        if arr.dtype == bool:
            if arr.shape != (self.n_cells,):
                raise InputError(f"region mask must have shape ({self.n_cells},), got {arr.shape}")
            return arr.copy()
        mask = np.zeros(self.n_cells, dtype=bool)
        mask[_as_index_array("region cells", arr, self.n_cells)] = True
        return mask


def _binding_key(points: np.ndarray, clamp: bool) -> tuple:
    return (hashlib.blake2b(np.ascontiguousarray(points).tobytes(), digest_size=16).digest(),
            points.shape[0], bool(clamp))


def _as_index_array(name: str, idx: Any, n: int) -> np.ndarray:
    arr = np.asarray(idx)
    if arr.dtype.kind not in "iu":
        if arr.size == 0:
            arr = arr.astype(np.int64)
        else:
            raise InputError(f"{name} must be integers, got {arr.dtype}")
    arr = arr.astype(np.int64).reshape(-1)
    if arr.size and (arr.min() < 0 or arr.max() >= n):
        raise InputError(f"{name} must lie in 0..{n - 1}")
    return arr
