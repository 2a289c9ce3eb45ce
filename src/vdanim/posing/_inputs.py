"""Input checks shared by the posing modules (a private module: its names are the package's,
not the public API's)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from vdanim.errors import InputError, as_points
from vdanim.skeleton import Skeleton

__all__ = ["check_camera", "check_points", "joint_marks", "mark_pixel", "MAX_MARK_PX"]

#: pixels: a mark farther than this from the image origin is a units or data mistake (the
#: largest sketch a project takes is 100000 px on a side); refused, not posed toward
MAX_MARK_PX = 1e6


def mark_pixel(where: str, xy: Any) -> np.ndarray:
    """(2,) float64 pixel of one mark, finite and within ±:data:`MAX_MARK_PX`, or InputError."""
    x = as_points(where, xy, (2,))
    if np.abs(x).max() > MAX_MARK_PX:
        raise InputError(f"{where} is at ({x[0]:.6g}, {x[1]:.6g}) px, beyond ±{MAX_MARK_PX:.0e} "
                         "px; marks are pixels of the sketch (x right, y down)")
    return x


def check_camera(camera: object) -> None:
    """An :class:`InputError` unless ``camera`` can project and back-project (a Camera)."""
    for attr in ("project", "closest_on_ray"):
        if not callable(getattr(camera, attr, None)):
            raise InputError(
                f"camera must be a vdanim.camera.Camera (it has no .{attr}); recover one with "
                "vdanim.camera.recover or recover_camera_from_rigid_marks"
            )


def joint_marks(skel: Skeleton, marks: Mapping[str, Any]) -> dict[int, np.ndarray]:
    """{joint index: (2,) float64 pixel} from ``marks`` {joint name: (x, y)}; names that are
    not joints are an :class:`InputError`."""
    if not isinstance(marks, Mapping):
        raise InputError(f"marks must be a dict {{joint name: (x, y)}}, got {type(marks).__name__}")
    out: dict[int, np.ndarray] = {}
    names = set(skel.names)
    unknown = [k for k in marks if isinstance(k, str) and k not in names]
    if unknown:
        raise InputError(
            f"marks name joint(s) the skeleton does not have: {', '.join(map(repr, unknown))}; "
            "posing uses joint marks only (mesh-point marks belong to the DFFD layer)"
        )
    for name, xy in marks.items():
        i = skel.index(name)
        out[i] = mark_pixel(f"marks[{skel.names[i]!r}]", xy)
    return out


def check_points(points: Mapping[str, Any] | None) -> dict[str, np.ndarray]:
    """``points`` {name: (x, y, z)} metres (or None) as {str: (3,) float64}."""
    if points is not None and not isinstance(points, Mapping):
        raise InputError(f"points must be a dict {{name: (x, y, z)}}, got "
                         f"{type(points).__name__}")
    return {str(k): as_points(f"points[{k!r}]", v, (3,)) for k, v in (points or {}).items()}
