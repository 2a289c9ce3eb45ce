"""The tetrahedral lattice that encloses a character's mesh and carries it with the skeleton
(paper §4.3.1): built, edited, bound to points and posed.

Array forms (glossary in :mod:`vdanim`): lattice ``vertices (L, 3)`` float64 metres, cells
``tets (T, 4)`` int64, ``cell_bones (T,)`` int64 (one bone per cell), vertex bone weights
``W (L, J)`` float64 (rows sum to 1), the binding ``B (V, L)`` sparse (mesh = B @ lattice).

The default lattice is a **sparse Kuhn/Freudenthal grid**: the cubes of a regular grid that
the mesh's surface touches, dilated by whole cubes and with the enclosed interior filled, each
cube split into the 6 tetrahedra of the Kuhn subdivision (Kuhn 1960; Freudenthal 1942). That
works on any triangle soup (the bundled mannequin is 29 intersecting pieces), the cells are
conforming, and a point is located in O(1). See docs/lattice.md.

When the mesh comes with an artist's skin, the default lattice is made to follow it
(:mod:`vdanim.lattice.skin_fit`): cells are copied where they hold independently skinned
parts (the legs, a mannequin's interpenetrating shells), the lattice vertex weights are
fitted to the skin, and cells are refined where a first-order error estimate says the coarse
lattice cannot follow (fingers). Each cell still belongs to one bone, the mesh is still
carried by barycentric coordinates, and the lattice keeps the cell of every vertex of the
mesh it was built around (``mesh_cells``), since copies of a cell overlap.

Modules, each importing only those above it:

- :mod:`~vdanim.lattice.grid` — Kuhn/Freudenthal constants, ``GridInfo``, O(1) grid location.
- :mod:`~vdanim.lattice.cells` — tetrahedra as index arrays: volumes, adjacency, bisection.
- :mod:`~vdanim.lattice.binding` — point location, ``bind``, ``Binding``, ``TetLocator``,
  ``OutsideLatticeError``, ``barycentric``.
- :mod:`~vdanim.lattice.weights` — vertex weights from the cells' bones (volume fractions).
- :mod:`~vdanim.lattice.bones` — which bone each cell belongs to; cutting between bones.
- :mod:`~vdanim.lattice.model` — the immutable ``Lattice`` and its edits.
- :mod:`~vdanim.lattice.skin_fit` — following an artist's skin: copies, fit, error estimate.
- :mod:`~vdanim.lattice.build` — ``build_lattice``, ``lattice_from_tetrahedra``.
- :mod:`~vdanim.lattice.posed` — bones blending, a character's lattice, its posed mesh.

Files are not this package's business: ``vdanim.io.lattice_npz`` saves and loads lattices
(``save_lattice``, ``load_lattice``) and ``vdanim.io.tetgen.lattice_from_file`` reads
TetGen and meshio tetrahedral meshes.
"""

from vdanim.lattice.bones import nearest_bones, split_unrelated_bones
from vdanim.lattice.build import (
    DEFAULT_DILATION,
    DEFAULT_MAX_CELLS,
    DEFAULT_REFINE_ERROR,
    DEFAULT_RESOLUTION,
    MAX_REFINE_LEVELS,
    build_lattice,
    lattice_from_tetrahedra,
)
from vdanim.lattice.cells import tet_volumes
from vdanim.lattice.grid import KUHN_CORNERS, KUHN_PERMUTATIONS, MAX_GRID_VOXELS, GridInfo
from vdanim.lattice.model import COPIES, WEIGHT_SOURCES, Lattice
from vdanim.lattice.posed import (
    BLENDS,
    lattice_rotations,
    skin_lattice,
)
from vdanim.lattice.weights import DEFAULT_MAX_INFLUENCES, cell_weights, compact_weights

__all__ = [
    "Lattice",
    "GridInfo",
    "build_lattice",
    "lattice_from_tetrahedra",
    "cell_weights",
    "compact_weights",
    "split_unrelated_bones",
    "nearest_bones",
    "skin_lattice",
    "lattice_rotations",
    "tet_volumes",
    "KUHN_CORNERS",
    "KUHN_PERMUTATIONS",
    "DEFAULT_RESOLUTION",
    "DEFAULT_DILATION",
    "DEFAULT_REFINE_ERROR",
    "DEFAULT_MAX_CELLS",
    "DEFAULT_MAX_INFLUENCES",
    "MAX_REFINE_LEVELS",
    "MAX_GRID_VOXELS",
    "WEIGHT_SOURCES",
    "BLENDS",
    "COPIES",
]
