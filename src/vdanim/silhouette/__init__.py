"""Automatic silhouette fitting (issue 14): the posed model's silhouette through the camera
follows the drawn outline, by non-rigid ICP on the lattice (the paper's §7 future work, built
from Algorithm 2).

Modules, each importing only those above it:

- :mod:`~vdanim.silhouette.raster` — a vectorised numpy z-buffer (no OpenGL here: this is an
  algorithms-layer package).
- :mod:`~vdanim.silhouette.field` — masks as smooth fields: sub-pixel boundaries, normals.
- :mod:`~vdanim.silhouette.segment` — the drawn figure from a mask, a sketch image or a
  polyline (``find_figure``, ``Figure``, ``iou``).
- :mod:`~vdanim.silhouette.contour` — the model's contour generators, visibility, outer
  silhouette and projected mask (``model_silhouette``).
- :mod:`~vdanim.silhouette.match` — contour samples matched to the outline, outliers
  rejected.
- :mod:`~vdanim.silhouette.stretch` — bone scales as lattice offsets.
- :mod:`~vdanim.silhouette.solve` — the lattice solve (smoothness, marks held).
- :mod:`~vdanim.silhouette.fit` — ``fit_silhouette``, ``SilhouetteFit``.

Glossary: V (V, 3) mesh, F (F, 3) faces, L (L, 3) lattice, G unknowns (copies of a lattice
node that move as one), B (V, L) binding; pixels (N, 2) x right, y down, pixel [row, col]
centred at (col + ½, row + ½); masks (H, W) bool.
"""

from vdanim.silhouette.contour import ModelSilhouette, mesh_edges, model_silhouette
from vdanim.silhouette.fit import DEFAULTS, SilhouetteFit, fit_silhouette
from vdanim.silhouette.segment import Figure, find_figure, iou
from vdanim.silhouette.stretch import bone_scale_offsets, stretched_joint_positions

__all__ = [
    "fit_silhouette",
    "SilhouetteFit",
    "DEFAULTS",
    "Figure",
    "find_figure",
    "iou",
    "ModelSilhouette",
    "model_silhouette",
    "mesh_edges",
    "bone_scale_offsets",
    "stretched_joint_positions",
]
