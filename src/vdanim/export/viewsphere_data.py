"""The view sphere as data: what an exported file carries so that a runtime (the glTF
extension ``VDANIM_view_dependent``, the TypeScript package ``vdanim-three``, the editor) can
compute :class:`vdanim.viewsphere.ViewSphere`'s weights without Qhull or vdanim.

- :func:`view_sphere_data` — a sphere's triangulation and weight rule as a JSON-safe dict
  (schema: ``docs/export.md``, "The view-sphere data").
- :class:`ViewSphereData` — that dict read back and checked (:meth:`ViewSphereData.from_dict`),
  with :meth:`ViewSphereData.weights`: the weights for a direction from the data alone, in
  numpy, the reference the TypeScript runtime is tested against (``web/vdanim-three``).
- :func:`weights_from_data` — the two together, for one direction.

The data (version 1)::

    {"version": 1, "kind": "hull",            # single | pair | hull | great_circle | one_sided
     "keys": [[x, y, z], ...],                 # (K, 3) key viewpoints, unit vectors
     "virtual": [[x, y, z], ...],              # (V, 3) virtual viewpoints (the base model)
     "triangles": [[a, b, c], ...],            # (F, 3) indices into keys ++ virtual
     "sharpness": 1.0,                         # α > 0, or the string "inf"
     "sharpening": "angular",                  # or "power"
     "snap": 1e-12}                            # weights this close to 0 or a one-hot snap

The rule (as :meth:`ViewSphere.weights_batch`; directions d are unit vectors from the
character toward the camera, :meth:`Camera.viewpoint`):

- ``single``: key 0 with weight 1.
- ``pair``: θa, θb the angles to the two keys; ``w = (θb, θa) / (θa + θb)``, snapped,
  sharpened with angles (θa, θb), snapped again.
- otherwise: for each triangle the unnormalised barycentrics ``b = [a b c]⁻¹ d``; the triangle
  is the first whose smallest coordinate is largest; its coordinates clipped at 0 and
  normalised to sum 1; when α ≠ 1 snapped and sharpened with the angles 2·atan2(|d − c|,
  |d + c|) to its corners; snapped; a virtual corner's weight goes to ``rest`` (the base
  model).

Sharpening is :func:`vdanim.viewsphere.sharpen` ("power") or
:func:`vdanim.viewsphere.sharpen_angular` ("angular"); snapping sets weights < snap to 0,
renormalises, and turns a row whose largest weight is > 1 − snap into that one-hot.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from vdanim.errors import DegenerateInputError, InputError, as_points, as_real
from vdanim.viewsphere import SHARPENING, SNAP, ViewSphere, sharpen, sharpen_angular

__all__ = [
    "VIEW_SPHERE_DATA_VERSION",
    "KINDS",
    "ViewSphereData",
    "view_sphere_data",
    "weights_from_data",
]

#: the version of the data layout written by :func:`view_sphere_data`
VIEW_SPHERE_DATA_VERSION = 1
#: the rules of :class:`vdanim.viewsphere.ViewSphere` (its ``kind``)
KINDS = ("single", "pair", "hull", "great_circle", "one_sided")
#: the fields of the data, all required
FIELDS = ("version", "kind", "keys", "virtual", "triangles", "sharpness", "sharpening", "snap")
#: how far from unit length a stored viewpoint may be (the writer stores unit vectors)
_UNIT_TOL = 1e-9
#: how many virtual viewpoints each rule has
_N_VIRTUAL = {"single": (0,), "pair": (0,), "hull": (0,), "great_circle": (2, 3),
              "one_sided": (1,)}


def view_sphere_data(sphere: ViewSphere) -> dict[str, Any]:
    """The triangulation and weight rule of ``sphere`` as JSON-safe data (plain dicts, lists,
    floats, ints and strings; see the module docstring and ``docs/export.md``).

    keys (K, 3) and virtual (V, 3) are the unit vectors the sphere computes with (bit for
    bit, so a reader reproduces its weights to rounding); triangles (F, 3) int index the K
    keys followed by the V virtual viewpoints ([] for 1 or 2 keys). ``sharpness`` is a float,
    or ``"inf"`` for the one-hot limit (JSON has no infinity).
    """
    if not isinstance(sphere, ViewSphere):
        raise InputError(f"view_sphere_data needs a ViewSphere, got {type(sphere).__name__}")
    tri = sphere.triangulation
    if tri is None:
        keys, virtual, triangles = sphere.viewpoints, np.zeros((0, 3)), []
    else:
        keys, virtual = tri.points[:tri.n_keys], tri.virtual
        triangles = [[int(i) for i in t] for t in tri.simplices]
    alpha = float(sphere.sharpness)
    return {
        "version": VIEW_SPHERE_DATA_VERSION,
        "kind": sphere.kind,
        "keys": [[float(x) for x in row] for row in keys],
        "virtual": [[float(x) for x in row] for row in virtual],
        "triangles": triangles,
        "sharpness": "inf" if np.isinf(alpha) else alpha,
        "sharpening": sphere.sharpening,
        "snap": float(SNAP),
    }


@dataclass(frozen=True)
class ViewSphereData:
    """View-sphere data read back and checked (:meth:`from_dict`).

    keys: (K, 3) float64 unit key viewpoints. virtual: (V, 3) float64 unit virtual
    viewpoints. points: (K + V, 3) the two stacked. triangles: (F, 3) int64 indices into
    ``points``. inverse: (F, 3, 3) the
    inverses of the matrices whose columns are each triangle's corners. kind, sharpening:
    str. sharpness: α > 0 (``inf`` allowed). snap: the snapping tolerance.
    """

    kind: str
    keys: np.ndarray
    virtual: np.ndarray
    points: np.ndarray
    triangles: np.ndarray
    inverse: np.ndarray
    sharpness: float
    sharpening: str
    snap: float

    @property
    def n_keys(self) -> int:
        return int(self.keys.shape[0])

    @classmethod
    def from_dict(cls, data: object) -> ViewSphereData:
        """Check ``data`` (as :func:`view_sphere_data` writes it, or parsed from JSON) and
        precompute the triangles' inverses. Anything malformed — a missing or unknown field,
        another version, wrong shapes, viewpoints off the unit sphere, indices out of range
        or unused points, a flat triangle, a rule whose key or virtual count it cannot have
        — is an :class:`InputError` naming the field."""
        if not isinstance(data, Mapping):
            raise InputError(f"view-sphere data must be a JSON object, got {type(data).__name__}")
        missing = [f for f in FIELDS if f not in data]
        if missing:
            raise InputError(f"view-sphere data is missing the fields {missing}")
        unknown = sorted(str(f) for f in data if f not in FIELDS)
        if unknown:
            raise InputError(f"view-sphere data has unknown fields {unknown}; version "
                             f"{VIEW_SPHERE_DATA_VERSION} has {list(FIELDS)}")
        version = data["version"]
        if isinstance(version, bool) or version != VIEW_SPHERE_DATA_VERSION:
            raise InputError(f"view-sphere data version {version!r} is not supported; this "
                             f"vdanim reads version {VIEW_SPHERE_DATA_VERSION}")
        kind = data["kind"]
        if not isinstance(kind, str) or kind not in KINDS:
            raise InputError(f"view-sphere data: unknown kind {kind!r}; one of {list(KINDS)}")
        keys = _unit_points("keys", data["keys"])
        virtual = _unit_points("virtual", data["virtual"])
        K, V = keys.shape[0], virtual.shape[0]
        want_k = {"single": K == 1, "pair": K == 2}.get(kind, K >= 3)
        if not want_k:
            raise InputError(f"view-sphere data: kind {kind!r} cannot have {K} keys (single: "
                             "1, pair: 2, the others: ≥ 3)")
        if V not in _N_VIRTUAL[kind]:
            raise InputError(f"view-sphere data: kind {kind!r} has {_N_VIRTUAL[kind]} virtual "
                             f"viewpoints, got {V}")
        triangles = _triangles(data["triangles"], K + V, needed=kind not in ("single", "pair"))
        points = np.vstack([keys, virtual])
        M = np.transpose(points[triangles], (0, 2, 1))  # columns a, b, c
        if len(triangles):
            flat = np.flatnonzero(np.abs(np.linalg.det(M)) <= 1e-12)
            if flat.size:
                raise InputError(f"view-sphere data: triangle {int(flat[0])} "
                                 f"{triangles[flat[0]].tolist()} is flat or passes through "
                                 "the centre; it cannot hold a direction")
        inverse = np.linalg.inv(M) if len(triangles) else np.zeros((0, 3, 3))
        alpha = data["sharpness"]
        if alpha == "inf":
            sharpness = np.inf
        else:
            sharpness = as_real("view-sphere data: sharpness", alpha,
                                what='a number > 0 or "inf"')
            if not sharpness > 0:
                raise InputError(f"view-sphere data: sharpness must be > 0, got {alpha!r}")
        rule = data["sharpening"]
        if not isinstance(rule, str) or rule not in SHARPENING:
            raise InputError(f"view-sphere data: unknown sharpening {rule!r}; one of "
                             f"{list(SHARPENING)}")
        snap = as_real("view-sphere data: snap", data["snap"], what="a number in [0, 0.5)")
        if not 0 <= snap < 0.5:
            raise InputError(f"view-sphere data: snap must be in [0, 0.5), got {snap!r}")
        return cls(kind, keys, virtual, points, triangles, inverse, float(sharpness), rule, snap)

    def weights(self, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """The weights for one direction (3,) (any non-zero length; from the character
        toward the camera), as :meth:`ViewSphere.weights` and :meth:`ViewSphere.rest_weight`
        give them: ``idx`` (m,) int key indices, ``w`` (m,) float64 their weights (m ≤ 3, the
        key corners of the direction's triangle, zero weights included), and ``rest`` the base
        model's weight, so that ``w.sum() + rest == 1``."""
        d = as_points("direction", direction, (3,))
        big = np.abs(d).max()
        if big == 0:
            raise InputError("direction is the zero vector; a view direction needs a length")
        d = d / big
        d = d / np.linalg.norm(d)
        if self.kind == "single":
            return np.zeros(1, dtype=np.int64), np.ones(1), 0.0
        if self.kind == "pair":
            ta, tb = _angle(d, self.keys[0]), _angle(d, self.keys[1])
            w = np.array([tb, ta]) / (ta + tb)
            w = self._snap(self._sharpen(self._snap(w), np.array([ta, tb])))
            return np.arange(2), w, 0.0
        b = self.inverse @ d  # (F, 3) unnormalised barycentrics in every triangle
        f = int(np.argmax(b.min(axis=1)))
        bary = np.maximum(b[f], 0.0)
        total = bary.sum()
        if not total > 0:
            raise DegenerateInputError(f"no view-sphere triangle holds the direction "
                                       f"{d.tolist()}: the triangles do not cover the sphere")
        bary = bary / total
        corners = self.triangles[f]
        if self.sharpness != 1.0:
            bary = self._sharpen(self._snap(bary), _unit_angle(d, self.points[corners]))
        bary = self._snap(bary)
        virtual = corners >= self.n_keys
        return corners[~virtual], bary[~virtual], float(bary[virtual].sum())

    def _sharpen(self, w: np.ndarray, theta: np.ndarray) -> np.ndarray:
        if self.sharpening == "power":
            return sharpen(w, self.sharpness)
        return sharpen_angular(w, theta, self.sharpness)

    def _snap(self, w: np.ndarray) -> np.ndarray:
        w = np.where(w < self.snap, 0.0, w)
        w = w / w.sum()
        k = int(np.argmax(w))
        if w[k] > 1.0 - self.snap:
            w = np.zeros_like(w)
            w[k] = 1.0
        return w


def weights_from_data(data: object, direction: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, float]:
    """``(idx, w, rest)`` for one direction (3,) from view-sphere data alone (a dict as
    :func:`view_sphere_data` writes it); see :meth:`ViewSphereData.weights`. Checks and
    inverts the data on every call: for many directions use :meth:`ViewSphereData.from_dict`
    once."""
    return ViewSphereData.from_dict(data).weights(direction)


def _unit_points(name: str, value: object) -> np.ndarray:
    if isinstance(value, list) and not value:
        return np.zeros((0, 3))
    p = as_points(f"view-sphere data: {name}", value, (None, 3))
    off = np.flatnonzero(np.abs(np.linalg.norm(p, axis=1) - 1.0) > _UNIT_TOL)
    if off.size:
        raise InputError(f"view-sphere data: {name}[{int(off[0])}] is not a unit vector "
                         f"(length {np.linalg.norm(p[off[0]]):.12g})")
    return p


def _triangles(value: object, n_points: int, *, needed: bool) -> np.ndarray:
    if not isinstance(value, list | tuple | np.ndarray):
        raise InputError(f"view-sphere data: triangles must be a list of index triples, got "
                         f"{type(value).__name__}")
    if len(value) == 0:
        if needed:
            raise InputError("view-sphere data: this kind needs triangles, got none")
        return np.zeros((0, 3), dtype=np.int64)
    if not needed:
        raise InputError("view-sphere data: single and pair spheres have no triangles")
    try:
        t = np.asarray(value)
    except (TypeError, ValueError):
        t = np.zeros(0)
    if t.ndim != 2 or t.shape[1] != 3 or t.dtype.kind not in "iu":
        raise InputError("view-sphere data: triangles must be (F, 3) integer indices")
    t = t.astype(np.int64)
    if t.min() < 0 or t.max() >= n_points:
        raise InputError(f"view-sphere data: a triangle index is out of range [0, {n_points})")
    if np.any((t[:, 0] == t[:, 1]) | (t[:, 1] == t[:, 2]) | (t[:, 0] == t[:, 2])):
        raise InputError("view-sphere data: a triangle repeats a corner")
    unused = sorted(set(range(n_points)) - set(np.unique(t).tolist()))
    if unused:
        raise InputError(f"view-sphere data: viewpoints {unused} are in no triangle")
    return t


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """The angle (radians) between unit vectors a, b (3,): atan2(|a × b|, a · b)."""
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b))


def _unit_angle(d: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Angles (radians) from the unit vector d (3,) to unit vectors c (n, 3):
    2·atan2(|d − c|, |d + c|)."""
    return 2.0 * np.arctan2(np.linalg.norm(d - c, axis=1), np.linalg.norm(d + c, axis=1))
