"""Leaving vdanim: glTF 2.0 exports and the data other programs read.

- :func:`export_project` — a project's shot as glTF 2.0 (``.glb`` or ``.gltf``), in either
  form: ``"baked"`` (:func:`export_baked`: morph targets and animations any viewer plays) or
  ``"rigged"`` (:func:`export_rigged`: skin, key poses and offsets, for live cameras), both
  with the extension ``VDANIM_view_dependent`` (:mod:`vdanim.export.extension`).
- :mod:`vdanim.export.viewsphere_data` — the view sphere's triangulation and weight rule as
  JSON-safe data (the extension and the TypeScript runtime ``web/vdanim-three`` read it), and
  a numpy reference that computes the weights from it.
- :mod:`vdanim.export.skin` — the lattice's bones blending as per-vertex glTF joint weights,
  and what pruning them costs.
- :mod:`vdanim.export.runtime` — a numpy reference of what a runtime computes from an export
  (the TypeScript runtime and the Blender add-on are tested against it).
"""

from vdanim.export.baked import ExportReport, export_baked
from vdanim.export.extension import EXTENSION, EXTENSION_VERSION, FORMS
from vdanim.export.rigged import export_rigged
from vdanim.export.viewsphere_data import (
    KINDS,
    VIEW_SPHERE_DATA_VERSION,
    ViewSphereData,
    view_sphere_data,
    weights_from_data,
)

__all__ = [
    "EXTENSION",
    "EXTENSION_VERSION",
    "FORMS",
    "ExportReport",
    "export_baked",
    "export_rigged",
    "KINDS",
    "VIEW_SPHERE_DATA_VERSION",
    "ViewSphereData",
    "view_sphere_data",
    "weights_from_data",
]
