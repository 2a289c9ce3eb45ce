"""Building lattices: the sparse Kuhn-grid lattice around a mesh (:func:`build_lattice`),
made to follow an artist's skin (cell copies, fitted weights, adaptive refinement), and
lattices from user-supplied tetrahedra (:func:`lattice_from_tetrahedra`).

Array forms: the mesh ``vertices (V, 3)`` float64 metres, ``faces (F, 3)`` int, its skin
``skin_joints (V, K)`` int and ``skin_weights (V, K)`` float; user tetrahedra ``nodes (L, 3)``
and ``tets (T, 4)``. Both return a :class:`~vdanim.lattice.model.Lattice`. See
docs/lattice.md for the design and the measured figures.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy import ndimage

from vdanim.errors import (
    AssetError,
    DegenerateInputError,
    InputError,
    as_flag,
    as_int,
    as_number,
    as_points,
)
from vdanim.lattice.binding import Binding, bind
from vdanim.lattice.bones import assign_cell_bones, split_unrelated_bones
from vdanim.lattice.cells import as_int_array, tet_volumes
from vdanim.lattice.grid import MAX_GRID_VOXELS, GridInfo, kuhn_cells
from vdanim.lattice.model import Lattice
from vdanim.lattice.skin_fit import (
    SEPARATE_MODES,
    fit_skin_weights,
    mesh_edges,
    separate_cells,
    skin_error,
    skin_matrix,
)
from vdanim.lattice.weights import DEFAULT_MAX_INFLUENCES, cell_weights
from vdanim.skeleton import Skeleton
from vdanim.tolerances import tol

__all__ = [
    "build_lattice",
    "lattice_from_tetrahedra",
    "DEFAULT_RESOLUTION",
    "DEFAULT_DILATION",
    "DEFAULT_REFINE_ERROR",
    "DEFAULT_MAX_CELLS",
    "MAX_REFINE_LEVELS",
]

#: cubes along the longest side of the mesh's bounding box (default lattice resolution)
DEFAULT_RESOLUTION = 16
#: whole cubes of margin added around the surface cubes
DEFAULT_DILATION = 1
#: adaptive refinement (meshes with a skin): refine the cells of mesh vertices whose
#: first-order error estimate exceeds this fraction of the mesh's size per radian of joint
#: rotation (see :func:`vdanim.lattice.skin_fit.skin_error`)
DEFAULT_REFINE_ERROR = 0.03
#: adaptive refinement stops before the lattice would have more cells than this
DEFAULT_MAX_CELLS = 6000
#: adaptive refinement halves a cell at most this many times
MAX_REFINE_LEVELS = 3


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
    (:mod:`vdanim.lattice.skin_fit`, docs/lattice.md):

    weights: ``"skin"`` — lattice vertex weights fitted so that the lattice reproduces the
    skin's linear blend skinning at the mesh vertices (to first order in the joint
    rotations), the volume fractions of §4.3.1 where no mesh vertex sees a vertex;
    ``"cells"`` — the volume fractions everywhere (the paper's rule); ``"auto"`` (default) —
    ``"skin"`` when there is a skin. The cells keep their one bone each either way.
    separate: ``"skin"`` — copy a cell once per fragment of the mesh inside it whose skin
    shares no bone with the rest (the legs, interpenetrating rigid shells), copies joined
    again wherever their skins share a bone or a mesh edge crosses
    (:func:`vdanim.lattice.skin_fit.separate_cells`); ``"limbs"`` — the same but a bone and its
    nearest skinned ancestor also stay joined (a limb's lattice stays continuous across its
    joints); ``"none"``; ``"auto"`` (default) — ``"skin"`` when the weights are fitted.
    (``weights="cells"`` with an explicit ``separate`` gives copies with volume fractions.)
    refine_error: refine (3 rounds of longest-edge bisection, i.e. halve) the cells of mesh
    vertices whose first-order error estimate (:func:`vdanim.lattice.skin_fit.skin_error`)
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
    L, T = kuhn_cells(cubes, shape)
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
    lat_bones = assign_cell_bones(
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
    sj = as_int_array("skin_joints", skin_joints, (n_vertices, None))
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
    fine, origin = lat.refined_with_origin(mask, 3)
    known = fine.mesh_cells if fine.is_mesh(mesh) else None
    keep = None
    if known is not None and lat.mesh_cells is not None:
        held = np.zeros(lat.n_cells, dtype=bool)
        held[lat.mesh_cells] = True
        keep = ~held[origin]
    cb = assign_cell_bones(fine.vertices, fine.tets, skeleton, mesh, skin_joints,
                            skin_weights, rule, locator=lambda: fine.locator,
                            mesh_cells=known, keep=None if keep is None else
                            (keep, fine.cell_bones))
    W = cell_weights(fine.vertices, fine.tets, cb, skeleton.n_joints, smoothing=lat.smoothing,
                     max_influences=lat.max_influences)
    return fine.replace(cell_bones=cb, weights=W)


def _fit_to_skin(base: Lattice, skeleton: Skeleton, mesh: np.ndarray, edges: np.ndarray,
                 sj: np.ndarray, sw: np.ndarray, skin: sp.spmatrix, separate: str,
                 fit: bool = True) -> Lattice:
    """``base`` (weights from its cells; it records the mesh's cells) with cells copied per
    ``separate`` and weights fitted to the skin (``fit``; else the cells' volume fractions)."""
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
    lat.cache_binding(lat.mesh_vertices, Binding(mc, b.bary, T[mc], lat.n_vertices, b.clamped))
    return lat


def _follow_skin(base: Lattice, skeleton: Skeleton, mesh: np.ndarray, faces: np.ndarray | None,
                 sj: np.ndarray, sw: np.ndarray, separate: str, fit: bool,
                 refine_error: float | None, max_cells: int, rule: str, extent: float
                 ) -> Lattice:
    """The skin-following lattice: copies, fitted weights, adaptive refinement (see
    :func:`build_lattice`)."""
    skin = skin_matrix(sj, sw, skeleton.n_joints)
    edges = mesh_edges(faces)
    # the base lattice records the mesh's cells, so refinement carries them to the children
    # (no point location on the refined lattices)
    cells = base.bind(mesh).cells
    base = base.replace(mesh_vertices=mesh, mesh_cells=cells)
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
    if not isinstance(skeleton, Skeleton):
        raise InputError(f"skeleton must be a vdanim Skeleton, got {type(skeleton).__name__}")
    smoothing = as_int("smoothing", smoothing, minimum=0)
    max_influences = as_int("max_influences", max_influences, minimum=1)
    Lp = as_points("nodes", nodes, (None, 3))
    T = as_int_array("tets", tets, (None, 4))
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
        cb = assign_cell_bones(Lp, T, skeleton, V, skin_joints, skin_weights, cell_bones)
    else:
        cb = as_int_array("cell_bones", cell_bones, (T.shape[0],))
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
    assert V is not None and skin_joints is not None and skin_weights is not None
    mesh, sj, sw = V, skin_joints, skin_weights
    lat = lat.replace(mesh_vertices=mesh, mesh_cells=lat.bind(mesh).cells)
    return _fit_to_skin(lat, skeleton, mesh, np.zeros((0, 2), np.int64), sj, sw,
                        skin_matrix(sj, sw, skeleton.n_joints), "none")


def _as_faces(faces: Any, n_vertices: int) -> np.ndarray:
    F = np.asarray(faces)
    if F.ndim != 2 or F.shape[1] != 3 or F.dtype.kind not in "iu":
        raise InputError(f"faces must be an (F, 3) int array, got {F.shape} {F.dtype}")
    F = F.astype(np.int64)
    if F.size and (F.min() < 0 or F.max() >= n_vertices):
        raise InputError(f"faces index vertices 0..{n_vertices - 1}")
    return F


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
