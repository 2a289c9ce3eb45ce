"""Viewpoints in the character's terms: the six named views, view hints, and a viewpoint in words.

A viewpoint ``v`` (3,) is a unit vector from the character (its root, or the marks' centroid)
toward the camera (DESIGN.md). The character stands with +Y up and faces +Z, so its left hand
is at +X:

==========  =============  ===================================================
view        viewpoint      the camera is ...
==========  =============  ===================================================
``front``   (0, 0, 1)      in front of the character, looking at its face
``back``    (0, 0, −1)     behind it
``left``    (1, 0, 0)      at the character's left (its left hand nearest)
``right``   (−1, 0, 0)     at the character's right
``top``     (0, 1, 0)      above it, looking down
``bottom``  (0, −1, 0)     below it, looking up
==========  =============  ===================================================

Azimuth and elevation (degrees): ``az = atan2(vx, vz)`` — 0 front, +90 the character's left,
±180 back, −90 right — and ``el = asin(vy)``, positive when the camera is above.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from vdanim.errors import InputError, as_number, as_points
from vdanim.tolerances import tol

__all__ = [
    "VIEWS",
    "DEFAULT_VIEW_TOLERANCE_DEG",
    "view_direction",
    "check_view_tolerance",
    "angle_deg",
    "azimuth_elevation",
    "describe_viewpoint",
]

#: the named views: viewpoint (3,) unit, from the character toward the camera
VIEWS: Mapping[str, tuple[float, float, float]] = {
    "front": (0.0, 0.0, 1.0),
    "back": (0.0, 0.0, -1.0),
    "left": (1.0, 0.0, 0.0),
    "right": (-1.0, 0.0, 0.0),
    "top": (0.0, 1.0, 0.0),
    "bottom": (0.0, -1.0, 0.0),
}
#: how far (degrees) a camera may be from a view hint when no tolerance is given
DEFAULT_VIEW_TOLERANCE_DEG = 30.0

_SIDES = (("front", 0.0), ("left", 90.0), ("back", 180.0), ("right", -90.0))
_QUIET_DEG = 0.5  #: offsets below this are not worth a word


def view_direction(view: object) -> tuple[str, np.ndarray]:
    """``(label, direction)`` of a view hint: a name of :data:`VIEWS` or a 3-vector.

    ``direction`` (3,) float is the unit viewpoint; ``label`` is the name, or the normalised
    vector written ``"(x, y, z)"``. Raises :class:`InputError` for an unknown name (the names
    are lower case), a vector that is not 3 finite numbers, or the zero vector.
    """
    if isinstance(view, str):
        if view not in VIEWS:
            raise InputError(
                f"unknown view {view!r}; choose one of " + ", ".join(map(repr, VIEWS))
                + " or give a viewpoint (x, y, z) from the character toward the camera"
            )
        return view, np.array(VIEWS[view], dtype=np.float64)
    try:
        d = as_points("view", view, (3,))
    except InputError:
        raise InputError(
            f"view must be one of {', '.join(map(repr, VIEWS))} or a viewpoint (x, y, z) — "
            f"3 finite numbers, from the character toward the camera — got {view!r}"
        ) from None
    n = float(np.linalg.norm(d))
    if not n > tol.zero:
        raise InputError("view (0, 0, 0) has no direction; give a non-zero viewpoint (x, y, z) "
                         "from the character toward the camera, e.g. (0, 0, 1) for the front")
    d = d / n
    return "(" + ", ".join(f"{c:.3f}" for c in d) + ")", d


def check_view_tolerance(tolerance_deg: object) -> float:
    """``tolerance_deg`` as a float in (0, 180] degrees, or raise :class:`InputError`."""
    t = as_number("view_tolerance_deg", tolerance_deg)
    if not 0.0 < t <= 180.0:
        raise InputError(
            f"view_tolerance_deg must be in (0, 180] degrees (how far the camera may be from "
            f"the hinted view), got {t:g}"
        )
    return t


def angle_deg(u: np.ndarray, v: np.ndarray) -> float:
    """Angle (degrees) between unit vectors ``u`` (3,) and ``v`` (3,)."""
    return float(np.degrees(np.arccos(np.clip(float(u @ v), -1.0, 1.0))))


def azimuth_elevation(viewpoint: object) -> tuple[float, float]:
    """``(azimuth, elevation)`` in degrees of a viewpoint (3,) (normalised here): azimuth
    0 front, +90 the character's left, ±180 back, −90 right; elevation + above."""
    v = _unit(viewpoint)
    return (float(np.degrees(np.arctan2(v[0], v[2]))),
            float(np.degrees(np.arcsin(np.clip(v[1], -1.0, 1.0)))))


def describe_viewpoint(viewpoint: object) -> str:
    """A viewpoint (3,) in words, relative to the nearest of the six named views.

    Side views (|elevation| ≤ 45°): the nearest of front / left / back / right by azimuth,
    then the elevation ("12° from below") and the azimuth's offset from that view ("5° to
    the character's left" for front and back; "toward the front"/"toward the back" for left
    and right). Views from above or below (|elevation| > 45°): "top" / "bottom", then how far
    the camera is from straight above/below and toward which side ("top, 20° toward the
    front"; diagonals such as "the character's front-left" when the side is between two).
    Offsets under 0.5° are left out; angles are rounded to whole degrees.

    >>> describe_viewpoint((0.0, -0.2, 1.0))
    'front, 11° from below'
    """
    v = _unit(viewpoint)
    az, el = azimuth_elevation(v)
    if abs(el) > 45.0:
        name = "top" if el > 0 else "bottom"
        tilt = 90.0 - abs(el)
        if tilt < _QUIET_DEG:
            return name
        return f"{name}, {tilt:.0f}° toward the {_horizontal_side(az)}"
    side, side_az = min(_SIDES, key=lambda s: abs(_wrap(az - s[1])))
    parts = [side]
    if abs(el) >= _QUIET_DEG:
        parts.append(f"{abs(el):.0f}° from {'above' if el > 0 else 'below'}")
    off = abs(_wrap(az - side_az))
    if off >= _QUIET_DEG:
        if side in ("front", "back"):
            parts.append(f"{off:.0f}° to the character's {'left' if v[0] > 0 else 'right'}")
        else:
            parts.append(f"{off:.0f}° toward the {'front' if v[2] > 0 else 'back'}")
    return ", ".join(parts)


def _horizontal_side(az: float) -> str:
    """The side an azimuth (degrees) points to, in eighths: 'front', "character's front-left" …"""
    names = ["front", "character's front-left", "character's left", "character's back-left",
             "back", "character's back-right", "character's right", "character's front-right"]
    return names[int(np.round(_wrap(az) / 45.0)) % 8]


def _wrap(deg: float) -> float:
    """An angle in degrees wrapped to (−180, 180]."""
    w = (deg + 180.0) % 360.0 - 180.0
    return 180.0 if w == -180.0 else w


def _unit(viewpoint: object) -> np.ndarray:
    v = as_points("viewpoint", viewpoint, (3,))
    n = float(np.linalg.norm(v))
    if not n > tol.zero:
        raise InputError("the viewpoint (0, 0, 0) has no direction; give a non-zero (x, y, z)")
    return v / n
