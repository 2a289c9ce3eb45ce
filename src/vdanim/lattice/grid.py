"""The sparse Kuhn/Freudenthal grid: cubes of a regular grid, each split into 6 tetrahedra,
and O(1) point location in it.

Array forms: grid coordinates are int ``(…, 3)`` cube indices; ``origin (3,)`` float64 and
``spacing`` in metres place them in the world; ``cubes (C, 3)`` int are the occupied cubes,
cube c holding cells ``6c … 6c + 5`` in :data:`KUHN_PERMUTATIONS` order; points ``(N, 3)``
float64 metres; barycentric coordinates ``bary (N, 4)`` in each cell's stored corner order.

One tetrahedron per permutation π of the axes: corners 0, e_π1, e_π1 + e_π2, (1, 1, 1)
(Kuhn 1960, "Some combinatorial lemmas in topology"; Freudenthal 1942). All cubes use the
same split, so neighbouring cubes share their faces' triangulation: the lattice conforms.
The orientation det[e_π1, e_π2, e_π3] = sign(π); odd permutations swap their last two
corners so every stored tetrahedron has positive volume.

Location (ALGORITHMS.md "Lattice"): the cube is ⌊(p − origin)/h⌋; for the local coordinates
f sorted in descending order f_π1 ≥ f_π2 ≥ f_π3 the sort order names the tetrahedron and its
barycentric coordinates are (1 − f_π1, f_π1 − f_π2, f_π2 − f_π3, f_π3).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from vdanim.errors import AssetError

__all__ = [
    "KUHN_PERMUTATIONS",
    "KUHN_CORNERS",
    "MAX_GRID_VOXELS",
    "GridInfo",
    "check_grid",
    "kuhn_cells",
    "locate_grid",
]

#: a dense occupancy grid larger than this (voxels) is refused: ask for a coarser resolution
MAX_GRID_VOXELS = 64_000_000

#: (6, 3) int: the axis permutation π of each Kuhn tetrahedron, in cell order
KUHN_PERMUTATIONS = np.array(
    [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]], dtype=np.int64
)
#: (6,) bool: the odd permutations (their last two corners are swapped when stored)
KUHN_ODD = np.array([False, True, True, False, False, True])

# permutation code π1·3 + π2 → Kuhn tetrahedron number
_CODE_TO_KUHN = np.full(9, -1, dtype=np.int64)
_CODE_TO_KUHN[KUHN_PERMUTATIONS[:, 0] * 3 + KUHN_PERMUTATIONS[:, 1]] = np.arange(6)


def _kuhn_corner_offsets() -> np.ndarray:
    """(6, 4, 3) int corner offsets of the 6 Kuhn tetrahedra in stored (oriented) order."""
    out = np.zeros((6, 4, 3), dtype=np.int64)
    eye = np.eye(3, dtype=np.int64)
    for k, perm in enumerate(KUHN_PERMUTATIONS):
        c1 = eye[perm[0]]
        c2 = c1 + eye[perm[1]]
        corners = [np.zeros(3, np.int64), c1, c2, np.ones(3, np.int64)]
        if KUHN_ODD[k]:
            corners[2], corners[3] = corners[3], corners[2]
        out[k] = corners
    return out


#: (6, 4, 3) int: the corners of the 6 Kuhn tetrahedra of the unit cube, positively oriented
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
        """``origin``, ``spacing`` and ``shape`` as JSON values (the cubes are an array)."""
        return {"origin": self.origin.tolist(), "spacing": float(self.spacing),
                "shape": self.shape.tolist()}


def check_grid(grid: GridInfo, vertices: np.ndarray, tets: np.ndarray) -> None:
    """Raise :class:`AssetError` unless ``grid`` describes the first 6C cells of the lattice
    ``vertices (L, 3)``, ``tets (T, 4)``: the Kuhn tetrahedra of its cubes, in order (what
    O(1) location relies on)."""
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
    if 6 * C > tets.shape[0]:
        raise AssetError(f"the lattice grid has {C} cubes (6 cells each) but the lattice "
                         f"has {tets.shape[0]} cells")
    expect = origin + (cubes[:, None, None, :] + KUHN_CORNERS[None]) * h     # (C, 6, 4, 3)
    got = vertices[tets[:6 * C]].reshape(C, 6, 4, 3)
    if not np.allclose(got, expect, rtol=0.0, atol=1e-9 * max(h, 1.0)):
        raise AssetError("the lattice grid does not match its cells (cells 6c … 6c + 5 "
                         "must be the Kuhn tetrahedra of cube c)")


def kuhn_cells(cubes: np.ndarray, shape: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The lattice of the occupied ``cubes`` (C, 3) of a grid of ``shape`` (3,) cubes:
    vertices (L, 3) float64 *grid* corners (multiply by the spacing and add the origin for
    metres) and tets (6C, 4) int64, cube c's cells at ``6c … 6c + 5``."""
    cshape = shape + 1
    corners = (cubes[:, None, :] + KUHN_CORNERS.reshape(1, 24, 3))       # (C, 24, 3)
    keys = np.ravel_multi_index(tuple(corners.reshape(-1, 3).T), tuple(cshape))
    uniq, inv = np.unique(keys, return_inverse=True)
    L = np.stack(np.unravel_index(uniq, tuple(cshape)), axis=1).astype(np.float64)
    T = inv.reshape(-1, 4).astype(np.int64)
    return L, T


def locate_grid(grid: GridInfo, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """O(1) location of points (N, 3) in a Kuhn-grid lattice: ``cells (N,)`` int (0 where not
    found), ``bary (N, 4)`` and ``found (N,)`` bool (False outside the occupied cubes)."""
    f = (points - grid.origin) / grid.spacing
    c = np.floor(f).astype(np.int64)
    local = f - c
    inside = np.all((c >= 0) & (c < grid.shape), axis=1)
    cube = np.full(points.shape[0], -1, dtype=np.int64)
    cube[inside] = grid.cube_lookup[tuple(c[inside].T)]
    found = cube >= 0
    perm = np.argsort(-local, axis=1, kind="stable")               # descending: π1, π2, π3
    s = np.take_along_axis(local, perm, axis=1)
    k = _CODE_TO_KUHN[perm[:, 0] * 3 + perm[:, 1]]
    bary = np.stack([1.0 - s[:, 0], s[:, 0] - s[:, 1], s[:, 1] - s[:, 2], s[:, 2]], axis=1)
    odd = KUHN_ODD[k]
    bary[odd] = bary[odd][:, [0, 1, 3, 2]]                          # stored corner order
    cells = np.where(found, 6 * cube + k, 0)
    return cells, bary, found
