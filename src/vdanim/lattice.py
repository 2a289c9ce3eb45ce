"""``Lattice``: the tetrahedral cells that enclose a character's mesh and carry it with the
skeleton (paper §4.3.1), built, edited, posed and saved.

Array forms (glossary in :mod:`vdanim`):

- ``vertices`` (L, 3) float64: lattice vertex rest positions, world, metres.
- ``tets`` (T, 4) int64: cells, indices into ``vertices``, positively oriented.
- ``cell_bones`` (T,) int64: the one bone (joint number) each cell is associated with.
- ``weights`` (L, J) float64: bone weights of every lattice vertex, rows sum to 1; their
  compact form ``influences`` is ``joints (L, K)`` int and ``weights (L, K)`` float.
- ``mesh_vertices`` (V, 3) float64 and ``mesh_cells`` (V,) int64, optional: the mesh the
  lattice was built around and the cell each of its vertices is associated with.

The default lattice is a **sparse Kuhn/Freudenthal grid**: the cubes of a regular grid that
the mesh's surface touches, dilated by whole cubes and with the enclosed interior filled, each
cube split into the 6 tetrahedra of the Kuhn subdivision (Kuhn 1960; Freudenthal 1942). That
works on any triangle soup (the bundled mannequin is 29 intersecting pieces), the cells are
conforming, and a point is located in O(1) (:mod:`vdanim.binding`). See docs/lattice.md.

When the mesh comes with an artist's skin, the default lattice is made to follow it
(:mod:`vdanim.lattice_skin`): cells are copied where they hold independently skinned parts
(the legs, a mannequin's interpenetrating shells), the lattice vertex weights are fitted to
the skin, and cells are refined where a first-order error estimate says the coarse lattice
cannot follow (fingers). Each cell still belongs to one bone, the mesh is still carried by
barycentric coordinates, and the lattice keeps the cell of every vertex of the mesh it was
built around (``mesh_cells``), since copies of a cell overlap.

A lattice is immutable: its edits (:meth:`Lattice.moved`, :meth:`Lattice.with_cell_bones`,
:meth:`Lattice.refined`) return a new lattice, so bindings cached on it stay valid.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp
from scipy import ndimage
from scipy.spatial import cKDTree

from vdanim.atomic import atomic_write_bytes
from vdanim.errors import (
    AssetError,
    DegenerateInputError,
    InputError,
    as_flag,
    as_int,
    as_number,
    as_points,
)
from vdanim.rotations import matrix_to_quat, quat_to_matrix
from vdanim.skinning import dual_quaternion_blend, linear_blend
from vdanim.tolerances import tol

if TYPE_CHECKING:
    from vdanim.binding import Binding
    from vdanim.pose import Pose
    from vdanim.skeleton import Skeleton

__all__ = [
    "Lattice",
    "GridInfo",
    "build_lattice",
    "lattice_from_tetrahedra",
    "lattice_from_file",
    "cell_weights",
    "split_unrelated_bones",
    "skin_lattice",
    "lattice_rotations",
    "character_lattice",
    "posed_vertices",
    "load_lattice",
    "DEFAULT_RESOLUTION",
    "DEFAULT_REFINE_ERROR",
    "DEFAULT_MAX_CELLS",
    "WEIGHT_SOURCES",
    "BLENDS",
    "COPIES",
]

#: cubes along the longest side of the mesh's bounding box (default lattice resolution)
DEFAULT_RESOLUTION = 16
#: whole cubes of margin added around the surface cubes
DEFAULT_DILATION = 1
#: bones kept per lattice vertex after blending and smoothing
DEFAULT_MAX_INFLUENCES = 4
#: adaptive refinement (meshes with a skin): refine the cells of mesh vertices whose
#: first-order error estimate exceeds this fraction of the mesh's size per radian of joint
#: rotation (see :func:`vdanim.lattice_skin.skin_error`)
DEFAULT_REFINE_ERROR = 0.03
#: adaptive refinement stops before the lattice would have more cells than this
DEFAULT_MAX_CELLS = 6000
#: adaptive refinement halves a cell at most this many times
MAX_REFINE_LEVELS = 3
#: where lattice vertex weights come from: the cells that share the vertex (the paper's
#: volume fractions), a fit to the artist's skin, or explicit ``with_weights``
WEIGHT_SOURCES = ("cells", "skin", "explicit")
#: the blends that pose lattice vertices
BLENDS = ("linear", "dual_quaternion")
#: how a DFFD solve treats the copies of a lattice node (:meth:`Lattice.unknowns`)
COPIES = ("limbs", "apart", "together")
#: a dense occupancy grid larger than this (voxels) is refused: ask for a coarser resolution
MAX_GRID_VOXELS = 64_000_000
LATTICE_FORMAT = "vdanim-lattice"
LATTICE_VERSION = 2

# --- Kuhn / Freudenthal subdivision of the unit cube ----------------------------------------
# One tetrahedron per permutation π of the axes: corners 0, e_π1, e_π1 + e_π2, (1, 1, 1)
# (Kuhn 1960, "Some combinatorial lemmas in topology"; Freudenthal 1942). All cubes use the
# same split, so neighbouring cubes share their faces' triangulation: the lattice conforms.
# The orientation det[e_π1, e_π2, e_π3] = sign(π); odd permutations swap their last two
# corners so every stored tetrahedron has positive volume.
KUHN_PERMUTATIONS = np.array(
    [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]], dtype=np.int64
)
_PARITY_ODD = np.array([False, True, True, False, False, True])


def _kuhn_corner_offsets() -> np.ndarray:
    """(6, 4, 3) int corner offsets of the 6 Kuhn tetrahedra in stored (oriented) order."""
    out = np.zeros((6, 4, 3), dtype=np.int64)
    eye = np.eye(3, dtype=np.int64)
    for k, perm in enumerate(KUHN_PERMUTATIONS):
        c1 = eye[perm[0]]
        c2 = c1 + eye[perm[1]]
        corners = [np.zeros(3, np.int64), c1, c2, np.ones(3, np.int64)]
        if _PARITY_ODD[k]:
            corners[2], corners[3] = corners[3], corners[2]
        out[k] = corners
    return out


KUHN_CORNERS = _kuhn_corner_offsets()


@dataclass(frozen=True, eq=False)
class GridInfo:
    """Where a grid lattice's cubes are, for O(1) point location.

    origin: (3,) world position of grid corner (0, 0, 0), metres. spacing: cube edge, metres.
    shape: (3,) number of cubes along x, y, z. cubes: (C, 3) int grid coordinates of the
    occupied cubes; cube c holds cells ``6c … 6c + 5`` in :data:`KUHN_PERMUTATIONS` order
    (the first copy of each, when cells are copied: further copies come after ``6C``).
    """

    origin: np.ndarray
    spacing: float
    shape: np.ndarray
    cubes: np.ndarray

    @cached_property
    def cube_lookup(self) -> np.ndarray:
        """Dense (nx, ny, nz) int array: cube number at each grid position, −1 if empty."""
        lookup = np.full(tuple(int(s) for s in self.shape), -1, dtype=np.int64)
        lookup[tuple(self.cubes.T)] = np.arange(self.cubes.shape[0])
        return lookup

    def to_dict(self) -> dict[str, Any]:
        return {"origin": self.origin.tolist(), "spacing": float(self.spacing),
                "shape": self.shape.tolist()}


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
        T = np.ascontiguousarray(_as_int_array("lattice tets", self.tets, (None, 4)))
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
        cb = np.ascontiguousarray(_as_int_array("cell_bones", self.cell_bones, (T.shape[0],)))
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
            _check_grid(self.grid, V, T)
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
        :func:`skin_lattice` with ``blend="linear"``.
        """
        self.check_skeleton(skeleton)
        joints, _ = self.influences
        inv = np.linalg.inv(skeleton.rest_world)[joints]           # (L, K, 4, 4)
        xh = np.concatenate([self.vertices, np.ones((self.n_vertices, 1))], axis=1)
        return np.einsum("lkij,lj->lki", inv, xh)[..., :3]

    @cached_property
    def nodes(self) -> np.ndarray:
        """(L,) int: the lattice *node* of each lattice vertex. Copies of a cell
        (:func:`vdanim.lattice_skin.separate_cells`) put several lattice vertices at one rest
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
            return _relabel(self.nodes)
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
        from scipy.sparse.csgraph import connected_components

        from vdanim.lattice_skin import _skinned_ancestor

        J = self.n_bones
        owns = np.zeros(J, dtype=bool)
        owns[self.cell_bones] = True
        anc = _skinned_ancestor(np.asarray(skeleton.parents), owns)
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
        out = _relabel(label[:L])
        out.setflags(write=False)
        self._cache[key] = out
        return out

    def check_skeleton(self, skeleton: Skeleton) -> None:
        """Raise :class:`InputError` unless ``skeleton`` has this lattice's bones."""
        from vdanim.skeleton import Skeleton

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
        recorded cells (:func:`vdanim.binding.bind_in_cells`); other points are located
        (:func:`vdanim.binding.bind`; where cells are copied, a located point gets a cell's
        first copy)."""
        from vdanim.binding import bind, bind_in_cells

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

    def _remember(self, key: tuple, binding: Binding) -> None:
        old = [k for k in self._cache if isinstance(k, tuple)]            # bindings only
        if len(old) >= 8:
            for k in old:
                del self._cache[k]
        self._cache[key] = binding

    def is_mesh(self, points: np.ndarray) -> bool:
        """True when ``points`` (V, 3) are exactly the mesh the lattice was built around."""
        mv = self.mesh_vertices
        return mv is not None and np.shape(points) == mv.shape and np.array_equal(points, mv)

    def _like(self, **changes: Any) -> Lattice:
        """This lattice with some fields replaced (a new, immutable lattice)."""
        kw = {name: getattr(self, name) for name in (
            "vertices", "tets", "cell_bones", "weights", "bone_names", "grid", "smoothing",
            "max_influences", "mesh_vertices", "mesh_cells", "weights_from")}
        kw.update(changes)
        return Lattice(**kw)

    # -- edits: each returns a new lattice --------------------------------------------------
    def moved(self, indices: np.ndarray, positions: np.ndarray) -> Lattice:
        """The lattice with vertices ``indices`` (N,) moved to ``positions`` (N, 3), metres.

        This edits the rest lattice (the paper's lattice tool); mesh bindings are recomputed
        against the new cells (:func:`vdanim.binding.bind_in_cells`: the mesh's vertices stay
        in their recorded cells; one the move leaves outside its cell goes to the cell that
        holds it where the lattice has no copies, and keeps its own cell, extrapolated, where
        it has: a copy there may belong to another part, and the mesh would tear). To move a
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
        return self._like(vertices=V, grid=None)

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
        b = _as_int_array("bone", bone, ()) if np.ndim(bone) == 0 else \
            _as_int_array("bone", bone, (idx.shape[0],))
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
        return self._like(cell_bones=cb, weights=W)

    def with_weights(self, weights: np.ndarray) -> Lattice:
        """The lattice with explicit vertex bone weights (L, J) (normalised per row)."""
        W = as_points("weights", weights, (self.n_vertices, self.n_bones))
        if np.any(W < 0):
            raise InputError("lattice vertex weights must be ≥ 0")
        return self._like(weights=_normalise_rows(W), weights_from="explicit")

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
        return self._refine(self._region_mask(region), rounds)[0]

    def _refine(self, mask: np.ndarray, rounds: int) -> tuple[Lattice, np.ndarray]:
        """:meth:`refined` of the cells of ``mask``; also the parent of each new cell."""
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
            V, T, cb, parent, Wi = _bisect_marked(V, T, cb, marked, Wi)
            marked = marked[parent]
            origin = origin[parent]
        if interpolate:
            assert Wi is not None
            W = _keep_largest(Wi, self.max_influences)
        else:
            W = cell_weights(V, T, cb, self.n_bones, smoothing=self.smoothing,
                             max_influences=self.max_influences)
        mc = None
        if self.mesh_cells is not None:
            from vdanim.binding import locate_in_children

            mc = locate_in_children(V, T, origin, self.mesh_vertices, self.mesh_cells)
        return self._like(vertices=V, tets=T, cell_bones=cb, weights=W, grid=None,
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

    # -- files -----------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write the lattice to ``path`` (.npz) atomically (temp file + ``os.replace``)."""
        header = {
            "format": LATTICE_FORMAT, "version": LATTICE_VERSION,
            "bone_names": list(self.bone_names), "smoothing": int(self.smoothing),
            "max_influences": int(self.max_influences),
            "grid": None if self.grid is None else self.grid.to_dict(),
            "weights_from": self.weights_from,
        }
        arrays = {"vertices": self.vertices, "tets": self.tets, "cell_bones": self.cell_bones,
                  "weights": self.weights}
        if self.grid is not None:
            arrays["grid_cubes"] = self.grid.cubes
        if self.mesh_cells is not None:
            arrays["mesh_vertices"] = self.mesh_vertices
            arrays["mesh_cells"] = self.mesh_cells
        buf = io.BytesIO()
        np.savez_compressed(buf, header=np.array(json.dumps(header)), **arrays)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        return atomic_write_bytes(path, buf.getvalue())


def load_lattice(path: str | os.PathLike) -> Lattice:
    """Read a lattice written by :meth:`Lattice.save`; :class:`AssetError` names what is wrong
    (not a lattice, truncated or corrupt, a newer version, a missing or malformed field)."""
    import zipfile
    import zlib

    try:
        path = Path(path)
    except TypeError:
        raise InputError(f"path must be a file name, got {type(path).__name__}") from None
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):
                raise AssetError(f"{path} is a single .npy array, not a lattice file")
            arrays = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise InputError(f"no lattice file at {path}") from None
    except AssetError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        raise AssetError(f"{path} is not a lattice file, or it is truncated or corrupt "
                         f"({type(exc).__name__}: {exc})") from None
    try:
        header = json.loads(str(arrays.pop("header")))
    except (KeyError, json.JSONDecodeError):
        raise AssetError(f"{path} has no valid lattice header") from None
    if not isinstance(header, dict):
        raise AssetError(f"{path} has no valid lattice header (not a JSON object)")
    if header.get("format") != LATTICE_FORMAT:
        raise AssetError(f"{path} is not a vdanim lattice (format {header.get('format')!r})")
    version = header.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise AssetError(f"{path}: the lattice version must be a whole number ≥ 1, got "
                         f"{version!r}")
    if version > LATTICE_VERSION:
        raise AssetError(f"{path} is lattice version {version}; this vdanim reads "
                         f"up to {LATTICE_VERSION}: upgrade vdanim")
    for name in ("vertices", "tets", "cell_bones", "weights"):
        if name not in arrays:
            raise AssetError(f"{path} is missing the lattice field {name!r}")
    names = header.get("bone_names")
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise AssetError(f"{path}: the header's bone_names must be a list of joint names")
    for name, default in (("smoothing", 0), ("max_influences", DEFAULT_MAX_INFLUENCES)):
        value = header.get(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise AssetError(f"{path}: the header's {name} must be a whole number, got "
                             f"{value!r}")
    weights_from = header.get("weights_from", "cells")
    if weights_from not in WEIGHT_SOURCES:
        raise AssetError(f"{path}: the header's weights_from must be one of "
                         f"{', '.join(WEIGHT_SOURCES)}, got {weights_from!r}")
    grid = None
    if header.get("grid") is not None:
        g = header["grid"]
        if "grid_cubes" not in arrays:
            raise AssetError(f"{path} has a grid but no grid_cubes")
        try:
            grid = GridInfo(np.asarray(g["origin"], dtype=np.float64),
                            float(g["spacing"]), np.asarray(g["shape"], dtype=np.int64),
                            _as_int_array("grid_cubes", arrays["grid_cubes"], (None, 3)))
        except (KeyError, TypeError, ValueError) as exc:
            raise AssetError(f"{path}: the header's grid must have origin, spacing and shape "
                             f"({type(exc).__name__}: {exc})") from None
    if ("mesh_vertices" in arrays) != ("mesh_cells" in arrays):
        raise AssetError(f"{path} has one of mesh_vertices and mesh_cells but not the other")
    try:
        return Lattice(arrays["vertices"], arrays["tets"], arrays["cell_bones"],
                       arrays["weights"], tuple(names), grid, header.get("smoothing", 0),
                       header.get("max_influences", DEFAULT_MAX_INFLUENCES),
                       arrays.get("mesh_vertices"), arrays.get("mesh_cells"), weights_from)
    except (InputError, AssetError, DegenerateInputError) as exc:
        raise AssetError(f"{path} holds an invalid lattice: {exc}") from None


# --- construction ---------------------------------------------------------------------------
def build_lattice(
    vertices: np.ndarray,
    skeleton: Skeleton,
    *,
    faces: np.ndarray | None = None,
    skin_joints: np.ndarray | None = None,
    skin_weights: np.ndarray | None = None,
    resolution: int = DEFAULT_RESOLUTION,
    cell_size: float | None = None,
    dilation: int = DEFAULT_DILATION,
    fill: bool = True,
    cell_bones: str = "auto",
    smoothing: int = 0,
    max_influences: int = DEFAULT_MAX_INFLUENCES,
    weights: str = "auto",
    separate: str = "auto",
    refine_error: float | None = DEFAULT_REFINE_ERROR,
    max_cells: int = DEFAULT_MAX_CELLS,
    refine_boundaries: int = 0,
    split_unrelated: bool = False,
) -> Lattice:
    """Build a sparse Kuhn-grid lattice that encloses every mesh vertex.

    vertices: (V, 3) mesh rest positions, metres. faces: (F, 3) int triangles, optional;
    with faces the whole surface is voxelised (big triangles are sampled at spacing ≤ h/2),
    without them only the vertices are. resolution: cubes along the longest side of the
    bounding box, unless ``cell_size`` (metres) is given. dilation: whole cubes of margin
    (26-neighbourhood) around the surface cubes. fill: also fill the cubes the surface
    encloses (6-connected flood from outside), so the lattice is solid.

    cell_bones: ``"skin"`` — the dominant bone of the mesh vertices inside the cell (summed
    skin weights; empty cells take the nearest mesh vertex's), needs ``skin_joints`` and
    ``skin_weights`` (V, K); ``"nearest"`` — the nearest bone segment to the cell centroid;
    ``"auto"`` — ``"skin"`` when skin arrays are given, else ``"nearest"``.
    smoothing, max_influences: see :func:`cell_weights`.

    With an artist's skin (``skin_joints``/``skin_weights``) the lattice is made to follow it
    (:mod:`vdanim.lattice_skin`, docs/lattice.md):

    weights: ``"skin"`` — lattice vertex weights fitted so that the lattice reproduces the
    skin's linear blend skinning at the mesh vertices (to first order in the joint
    rotations), the volume fractions of §4.3.1 where no mesh vertex sees a vertex;
    ``"cells"`` — the volume fractions everywhere (the paper's rule); ``"auto"`` (default) —
    ``"skin"`` when there is a skin. The cells keep their one bone each either way.
    separate: ``"skin"`` — copy a cell once per fragment of the mesh inside it whose skin
    shares no bone with the rest (the legs, interpenetrating rigid shells), copies joined
    again wherever their skins share a bone or a mesh edge crosses
    (:func:`vdanim.lattice_skin.separate_cells`); ``"limbs"`` — the same but a bone and its
    nearest skinned ancestor also stay joined (a limb's lattice stays continuous across its
    joints); ``"none"``; ``"auto"`` (default) — ``"skin"`` when the weights are fitted.
    (``weights="cells"`` with an explicit ``separate`` gives copies with volume fractions.)
    refine_error: refine (3 rounds of longest-edge bisection, i.e. halve) the cells of mesh
    vertices whose first-order error estimate (:func:`vdanim.lattice_skin.skin_error`)
    exceeds this fraction of the mesh's size per radian of joint rotation, and again (up to
    :data:`MAX_REFINE_LEVELS` halvings) those whose estimate exceeds 2, 4 … times it, as
    long as the lattice stays within ``max_cells`` cells (the worst vertices first); ``None``
    turns it off. Only when the lattice follows the skin (fitted weights or copies).

    refine_boundaries: halve this many times the cells where bones meet (cells holding mesh
    vertices whose corners blend several bones), each halving 3 rounds of longest-edge
    bisection (:meth:`Lattice.refined`), then derive their bones and the weights again. It
    narrows the band where bones blend (closer to a rigid or sharply skinned asset) at the
    cost of more cells and of the O(1) grid location (the general locator is used).
    split_unrelated: give a lattice vertex one copy per group of its cells whose bones are
    joined by parent–child links among them (:func:`split_unrelated_bones`), so limbs that
    touch at rest (the legs of a T-pose, neighbouring fingers) do not drag each other.
    """
    from vdanim.skeleton import Skeleton

    V = as_points("vertices", vertices, (None, 3))
    if V.shape[0] == 0:
        raise DegenerateInputError("cannot build a lattice around a mesh with no vertices")
    if not isinstance(skeleton, Skeleton):
        raise InputError(f"skeleton must be a vdanim Skeleton, got {type(skeleton).__name__}")
    dilation = as_int("dilation", dilation, minimum=0)
    smoothing = as_int("smoothing", smoothing, minimum=0)
    max_influences = as_int("max_influences", max_influences, minimum=1)
    max_cells = as_int("max_cells", max_cells, minimum=1)
    refine_boundaries = as_int("refine_boundaries", refine_boundaries, minimum=0)
    fill = as_flag("fill", fill)
    split_unrelated = as_flag("split_unrelated", split_unrelated)
    F = None if faces is None else _as_faces(faces, V.shape[0])
    skin_joints, skin_weights = _check_skin(skin_joints, skin_weights, V.shape[0],
                                            skeleton.n_joints)
    lo, hi = V.min(axis=0), V.max(axis=0)
    extent = float((hi - lo).max())
    if cell_size is None:
        resolution = as_int("resolution", resolution, minimum=1)
        if extent <= tol.zero:
            raise DegenerateInputError(
                "the mesh has zero extent; give cell_size (metres) to build a lattice")
        h = extent / resolution
    else:
        try:
            h = as_number("cell_size", cell_size, positive=True)
        except InputError:
            raise InputError(f"cell_size must be a positive length in metres, got "
                             f"{cell_size!r}") from None
    pad = dilation + 1
    origin = lo - pad * h
    shape = np.floor((hi - origin) / h).astype(np.int64) + pad + 1
    if float(np.prod(shape.astype(np.float64))) > MAX_GRID_VOXELS:
        raise InputError(
            f"a cell size of {h:.4g} m needs a {shape.tolist()} grid "
            f"(> {MAX_GRID_VOXELS} cubes); choose a coarser resolution")

    occ = np.zeros(tuple(shape), dtype=bool)
    samples = V if F is None else np.concatenate([V, _surface_samples(V, F, h / 2.0)])
    ijk = np.clip(np.floor((samples - origin) / h).astype(np.int64), 0, shape - 1)
    occ[tuple(ijk.T)] = True
    if dilation:
        occ = ndimage.binary_dilation(occ, structure=np.ones((3, 3, 3), bool),
                                      iterations=int(dilation))
    if fill:
        occ = ndimage.binary_fill_holes(occ)
    cubes = np.argwhere(occ).astype(np.int64)
    grid = GridInfo(origin, h, shape, cubes)
    L, T = _kuhn_cells(cubes, shape)
    Lpos = origin + L * h

    have_skin = skin_joints is not None and skin_weights is not None
    wmode = _resolve_weights(weights, have_skin)
    smode = _resolve_separate(separate, wmode, have_skin)
    if refine_error is not None:
        try:
            refine_error = as_number("refine_error", refine_error, positive=True)
        except InputError:
            raise InputError(f"refine_error must be > 0 (or None to turn it off), got "
                             f"{refine_error!r}") from None
    lat_bones = _assign_cell_bones(
        Lpos, T, skeleton, V, skin_joints, skin_weights, cell_bones, grid=grid)
    W = cell_weights(Lpos, T, lat_bones, skeleton.n_joints, smoothing=smoothing,
                     max_influences=max_influences)
    if split_unrelated:
        Lpos, T = split_unrelated_bones(Lpos, T, lat_bones, skeleton.parents)
        W = cell_weights(Lpos, T, lat_bones, skeleton.n_joints, smoothing=smoothing,
                         max_influences=max_influences)
    lat = Lattice(Lpos, T, lat_bones, W, tuple(skeleton.names), grid, int(smoothing),
                  int(max_influences))
    for _ in range(int(refine_boundaries)):
        from vdanim.binding import bind

        occupied = np.zeros(lat.n_cells, dtype=bool)
        occupied[bind(lat, V).cells] = True
        mixed = occupied & (lat.weights[lat.tets].max(axis=2) < 1.0 - 1e-12).any(axis=1)
        if not mixed.any():
            break
        lat = _refine_and_assign(lat, mixed, skeleton, V, skin_joints, skin_weights,
                                 cell_bones)
    if wmode == "cells" and smode == "none":
        return lat
    assert skin_joints is not None and skin_weights is not None
    return _follow_skin(lat, skeleton, V, F, np.asarray(skin_joints, dtype=np.int64),
                        as_points("skin_weights", skin_weights, (V.shape[0], None)),
                        smode, wmode == "skin", refine_error, int(max_cells), cell_bones,
                        extent)


def _check_skin(skin_joints: Any, skin_weights: Any, n_vertices: int, n_joints: int
                ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The skin arrays ``joints (V, K)`` int and ``weights (V, K)`` checked (both or neither;
    joints in range; weights finite, ≥ 0, every row with some weight), or (None, None)."""
    if skin_joints is None and skin_weights is None:
        return None, None
    if skin_joints is None or skin_weights is None:
        raise InputError("give both skin_joints and skin_weights, or neither")
    sj = _as_int_array("skin_joints", skin_joints, (n_vertices, None))
    sw = as_points("skin_weights", skin_weights, (n_vertices, None))
    if sj.shape != sw.shape:
        raise InputError(f"skin_joints {sj.shape} and skin_weights {sw.shape} must match")
    if sj.size and (sj.min() < 0 or sj.max() >= n_joints):
        raise InputError(f"skin_joints must be joint numbers 0..{n_joints - 1}")
    if np.any(sw < 0):
        raise InputError("skin_weights must be ≥ 0")
    zero = np.flatnonzero(sw.sum(axis=1) <= 0)
    if zero.size:
        raise DegenerateInputError(
            f"{zero.size} mesh vertices have no skin weight (first: "
            f"{', '.join(str(int(v)) for v in zero[:6])}); fix the skin, or build without it")
    return sj, sw


def _resolve_weights(weights: str, have_skin: bool) -> str:
    if weights not in ("auto", "skin", "cells"):
        raise InputError(f"unknown weights {weights!r}; choose 'auto', 'skin' or 'cells'")
    if weights == "skin" and not have_skin:
        raise InputError("weights='skin' needs skin_joints and skin_weights; use 'cells' for a "
                         "mesh without a skin")
    return "skin" if weights == "skin" or (weights == "auto" and have_skin) else "cells"


def _resolve_separate(separate: str, wmode: str, have_skin: bool) -> str:
    from vdanim.lattice_skin import SEPARATE_MODES

    if separate not in ("auto", "none") + SEPARATE_MODES:
        raise InputError(f"unknown separate {separate!r}; choose 'auto', 'none' or one of "
                         f"{', '.join(SEPARATE_MODES)}")
    if separate == "auto":
        return "skin" if wmode == "skin" else "none"
    if separate != "none" and not have_skin:
        raise InputError(f"separate={separate!r} needs the skin (skin_joints and skin_weights)")
    return separate


def _refine_and_assign(lat: Lattice, mask: np.ndarray, skeleton: Skeleton, mesh: np.ndarray,
                       skin_joints: np.ndarray | None, skin_weights: np.ndarray | None,
                       rule: str) -> Lattice:
    """``lat`` with the cells of ``mask`` halved, bones and cell weights derived again (a
    child of a cell that held no mesh vertex keeps its parent's bone)."""
    fine, origin = lat._refine(mask, 3)
    known = fine.mesh_cells if fine.is_mesh(mesh) else None
    keep = None
    if known is not None and lat.mesh_cells is not None:
        held = np.zeros(lat.n_cells, dtype=bool)
        held[lat.mesh_cells] = True
        keep = ~held[origin]
    cb = _assign_cell_bones(fine.vertices, fine.tets, skeleton, mesh, skin_joints,
                            skin_weights, rule, locator=lambda: _general_locator(fine),
                            mesh_cells=known, keep=None if keep is None else
                            (keep, fine.cell_bones))
    W = cell_weights(fine.vertices, fine.tets, cb, skeleton.n_joints, smoothing=lat.smoothing,
                     max_influences=lat.max_influences)
    return fine._like(cell_bones=cb, weights=W)


def _general_locator(lat: Lattice) -> Any:
    from vdanim.binding import lattice_locator

    return lattice_locator(lat)


def _fit_to_skin(base: Lattice, skeleton: Skeleton, mesh: np.ndarray, edges: np.ndarray,
                 sj: np.ndarray, sw: np.ndarray, skin: sp.spmatrix, separate: str,
                 fit: bool = True) -> Lattice:
    """``base`` (weights from its cells; it records the mesh's cells) with cells copied per
    ``separate`` and weights fitted to the skin (``fit``; else the cells' volume fractions)."""
    from vdanim.binding import Binding
    from vdanim.lattice_skin import fit_skin_weights, separate_cells

    b = base.bind(mesh)
    if separate == "none":
        Lp, T, cb, mc = base.vertices, base.tets, base.cell_bones, b.cells
    else:
        Lp, T, cb, _, mc = separate_cells(
            base.vertices, base.tets, base.cell_bones, b.cells, sj, sw, edges=edges,
            parents=skeleton.parents, mode=separate)
    J = skeleton.n_joints
    W0 = cell_weights(Lp, T, cb, J, smoothing=base.smoothing,
                      max_influences=base.max_influences)
    # a copy has its original's corner order and geometry: the barycentric coordinates stay
    W = W0 if not fit else fit_skin_weights(
        Lp, T, W0, mc, b.bary, mesh, skin, skeleton, max_influences=base.max_influences,
        cell_size=base.cell_size)
    lat = Lattice(Lp, T, cb, W, base.bone_names, base.grid, base.smoothing, base.max_influences,
                  mesh, mc, "skin" if fit else "cells")
    lat._remember(_binding_key(lat.mesh_vertices, False),
                  Binding(mc, b.bary, T[mc], lat.n_vertices, b.clamped))
    return lat


def _follow_skin(base: Lattice, skeleton: Skeleton, mesh: np.ndarray, faces: np.ndarray | None,
                 sj: np.ndarray, sw: np.ndarray, separate: str, fit: bool,
                 refine_error: float | None, max_cells: int, rule: str, extent: float
                 ) -> Lattice:
    """The skin-following lattice: copies, fitted weights, adaptive refinement (see
    :func:`build_lattice`)."""
    from vdanim.lattice_skin import mesh_edges, skin_error, skin_matrix

    skin = skin_matrix(sj, sw, skeleton.n_joints)
    edges = mesh_edges(faces)
    # the base lattice records the mesh's cells, so refinement carries them to the children
    # (no point location on the refined lattices)
    cells = base.bind(mesh).cells
    base = base._like(mesh_vertices=mesh, mesh_cells=cells)
    lat = _fit_to_skin(base, skeleton, mesh, edges, sj, sw, skin, separate, fit)
    if refine_error is None:
        return lat
    # One estimate, then up to MAX_REFINE_LEVELS nested halvings: level k halves (again) the
    # cells holding vertices whose estimate exceeds threshold · 2^k (the first-order error of
    # an unresolved weight change shrinks about in proportion to the cell size).
    threshold = float(refine_error) * extent
    b = lat.bind(mesh)
    err = skin_error(lat.vertices, lat.weights, b.bary, b.corners, mesh, skin, skeleton)
    extra = lat.n_cells - base.n_cells                              # copies, roughly kept
    refined = False
    for level in range(MAX_REFINE_LEVELS):
        hot = np.flatnonzero(err > threshold * 2.0 ** level)
        hot = hot[np.argsort(-err[hot], kind="stable")]             # worst first
        accepted = None
        while hot.size:
            assert base.mesh_cells is not None
            mask = np.zeros(base.n_cells, dtype=bool)
            mask[base.mesh_cells[hot]] = True
            fine = _refine_and_assign(base, mask, skeleton, mesh, sj, sw, rule)
            if fine.n_cells + extra <= max_cells:
                accepted = fine
                break
            hot = hot[:hot.size // 2]                               # the worst half
        if accepted is None:
            break
        base, refined = accepted, True
    if refined:
        lat = _fit_to_skin(base, skeleton, mesh, edges, sj, sw, skin, separate, fit)
    return lat


def lattice_from_tetrahedra(
    nodes: np.ndarray,
    tets: np.ndarray,
    skeleton: Skeleton,
    *,
    cell_bones: np.ndarray | str = "auto",
    vertices: np.ndarray | None = None,
    skin_joints: np.ndarray | None = None,
    skin_weights: np.ndarray | None = None,
    smoothing: int = 0,
    max_influences: int = DEFAULT_MAX_INFLUENCES,
    weights: str = "auto",
) -> Lattice:
    """A lattice from user-supplied tetrahedra (e.g. TetGen's ``.node``/``.ele``).

    nodes: (L, 3) metres. tets: (T, 4) int (either orientation; stored positively).
    cell_bones: (T,) joint numbers, or a rule as in :func:`build_lattice` (``"skin"`` needs
    the mesh ``vertices`` and skin arrays). Cells of zero volume are an error that names them.
    Point location is general (k-d tree on cell centroids + barycentric test).
    weights: as in :func:`build_lattice`; ``"auto"`` fits them to the skin when the mesh
    ``vertices`` and skin arrays are given (the cells are used as they are: no copies, no
    refinement), else takes the volume fractions of the cells.
    """
    from vdanim.skeleton import Skeleton

    if not isinstance(skeleton, Skeleton):
        raise InputError(f"skeleton must be a vdanim Skeleton, got {type(skeleton).__name__}")
    smoothing = as_int("smoothing", smoothing, minimum=0)
    max_influences = as_int("max_influences", max_influences, minimum=1)
    Lp = as_points("nodes", nodes, (None, 3))
    T = _as_int_array("tets", tets, (None, 4))
    if T.size == 0:
        raise DegenerateInputError("a lattice needs at least one tetrahedron")
    if T.min() < 0 or T.max() >= Lp.shape[0]:
        raise AssetError(f"tets index nodes 0..{Lp.shape[0] - 1}; found "
                         f"{int(T.min()) if T.min() < 0 else int(T.max())}")
    unused = np.setdiff1d(np.arange(Lp.shape[0]), T.ravel())
    if unused.size:
        raise AssetError(
            f"{unused.size} nodes belong to no tetrahedron (first: "
            f"{', '.join(str(int(i)) for i in unused[:6])}); a lattice vertex needs a cell: "
            "remove them")
    vol = tet_volumes(Lp, T)
    scale = float(np.ptp(Lp, axis=0).max()) or 1.0
    flat = np.flatnonzero(np.abs(vol) <= tol.zero * scale**3)
    if flat.size:
        raise DegenerateInputError(
            f"{flat.size} tetrahedra have zero volume (first: "
            f"{', '.join(str(int(i)) for i in flat[:6])}); remove or fix them")
    T = T.copy()
    neg = vol < 0
    T[neg, 2], T[neg, 3] = T[neg, 3].copy(), T[neg, 2].copy()
    V = None if vertices is None else as_points("vertices", vertices, (None, 3))
    if V is not None:
        skin_joints, skin_weights = _check_skin(skin_joints, skin_weights, V.shape[0],
                                                skeleton.n_joints)
    elif skin_joints is not None or skin_weights is not None:
        raise InputError("skin_joints and skin_weights need the mesh vertices they belong to")
    if isinstance(cell_bones, str):
        cb = _assign_cell_bones(Lp, T, skeleton, V, skin_joints, skin_weights, cell_bones)
    else:
        cb = _as_int_array("cell_bones", cell_bones, (T.shape[0],))
        if cb.min() < 0 or cb.max() >= skeleton.n_joints:
            bad = int(np.flatnonzero((cb < 0) | (cb >= skeleton.n_joints))[0])
            raise AssetError(f"cell_bones must be joint numbers 0..{skeleton.n_joints - 1}; "
                             f"cell {bad} has {int(cb[bad])}")
    W = cell_weights(Lp, T, cb, skeleton.n_joints, smoothing=smoothing,
                     max_influences=max_influences)
    lat = Lattice(Lp, T, cb, W, tuple(skeleton.names), None, smoothing, max_influences)
    have_skin = skin_joints is not None and skin_weights is not None and vertices is not None
    if _resolve_weights(weights, have_skin) == "cells":
        return lat
    from vdanim.lattice_skin import skin_matrix

    assert V is not None and skin_joints is not None and skin_weights is not None
    mesh, sj, sw = V, skin_joints, skin_weights
    lat = lat._like(mesh_vertices=mesh, mesh_cells=lat.bind(mesh).cells)
    return _fit_to_skin(lat, skeleton, mesh, np.zeros((0, 2), np.int64), sj, sw,
                        skin_matrix(sj, sw, skeleton.n_joints), "none")


def split_unrelated_bones(vertices: np.ndarray, tets: np.ndarray, cell_bones: np.ndarray,
                          parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cut the lattice between cells of unrelated bones.

    At each lattice vertex, the bones of its cells are linked when one is the other's parent;
    each connected group of them gets its own copy of the vertex (same position), and each
    cell uses the copy of its bone's group. A vertex shared by the left and right thigh cells
    (siblings) is thus split in two, unless a cell of their parent (the pelvis) meets them
    there too. Returns the new vertices (L′, 3) and cells (T, 4); cell order is unchanged.
    """
    from scipy.sparse.csgraph import connected_components

    J = int(parents.shape[0])
    v = tets.ravel()
    b = np.repeat(cell_bones, 4)
    uk, inv = np.unique(v * J + b, return_inverse=True)            # one node per (vertex, bone)
    uv, ub = uk // J, uk % J
    par = parents[ub]
    pk = uv * J + np.where(par >= 0, par, 0)
    pos = np.clip(np.searchsorted(uk, pk), 0, uk.size - 1)
    linked = (par >= 0) & (uk[pos] == pk)
    n = uk.size
    G = sp.coo_matrix((np.ones(int(linked.sum())), (np.flatnonzero(linked), pos[linked])),
                      shape=(n, n))
    n_new, label = connected_components(G, directed=False)
    out = np.zeros((n_new, 3))
    out[label] = vertices[uv]
    return out, label[inv].reshape(-1, 4).astype(np.int64)


def lattice_from_file(
    path: str | os.PathLike,
    skeleton: Skeleton,
    *,
    cell_bones: str = "auto",
    **options: Any,
) -> Lattice:
    """A lattice from a tetrahedral mesh file: TetGen ``.node``/``.ele`` (or their stem), or
    any volume mesh meshio reads (optional). ``cell_bones="attribute"`` takes each cell's bone
    from the file's region attribute (TetGen) or ``bone`` cell data; other values and
    ``options`` are as in :func:`lattice_from_tetrahedra`."""
    from vdanim.io.tetgen import read_tetrahedra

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
        A = _vertex_adjacency(tets, L)
        deg = np.asarray(A.sum(axis=1)).ravel()
        deg[deg == 0] = 1.0
        W = _normalise_rows(W)
        for _ in range(int(smoothing)):
            W = 0.5 * W + 0.5 * (A @ W) / deg[:, None]
    W = _normalise_rows(W)
    if max_influences and max_influences < n_bones:
        k = int(max_influences)
        drop = np.argsort(-W, axis=1, kind="stable")[:, k:]
        np.put_along_axis(W, drop, 0.0, axis=1)
        W = _normalise_rows(W)
    return W


# --- lattice skinning (bones blending) ------------------------------------------------------
def skin_lattice(lattice: Lattice, bone_transforms: np.ndarray,
                 blend: str = "linear") -> np.ndarray:
    """(L, 3) posed lattice vertices: bones blending of their rest positions.

    bone_transforms: (J, 4, 4) rest → posed world motions (``Skeleton.bone_transforms``).
    blend: ``"linear"`` — x′ = Σ_k w_k M_{j_k} x, the bones blending of [KZ03] in its linear
    form, through :func:`vdanim.skinning.linear_blend` (the one skinning formula);
    ``"dual_quaternion"`` — Kavan et al. 2008, through
    :func:`vdanim.skinning.dual_quaternion_blend`. Both keep a rigid motion of the whole
    skeleton rigid, exactly.
    """
    M = _check_transforms(bone_transforms, lattice.n_bones)
    joints, weights = lattice.influences
    if blend == "linear":
        return linear_blend(lattice.vertices, joints, weights, M)
    if blend == "dual_quaternion":
        return dual_quaternion_blend(lattice.vertices, joints, weights, M)
    raise InputError(f"unknown blend {blend!r}; choose one of {', '.join(BLENDS)}")


def lattice_rotations(lattice: Lattice, bone_transforms: np.ndarray) -> np.ndarray:
    """(L, 3, 3) the blended bone rotation of each lattice vertex.

    The unit quaternions of the bones' rotations, flipped into the hemisphere of the vertex's
    dominant bone, summed with the vertex's weights and normalised (ALGORITHMS.md, "Blending
    rotations"; this is also the rotation part of the dual-quaternion blend). It is what
    carries a key deformation's offsets with the skeleton (:mod:`vdanim.deform`).
    """
    M = _check_transforms(bone_transforms, lattice.n_bones)
    joints, weights = lattice.influences
    q = matrix_to_quat(M[:, :3, :3])[joints]                     # (L, K, 4)
    sign = np.sign(np.einsum("lki,li->lk", q, q[:, 0]))
    sign[sign == 0] = 1.0
    b = np.einsum("lk,lki->li", weights * sign, q)
    return quat_to_matrix(b)


# --- the character's lattice ------------------------------------------------------------------
def character_lattice(character: Any, **build_options: Any) -> Lattice:
    """The lattice ``character`` holds, built with defaults (and stored on it) on first use.

    The character needs ``vertices`` (V, 3), ``faces`` (F, 3), ``skeleton`` and optionally
    ``skin_joints``/``skin_weights`` (V, K); its ``lattice`` attribute is read and set.
    """
    lat = getattr(character, "lattice", None)
    if lat is None:
        lat = build_lattice(
            character.vertices, character.skeleton, faces=getattr(character, "faces", None),
            skin_joints=getattr(character, "skin_joints", None),
            skin_weights=getattr(character, "skin_weights", None), **build_options)
        character.lattice = lat
    lat.check_skeleton(character.skeleton)
    return lat


def posed_vertices(character: Any, pose: Pose, blend: str = "linear") -> np.ndarray:
    """(V, 3) the paper's *posed mesh model*: the mesh carried by the lattice as the skeleton
    takes ``pose`` — bones blending of the lattice vertices, then the mesh by its barycentric
    coordinates (§4.3.1)."""
    lat = character_lattice(character)
    binding = lat.bind(character.vertices)
    return binding.apply(skin_lattice(lat, character.skeleton.bone_transforms(pose), blend))


# --- helpers --------------------------------------------------------------------------------
def _binding_key(points: np.ndarray, clamp: bool) -> tuple:
    return (hashlib.blake2b(np.ascontiguousarray(points).tobytes(), digest_size=16).digest(),
            points.shape[0], bool(clamp))


def tet_volumes(vertices: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """(T,) signed volumes det[b−a, c−a, d−a] / 6 of tetrahedra (a, b, c, d)."""
    P = vertices[tets]
    E = P[:, 1:] - P[:, :1]
    return np.linalg.det(np.swapaxes(E, 1, 2)) / 6.0 if tets.shape[0] else np.zeros(0)


def compact_weights(W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(L, J) dense weights → ``joints (L, K)``, ``weights (L, K)``, largest first."""
    K = max(int((W > 0).sum(axis=1).max(initial=1)), 1)
    order = np.argsort(-W, axis=1, kind="stable")[:, :K]
    w = np.take_along_axis(W, order, axis=1)
    joints = np.where(w > 0, order, order[:, :1]).astype(np.int64)
    return joints, w


def _keep_largest(W: np.ndarray, max_influences: int) -> np.ndarray:
    """Rows of ``W`` (L, J) with only their ``max_influences`` largest entries, renormalised."""
    W = _normalise_rows(W)
    if max_influences and max_influences < W.shape[1] and \
            int((W > 0).sum(axis=1).max(initial=0)) > max_influences:
        drop = np.argsort(-W, axis=1, kind="stable")[:, int(max_influences):]
        W = W.copy()
        np.put_along_axis(W, drop, 0.0, axis=1)
        W = _normalise_rows(W)
    return W


def _relabel(labels: np.ndarray) -> np.ndarray:
    """(N,) int labels renumbered 0, 1, … in order of first appearance."""
    _, first, inv = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(first.size, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(first.size)
    return rank[inv.reshape(-1)]


def _normalise_rows(W: np.ndarray) -> np.ndarray:
    s = W.sum(axis=1, keepdims=True)
    if np.any(s <= 0):
        bad = np.flatnonzero(s[:, 0] <= 0)
        raise DegenerateInputError(
            f"{bad.size} lattice vertices have no bone weight (first: "
            f"{', '.join(str(int(b)) for b in bad[:6])}); every vertex needs a cell")
    return W / s


def _as_int_array(name: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    """``value`` as an int64 array of ``shape`` (None: any length): integer dtypes, or
    floats that are all whole numbers; anything else is an :class:`InputError`."""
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


def _check_grid(grid: GridInfo, V: np.ndarray, T: np.ndarray) -> None:
    """Raise :class:`AssetError` unless ``grid`` describes the first 6C cells of (V, T): the
    Kuhn tetrahedra of its cubes, in order (what O(1) location relies on)."""
    cubes = np.asarray(grid.cubes)
    shape = np.asarray(grid.shape)
    origin = np.asarray(grid.origin, dtype=np.float64)
    h = float(grid.spacing)
    if cubes.dtype.kind not in "iu" or cubes.ndim != 2 or cubes.shape[1] != 3 or \
            shape.shape != (3,) or shape.dtype.kind not in "iu" or origin.shape != (3,) \
            or not np.all(np.isfinite(origin)) or not (np.isfinite(h) and h > 0):
        raise AssetError("the lattice grid must have an origin (3,), a spacing > 0, a shape "
                         "(3,) of ints and cubes (C, 3) of ints")
    if np.any(shape < 1) or int(np.prod(shape)) > MAX_GRID_VOXELS:
        raise AssetError(f"the lattice grid shape {shape.tolist()} is not a valid grid")
    if cubes.size and (np.any(cubes < 0) or np.any(cubes >= shape)):
        raise AssetError(f"the lattice grid's cubes must lie in the grid {shape.tolist()}")
    C = cubes.shape[0]
    if 6 * C > T.shape[0]:
        raise AssetError(f"the lattice grid has {C} cubes (6 cells each) but the lattice "
                         f"has {T.shape[0]} cells")
    expect = origin + (cubes[:, None, None, :] + KUHN_CORNERS[None]) * h     # (C, 6, 4, 3)
    got = V[T[:6 * C]].reshape(C, 6, 4, 3)
    if not np.allclose(got, expect, rtol=0.0, atol=1e-9 * max(h, 1.0)):
        raise AssetError("the lattice grid does not match its cells (cells 6c … 6c + 5 "
                         "must be the Kuhn tetrahedra of cube c)")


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


def _as_faces(faces: Any, n_vertices: int) -> np.ndarray:
    F = np.asarray(faces)
    if F.ndim != 2 or F.shape[1] != 3 or F.dtype.kind not in "iu":
        raise InputError(f"faces must be an (F, 3) int array, got {F.shape} {F.dtype}")
    F = F.astype(np.int64)
    if F.size and (F.min() < 0 or F.max() >= n_vertices):
        raise InputError(f"faces index vertices 0..{n_vertices - 1}")
    return F


def _check_transforms(M: Any, J: int) -> np.ndarray:
    return as_points("bone_transforms", M, (J, 4, 4))


def _surface_samples(V: np.ndarray, F: np.ndarray, spacing: float) -> np.ndarray:
    """Points on every triangle no further apart than ``spacing`` (vertices excluded).

    A triangle whose longest edge is e is split into n = ⌈e / spacing⌉ rows; triangles with
    n = 1 add nothing beyond their vertices. Grouped by n, so the loop is over distinct n.
    """
    if F.shape[0] == 0:
        return np.zeros((0, 3))
    P = V[F]
    e = np.linalg.norm(P - np.roll(P, 1, axis=1), axis=2).max(axis=1)
    n = np.maximum(np.ceil(e / spacing).astype(np.int64), 1)
    out = [np.zeros((0, 3))]
    for m in np.unique(n[n > 1]):
        i, j = np.meshgrid(np.arange(m + 1), np.arange(m + 1), indexing="ij")
        keep = (i + j) <= m
        bary = np.stack([i[keep], j[keep], m - i[keep] - j[keep]], axis=1) / m  # (S, 3)
        tri = P[n == m]                                                       # (G, 3, 3)
        out.append(np.einsum("sk,gkd->gsd", bary, tri).reshape(-1, 3))
    return np.concatenate(out)


def _kuhn_cells(cubes: np.ndarray, shape: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lattice vertices (L, 3) int grid corners and tets (6C, 4) for occupied ``cubes``."""
    cshape = shape + 1
    corners = (cubes[:, None, :] + KUHN_CORNERS.reshape(1, 24, 3))       # (C, 24, 3)
    keys = np.ravel_multi_index(tuple(corners.reshape(-1, 3).T), tuple(cshape))
    uniq, inv = np.unique(keys, return_inverse=True)
    L = np.stack(np.unravel_index(uniq, tuple(cshape)), axis=1).astype(np.float64)
    T = inv.reshape(-1, 4).astype(np.int64)
    return L, T


def _segments(skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bone segments (S, 3) starts, (S, 3) ends, (S,) bone: joint i → each child; a leaf
    continues its parent's direction for half the parent's length (a point for a lone root).
    Artificial joints (marks only) carry no segment and are not children."""
    P = skeleton.rest_positions
    par = skeleton.parents
    art = skeleton.artificial
    starts, ends, bones = [], [], []
    real = ~art
    child_of = {int(i): [] for i in range(skeleton.n_joints)}
    for c in range(1, skeleton.n_joints):
        if real[c] and real[par[c]]:
            child_of[int(par[c])].append(c)
    for i in np.flatnonzero(real):
        kids = child_of[int(i)]
        if kids:
            for c in kids:
                starts.append(P[i])
                ends.append(P[c])
                bones.append(i)
        else:
            p = par[i]
            d = P[i] - P[p] if p >= 0 else np.zeros(3)
            starts.append(P[i])
            ends.append(P[i] + 0.5 * d)
            bones.append(i)
    return np.array(starts), np.array(ends), np.array(bones, dtype=np.int64)


def nearest_bones(points: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """(N,) the joint whose bone segment is nearest each point (N, 3)."""
    a, b, bone = _segments(skeleton)
    d = b - a
    dd = np.einsum("sd,sd->s", d, d)
    dd_safe = np.where(dd > 0, dd, 1.0)
    out = np.empty(points.shape[0], dtype=np.int64)
    step = max(1, 2_000_000 // max(a.shape[0], 1))
    for s in range(0, points.shape[0], step):       # chunks bound the (N, S) memory
        p = points[s:s + step]
        t = np.clip(np.einsum("nsd,sd->ns", p[:, None] - a[None], d) / dd_safe, 0.0, 1.0)
        t = np.where(dd > 0, t, 0.0)
        q = a[None] + t[..., None] * d[None]
        dist = np.einsum("nsd,nsd->ns", p[:, None] - q, p[:, None] - q)
        out[s:s + step] = bone[np.argmin(dist, axis=1)]
    return out


def _assign_cell_bones(
    Lpos: np.ndarray, T: np.ndarray, skeleton: Skeleton, mesh: np.ndarray | None,
    skin_joints: np.ndarray | None, skin_weights: np.ndarray | None, rule: str,
    grid: GridInfo | None = None, locator: Any = None, mesh_cells: np.ndarray | None = None,
    keep: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """(T,) the bone of each cell by ``rule`` (see :func:`build_lattice`). ``keep``: a mask
    of cells (T,) and their bones (T,) to keep as they are if no mesh vertex lies in them."""
    if rule not in ("auto", "skin", "nearest"):
        raise InputError(f"unknown cell_bones rule {rule!r}; choose 'auto', 'skin' or 'nearest'")
    have_skin = skin_joints is not None and skin_weights is not None and mesh is not None
    if rule == "skin" and not have_skin:
        raise InputError("cell_bones='skin' needs the mesh vertices, skin_joints and "
                         "skin_weights; use 'nearest' for a mesh without a skin")
    centroids = Lpos[T].mean(axis=1)
    if rule == "nearest" or not have_skin:
        return nearest_bones(centroids, skeleton)
    assert mesh is not None
    sj = np.asarray(skin_joints, dtype=np.int64)
    sw = as_points("skin_weights", skin_weights, (mesh.shape[0], None))
    if sj.shape != sw.shape:
        raise InputError(f"skin_joints {sj.shape} and skin_weights {sw.shape} must match")
    if sj.size and (sj.min() < 0 or sj.max() >= skeleton.n_joints):
        raise InputError(f"skin_joints must be joint numbers 0..{skeleton.n_joints - 1}")
    from vdanim.binding import locate

    if mesh_cells is None:
        cells, _, outside = locate(Lpos, T, mesh, grid=grid, locator=locator)
    else:                                            # the mesh's recorded cells
        cells, outside = mesh_cells, np.zeros(mesh.shape[0], dtype=bool)
    inside = ~outside
    J = skeleton.n_joints
    acc = sp.coo_matrix(
        (sw[inside].ravel(), (np.repeat(cells[inside], sj.shape[1]), sj[inside].ravel())),
        shape=(T.shape[0], J)).toarray()
    bones = np.argmax(acc, axis=1)
    empty = acc.max(axis=1) <= 0
    if keep is not None:
        kept = empty & keep[0]
        bones[kept] = keep[1][kept]
        empty &= ~kept
    if np.any(empty):
        _, nearest = cKDTree(mesh).query(centroids[empty])
        dom = sj[nearest, np.argmax(sw[nearest], axis=1)]
        bones[empty] = dom
    return bones.astype(np.int64)


def _vertex_adjacency(tets: np.ndarray, L: int) -> sp.csr_matrix:
    """(L, L) 0/1 symmetric adjacency of lattice vertices joined by a cell edge."""
    a = tets[:, [0, 0, 0, 1, 1, 2]].ravel()
    b = tets[:, [1, 2, 3, 2, 3, 3]].ravel()
    A = sp.coo_matrix((np.ones(a.size * 2), (np.r_[a, b], np.r_[b, a])), shape=(L, L)).tocsr()
    A.data[:] = 1.0
    return A


_EDGE_PAIRS = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])


def _bisect_marked(V: np.ndarray, T: np.ndarray, cb: np.ndarray, marked: np.ndarray,
                   W: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """One round of conforming longest-edge bisection (after Rivara 1984).

    Every marked cell picks its longest edge (ties broken by vertex numbers, so cells that
    share an edge agree). A set of those edges no two of which lie in one cell is split at
    their midpoints, and *every* cell around a split edge, marked or not, is cut in two, so no
    hanging vertex arises. Marked cells not yet cut pick again, until each has been cut once.
    Returns the new vertices, cells, cell bones, each new cell's parent in the input, and
    ``W`` (per-vertex rows, e.g. weights) interpolated at the new vertices (None if None).
    """
    parent = np.arange(T.shape[0])
    todo = marked.copy()
    big = np.iinfo(np.int64).max
    while np.any(todo):
        nV = V.shape[0]
        ends = T[:, _EDGE_PAIRS]                                   # (T, 6, 2)
        P = V[T]
        lens = np.round(np.linalg.norm(P[:, _EDGE_PAIRS[:, 0]] - P[:, _EDGE_PAIRS[:, 1]],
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
        child_a[rows, _EDGE_PAIRS[e, 1]] = mid                     # keeps the edge's end a
        child_b[rows, _EDGE_PAIRS[e, 0]] = mid                     # keeps the edge's end b
        keep = ~cut
        T = np.concatenate([T[keep], child_a, child_b])
        cb = np.concatenate([cb[keep], cb[tc], cb[tc]])
        parent = np.concatenate([parent[keep], parent[tc], parent[tc]])
        todo = np.concatenate([todo[keep], np.zeros(2 * tc.size, dtype=bool)])
    return V, T, cb, parent, W
