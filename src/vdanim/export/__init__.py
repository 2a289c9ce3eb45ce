"""Leaving vdanim: data for other programs.

- :mod:`vdanim.export.viewsphere_data` — the view sphere's triangulation and weight rule as
  JSON-safe data (the glTF extension ``VDANIM_view_dependent`` and the TypeScript runtime
  ``web/vdanim-three`` read it), and a numpy reference that computes the weights from it.
"""

from vdanim.export.viewsphere_data import (
    KINDS,
    VIEW_SPHERE_DATA_VERSION,
    ViewSphereData,
    view_sphere_data,
    weights_from_data,
)

__all__ = [
    "KINDS",
    "VIEW_SPHERE_DATA_VERSION",
    "ViewSphereData",
    "view_sphere_data",
    "weights_from_data",
]
