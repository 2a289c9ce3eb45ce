"""Rays against a triangle mesh: where a ray enters and leaves it, and the point a click
puts a new skeleton joint at — inside the mesh, halfway between where the ray enters the
body part it hits first and where it leaves it (a joint lives on the axis of its limb), or,
when the ray misses the mesh, where it crosses a plane (the editor's: through the parent
joint, facing the camera). Layer: math (arrays only).

Arrays: vertices ``V (N, 3)`` float, faces ``F (M, 3)`` int, a ray ``origin (3,)`` and
``direction (3,)`` (any length), in the same units (metres).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from vdanim.errors import InputError

__all__ = ["RayHits", "ray_mesh_hits", "ray_plane_point", "Placement", "first_part",
           "place_on_ray"]

#: hits closer than this fraction of the mesh's size along a ray are one crossing (a ray
#: through a shared edge or vertex meets every triangle there at the same distance)
_SAME_HIT = 1e-7
#: two parts of the mesh this close along a ray (a fraction of its size) are one part
PART_GAP = 0.0025


@dataclass(frozen=True)
class RayHits:
    """Where a ray crosses a mesh, nearest first: ``t (K,)`` distances along the unit
    direction, ``faces (K,)`` the faces crossed, ``entering (K,)`` bool — the ray goes in
    through the face (it points against the face's normal, counter-clockwise winding)."""

    t: np.ndarray
    faces: np.ndarray
    entering: np.ndarray

    def points(self, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
        return np.asarray(origin, float) + self.t[:, None] * _unit(direction)[None]


def _vec3(v: Sequence[float], what: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InputError(f"{what} must be 3 finite numbers, got {v!r}")
    return a


def _unit(d: Sequence[float], what: str = "a ray's direction") -> np.ndarray:
    a = _vec3(d, what)
    n = float(np.linalg.norm(a))
    if n < 1e-12:
        raise InputError(f"{what} must not be all 0")
    return a / n


def ray_mesh_hits(vertices: np.ndarray, faces: np.ndarray, origin: Sequence[float],
                  direction: Sequence[float]) -> RayHits:
    """Every crossing of the ray (t > 0) with the mesh, nearest first; crossings at the same
    distance (a shared edge) counted once. The Möller–Trumbore ray–triangle test (Möller &
    Trumbore, "Fast, minimum storage ray-triangle intersection", JGT 1997), on all faces at
    once."""
    V = np.asarray(vertices, dtype=float)
    F = np.asarray(faces, dtype=np.int64)
    o = _vec3(origin, "a ray's origin")
    d = _unit(direction)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    e1, e2 = b - a, c - a
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-18
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = o - a
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ d) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    eps = 1e-12
    hit = ok & (u >= -eps) & (v >= -eps) & (u + v <= 1 + eps) & (t > 0)
    idx = np.flatnonzero(hit)
    order = idx[np.argsort(t[idx], kind="stable")]
    tt = t[order]
    # det = e1 · (d × e2) = −d · (e1 × e2) = −d · n (n: the counter-clockwise face's normal),
    # so the ray goes in through the face (d · n < 0) exactly when det > 0
    entering = det[order] > 0
    size = float(np.max(V.max(0) - V.min(0))) if V.size else 1.0
    keep = np.ones(tt.size, dtype=bool)
    keep[1:] = np.diff(tt) > _SAME_HIT * max(size, 1e-12)
    return RayHits(tt[keep], order[keep], entering[keep])


def ray_plane_point(origin: Sequence[float], direction: Sequence[float],
                    point: Sequence[float], normal: Sequence[float]) -> np.ndarray | None:
    """Where the ray crosses the plane through ``point`` with ``normal`` (None when it runs
    parallel to it or the plane is behind the origin)."""
    o = _vec3(origin, "a ray's origin")
    d = _unit(direction)
    p = _vec3(point, "a plane's point")
    n = _unit(normal, "a plane's normal")
    den = float(d @ n)
    if abs(den) < 1e-9:
        return None
    t = float((p - o) @ n) / den
    return None if t <= 0 else o + t * d


@dataclass(frozen=True)
class Placement:
    """Where a click puts a joint: ``position (3,)``; ``on``: ``"mesh"`` (halfway between
    ``entry`` and ``exit``, the ray's first crossings in and out of the mesh) or ``"plane"``
    (the ray missed the mesh)."""

    position: np.ndarray
    on: str
    entry: np.ndarray | None = None
    exit: np.ndarray | None = None

    @property
    def depth(self) -> float:
        """The mesh's thickness along the ray where it was hit (m; 0 on the plane)."""
        return 0.0 if self.entry is None or self.exit is None else float(
            np.linalg.norm(self.exit - self.entry))


def first_part(hits: RayHits, gap: float) -> tuple[int, int] | None:
    """(entry, exit): indices into ``hits`` of where the ray goes into the first part of the
    mesh it meets and where it comes out of it — the crossings counted in and out, so that
    overlapping shells (a segmented figure: upper arm, elbow, forearm) are one part, and a
    gap of at most ``gap`` between two parts that touch does not end it. None without an
    entry; the last crossing is the exit when the count never returns to 0 (an open mesh)."""
    ent = hits.entering
    n = ent.size
    start = next((k for k in range(n) if ent[k]), None)
    if start is None:
        return None
    depth, end = 0, n - 1
    for k in range(start, n):
        depth += 1 if ent[k] else -1
        if depth <= 0:
            depth, end = 0, k
            nxt = next((m for m in range(k + 1, n) if ent[m]), None)
            if nxt is None or hits.t[nxt] - hits.t[k] > gap:
                break
    return start, end


def place_on_ray(vertices: np.ndarray, faces: np.ndarray, origin: Sequence[float],
                 direction: Sequence[float], plane_point: Sequence[float],
                 plane_normal: Sequence[float] | None = None,
                 gap: float | None = None) -> Placement:
    """The point a click along the ray puts a new joint at: inside the mesh, halfway
    between where the ray goes into the first part of the mesh it meets and where it comes
    out of it (:func:`first_part`; ``gap`` defaults to :data:`PART_GAP` of the mesh's size,
    4.5 mm on the 1.8 m mannequin) — a joint lives inside its body part; when the ray misses
    the mesh, its crossing with the plane through ``plane_point`` with ``plane_normal``
    (default: facing the ray). :class:`~vdanim.errors.InputError` when it misses both."""
    o = _vec3(origin, "a ray's origin")
    d = _unit(direction)
    V = np.asarray(vertices, dtype=float)
    hits = ray_mesh_hits(V, faces, o, d)
    if gap is None:
        gap = PART_GAP * (float(np.max(V.max(0) - V.min(0))) if V.size else 1.0)
    part = first_part(hits, gap)
    if part is not None:
        pts = hits.points(o, d)
        a, b = pts[part[0]], pts[part[1]]
        return Placement((a + b) / 2, "mesh", a, b)
    n = d if plane_normal is None else _unit(plane_normal, "the plane's normal")
    p = ray_plane_point(o, d, plane_point, n)
    if p is None:
        raise InputError("the click's ray misses the model and runs away from the plane "
                         "through the parent joint: click on the model, or nearer the parent")
    return Placement(p, "plane")
