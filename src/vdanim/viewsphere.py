"""The view sphere (Rademacher 1999; paper §5): key viewpoints ``(K, 3)`` unit vectors, and the
blending weights they give any view direction.

The key viewpoints are normalised to the unit sphere and triangulated by their 3D convex hull
(Qhull, through :class:`scipy.spatial.ConvexHull`). A direction ``d`` leaves the hull through
one triangle (a, b, c); its weights are the barycentric coordinates of the point where it does,
``w = [a b c]⁻¹ d`` normalised to sum 1, and paper Eq. 5 blends the three key deformations
with them. Weights may be sharpened exponentially (Rademacher 1999), two ways (``sharpening=``):

- ``"angular"`` (default): ``wᵢ ← wᵢ θᵢ^(1−α) / Σⱼ wⱼ θⱼ^(1−α)``, θᵢ the angle from the view
  to corner i. α = 1 is the paper's blend; near a key and along an edge, where barycentric
  weights are in inverse proportion to the angles, it is Rademacher's ``wᵢ^α``; as α → ∞ it
  picks the corner of the containing triangle *nearest* the view (in angle).
- ``"power"``: Rademacher's ``wᵢ ← wᵢ^α / Σⱼ wⱼ^α``; as α → ∞ it picks the corner with the
  *largest barycentric weight*, which differs from the nearest one on skewed triangles.

Both are continuous over the sphere for every finite α, a partition of unity, and exact at the
keys (:func:`sharpen`, :func:`sharpen_angular`).

Rules for key sets the hull cannot triangulate (each continuous over the whole sphere, exact at
every key viewpoint, weights a partition of unity; see ``docs/animation.md``):

===================  ===========================================================================
``kind``             rule
===================  ===========================================================================
``"single"``         1 key: weight 1 everywhere.
``"pair"``           2 keys a, b: ``w_b = θ_a / (θ_a + θ_b)`` with θ the angle to each key, so
                     the weight runs linearly in arc length along the great circle through them.
``"hull"``           ≥ 3 keys whose hull holds the centre by at least sin 1°: the paper's rule.
``"great_circle"``   ≥ 3 keys within 1° of one great circle (e.g. 4 views on the equator): two
                     *virtual* viewpoints at the circle's poles, and one at the middle of the
                     largest gap between keys if that gap comes within 1° of 180°.
``"one_sided"``      otherwise (the keys lie in one hemisphere, or within 1° of it; this
                     includes 3 keys not on a great circle): one virtual viewpoint opposite the
                     keys' mean direction.
===================  ===========================================================================

Virtual viewpoints carry the *base* model (the undeformed pose): a direction that falls in a
triangle with a virtual corner gives that corner's weight to the base, so the key weights sum to
``1 − rest``. Inside the spherical polygon spanned by the keys the weights are the paper's; the
base fades in only over the directions no key covers.

Two key viewpoints closer than ``min_separation_deg`` (default 0.5°) are an error: two key
deformations that close together would switch within a fraction of a degree of camera motion,
which reads as a jump. Merge the two sketches or drop one.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from vdanim.blending import KeyLayers, KeyMeshes, MeshBlender
from vdanim.character import Character
from vdanim.errors import DegenerateInputError, InputError, as_points
from vdanim.pose import Pose
from vdanim.rig import KeyDeformation, Rig
from vdanim.sharpening import (
    SHARPENING,
    check_sharpening,
    check_sharpness,
    sharpen,
    sharpen_angular,
)

__all__ = [
    "ViewSphere",
    "SphereWeights",
    "triangulate_viewpoints",
    "sharpen",
    "sharpen_angular",
    "lattice_blend",
    "SHARPENING",
    "MIN_SEPARATION_DEG",
    "DEGENERATE_DEG",
    "SNAP",
]

#: key viewpoints closer than this (degrees) are an error
MIN_SEPARATION_DEG = 0.5
#: the one angular margin (degrees) of the degenerate cases: keys within it of a great circle
#: are "great_circle"; a hull whose centre is less than sin(it) inside is "one_sided"; a gap
#: between keys on a great circle within it of 180° is uncovered
DEGENERATE_DEG = 1.0
#: barycentric weights within this of 0 or 1 are snapped, so a key viewpoint gives its key exactly
SNAP = 1e-12
def _check_separation_deg(value: object) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"min_separation_deg must be a number of degrees, got {value!r}"
                         ) from None
    if not (np.isfinite(v) and 0 < v < 180):
        raise InputError(f"min_separation_deg must be in (0, 180) degrees, got {value!r}")
    return v


def _unit_rows(name: str, v: object) -> np.ndarray:
    """Rows of v (N, 3) scaled to unit length (any finite non-zero length, without overflow)."""
    v = as_points(name, v, (None, 3))
    big = np.abs(v).max(axis=1) if v.shape[0] else np.zeros(0)
    if np.any(big == 0):
        bad = int(np.argmax(big == 0))
        raise InputError(f"{name}[{bad}] is the zero vector; a view direction needs a length")
    v = v / big[:, None]
    return v / np.linalg.norm(v, axis=1)[:, None]


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles (radians) between unit vectors along the last axis, accurate near 0 and π."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def _unit_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles (radians) between unit vectors along the last axis: 2·atan2(|a − b|, |a + b|),
    accurate near 0 and π (no cross product needed)."""
    u, v = a - b, a + b
    return 2.0 * np.arctan2(np.sqrt(np.einsum("...i,...i->...", u, u)),
                            np.sqrt(np.einsum("...i,...i->...", v, v)))


@dataclass(frozen=True)
class SphereWeights:
    """Batched view-sphere weights for N directions.

    idx: (N, 3) int key indices, −1 where the corner is virtual (the base model) or unused.
    w: (N, 3) float their weights (0 where idx is −1).
    rest: (N,) float the base model's weight, ``1 − w.sum(1)``.
    """

    idx: np.ndarray
    w: np.ndarray
    rest: np.ndarray

    def dense(self, n_keys: int) -> np.ndarray:
        """(N, n_keys) weights of every key (zeros for keys not in the triangle)."""
        out = np.zeros((self.idx.shape[0], n_keys))
        rows = np.repeat(np.arange(self.idx.shape[0]), 3)
        ok = self.idx.reshape(-1) >= 0
        np.add.at(out, (rows[ok], self.idx.reshape(-1)[ok]), self.w.reshape(-1)[ok])
        return out


@dataclass(frozen=True)
class Triangulation:
    """The view-sphere triangulation: ``points`` (P, 3) unit vectors, the K keys first and
    then the virtual viewpoints; ``simplices`` (F, 3) triangles of point indices; ``kind`` the
    rule used (see the module docstring)."""

    points: np.ndarray
    n_keys: int
    simplices: np.ndarray
    kind: str
    inverse: np.ndarray  #: (F, 3, 3) inverses of [a b c] (columns), barycentrics = inverse @ d
    clearance: float  #: distance of the centre from the nearest hull face

    @property
    def virtual(self) -> np.ndarray:
        """(P − K, 3) the virtual viewpoints (they carry the base model)."""
        return self.points[self.n_keys:]


def _hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float] | None:
    """Triangles, their (outward normal, offset) and the centre's clearance, or None when
    Qhull finds the points flat. Degenerate (zero-area) triangles from Qhull's triangulated
    output are dropped."""
    try:
        hull = ConvexHull(points)
    except QhullError:
        return None
    simp = hull.simplices.astype(np.int64)
    eq = hull.equations  # n·x + c ≤ 0 inside, n outward unit
    # the clearance over every facet, before any is dropped: a face through the centre (e.g.
    # four keys on a great circle with the fifth on one side) has clearance 0 and zero det
    clearance = float(np.min(-eq[:, 3])) if len(eq) else -np.inf
    det = np.linalg.det(np.transpose(points[simp], (0, 2, 1)))
    keep = np.abs(det) > 1e-12
    return simp[keep], eq[keep], clearance


def _great_circle_virtuals(keys: np.ndarray, normal: np.ndarray, margin: float) -> np.ndarray:
    """The poles ±normal, plus the middle of the largest gap between keys if it is ≥ π − margin."""
    e1 = keys[0] - normal * (keys[0] @ normal)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    ang = np.sort(np.arctan2(keys @ e2, keys @ e1))
    gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi]))
    g = int(np.argmax(gaps))
    virt = [normal, -normal]
    if gaps[g] >= np.pi - margin:
        mid = ang[g] + gaps[g] / 2
        virt.append(np.cos(mid) * e1 + np.sin(mid) * e2)
    return np.array(virt)


def triangulate_viewpoints(
    viewpoints: np.ndarray, *, min_separation_deg: float = MIN_SEPARATION_DEG
) -> Triangulation:
    """Triangulate key viewpoints (K, 3) (any length, normalised here), K ≥ 3, by the rules
    of the module docstring. Raises :class:`DegenerateInputError` for near-duplicate keys."""
    keys = _unit_rows("viewpoints", viewpoints)
    min_separation_deg = _check_separation_deg(min_separation_deg)
    K = keys.shape[0]
    if K < 3:
        raise InputError("triangulate_viewpoints needs at least 3 viewpoints")
    margin = np.radians(DEGENERATE_DEG)
    # a great circle? the best plane through the centre is the smallest right singular vector
    normal = np.linalg.svd(keys)[2][-1]
    if np.max(np.abs(keys @ normal)) < np.sin(margin):
        kind = "great_circle"
        virt = _great_circle_virtuals(keys, normal, margin)
    else:
        h = _hull(keys)
        if h is not None and h[2] >= np.sin(margin):
            kind, virt = "hull", np.zeros((0, 3))
        else:
            kind = "one_sided"
            c = keys.mean(axis=0)
            if np.linalg.norm(c) < 1e-9:  # keys balanced on a plane: use its side
                c = normal * np.sign(np.sum(keys @ normal))
            virt = -(c / np.linalg.norm(c))[None, :]
    points = np.vstack([keys, virt])
    _check_separation(points, K, min_separation_deg)
    h = _hull(points)
    if h is None or h[2] < 1e-9:
        raise DegenerateInputError(
            f"could not triangulate the {K} key viewpoints (rule {kind!r}); this is a bug: "
            "please report the viewpoints"
        )
    simp, eq, clearance = h
    used = np.unique(simp)
    if used.size != points.shape[0]:
        missing = sorted(set(range(points.shape[0])) - set(used.tolist()))
        raise DegenerateInputError(
            f"Qhull dropped viewpoints {missing} from the view-sphere hull (near-duplicates?); "
            "remove or move them"
        )
    M = np.transpose(points[simp], (0, 2, 1))  # columns a, b, c
    inverse = np.linalg.inv(M)
    return Triangulation(points, K, simp, kind, inverse, clearance)


def _check_separation(points: np.ndarray, n_keys: int, min_separation_deg: float) -> None:
    ang = np.degrees(_angle(points[:, None, :], points[None, :, :]))
    np.fill_diagonal(ang, np.inf)
    i, j = np.unravel_index(np.argmin(ang), ang.shape)
    i, j = min(i, j), max(i, j)
    if ang[i, j] >= min_separation_deg:
        return
    if j < n_keys:
        raise DegenerateInputError(
            f"key viewpoints {i} and {j} are {ang[i, j]:.3g}° apart, less than "
            f"min_separation_deg={min_separation_deg}°; merge the two sketches or remove one"
        )
    raise DegenerateInputError(
        f"key viewpoint {i} is {ang[i, j]:.3g}° from the virtual viewpoint the fallback rule "
        "needs there; add a key viewpoint on the uncovered side of the sphere"
    )


class ViewSphere:
    """Blending weights (and, with models, blended meshes) over the view sphere.

    models: sequence of K objects with a ``viewpoint`` (3,) (e.g. :class:`ViewDependentModel`),
    K ≥ 1. sharpness: α > 0 of the exponential sharpening (1 = the paper's blend, ``np.inf`` =
    the one-hot limit). sharpening: "angular" (default; α → ∞ picks the nearest corner of the
    view's triangle) or "power" (Rademacher's wᵢ^α; α → ∞ picks the largest barycentric
    weight); see the module docstring. min_separation_deg: closer key viewpoints are an error.
    character: the :class:`~vdanim.rig.Rig` the models deform, or a Character (its default rig)
    — needed by :meth:`deform`, not by the weights. base: the undeformed :class:`Pose` that
    directions no key covers blend toward (see the module docstring; default the rest pose),
    posed without offsets. dtype: float64 or float32 for the blended meshes (float32 halves the
    bytes a frame moves). blender: a :class:`vdanim.blending.MeshBlender` to share (else one is
    built for the rig on first use); its lattice blend must be the key deformations'.

    Models for :meth:`deform` need ``pose`` (a :class:`Pose`) and ``deformation`` (a
    :class:`~vdanim.deform.KeyDeformation`, or None for the posed mesh alone), as
    :class:`vdanim.vdd.ViewDependentModel` has. The triangulation is built here and the key
    meshes / rig on the first :meth:`deform`; each call after that only blends.
    """

    def __init__(
        self,
        models: Sequence[Any],
        sharpness: float = 1.0,
        *,
        sharpening: str = "angular",
        min_separation_deg: float = MIN_SEPARATION_DEG,
        character: Rig | Character | None = None,
        base: Pose | None = None,
        dtype: Any = np.float64,
        blender: MeshBlender | None = None,
    ) -> None:
        if isinstance(models, str | bytes) or not isinstance(models, Iterable):
            raise InputError("a ViewSphere needs a sequence of view-dependent models, got "
                             f"{type(models).__name__}")
        models = list(models)
        if not models:
            raise InputError("a ViewSphere needs at least one key viewpoint")
        try:
            vps = [m.viewpoint for m in models]
        except AttributeError:
            raise InputError(
                "ViewSphere models need a .viewpoint; for bare directions use "
                "ViewSphere.from_viewpoints(dirs)"
            ) from None
        self.viewpoints = _unit_rows("viewpoints", as_points("viewpoints", vps, (None, 3)))
        if character is not None and not isinstance(character, Rig | Character):
            raise InputError(f"character must be a Rig or a Character, got "
                             f"{type(character).__name__}")
        if base is not None and not isinstance(base, Pose):
            raise InputError(f"base must be a Pose (or None for the rest pose), got "
                             f"{type(base).__name__}")
        if blender is not None and not isinstance(blender, MeshBlender):
            raise InputError(f"blender must be a MeshBlender, got {type(blender).__name__}")
        self.models = models
        #: the rig the models deform (None: weights only)
        self.rig = None if character is None else Rig.of(character)
        self.character = None if self.rig is None else self.rig.character
        self.base = base
        try:
            self.dtype = np.dtype(dtype)
        except TypeError:
            raise InputError(f"dtype must be float32 or float64, got {dtype!r}") from None
        if self.dtype not in (np.float32, np.float64):
            raise InputError(f"dtype must be float32 or float64, got {self.dtype}")
        self.sharpness = check_sharpness(sharpness)
        self.sharpening = check_sharpening(sharpening)
        min_separation_deg = _check_separation_deg(min_separation_deg)
        self.n_keys = self.viewpoints.shape[0]
        if self.n_keys >= 3:
            self.triangulation: Triangulation | None = triangulate_viewpoints(
                self.viewpoints, min_separation_deg=min_separation_deg
            )
            self.kind = self.triangulation.kind
        else:
            self.triangulation = None
            self.kind = "single" if self.n_keys == 1 else "pair"
            if self.n_keys == 2:
                _check_separation(self.viewpoints, 2, min_separation_deg)
        self._vertex: Any = None
        self._layered: Any = None
        self._blender = blender

    @classmethod
    def from_viewpoints(
        cls, viewpoints: np.ndarray, sharpness: float = 1.0, **kwargs: Any
    ) -> ViewSphere:
        """A weights-only sphere from key directions (K, 3) (tests, export)."""
        vps = as_points("viewpoints", viewpoints, (None, 3))
        return cls([_Viewpoint(v) for v in vps], sharpness, **kwargs)

    # -- weights ---------------------------------------------------------------------------
    def weights_batch(self, directions: np.ndarray) -> SphereWeights:
        """Weights for directions (N, 3) (any length; unit vectors from the target toward the
        camera, as :meth:`Camera.viewpoint` gives them)."""
        d = _unit_rows("directions", directions)
        N = d.shape[0]
        if self.n_keys == 1:
            idx = np.full((N, 3), -1)
            idx[:, 0] = 0
            w = np.zeros((N, 3))
            w[:, 0] = 1.0
            return SphereWeights(idx, w, np.zeros(N))
        if self.n_keys == 2:
            ta = _angle(d, self.viewpoints[0])
            tb = _angle(d, self.viewpoints[1])
            w2 = np.stack([tb, ta], axis=1) / (ta + tb)[:, None]
            w2 = _snap(self._sharpen(_snap(w2), np.stack([ta, tb], axis=1)))
            idx = np.tile(np.array([0, 1, -1]), (N, 1))
            w = np.concatenate([w2, np.zeros((N, 1))], axis=1)
            return SphereWeights(idx, w, np.zeros(N))
        tri = self.triangulation
        assert tri is not None
        f, bary = _locate(tri.inverse, d)
        np.maximum(bary, 0.0, out=bary)
        total = bary.sum(axis=1, keepdims=True)
        if not np.all(total > 0):  # the cones cover the sphere: never, unless a bug
            bad = d[int(np.argmin(total[:, 0]))]
            raise DegenerateInputError(
                f"no view-sphere triangle holds the direction {bad.tolist()} (rule "
                f"{self.kind!r}); this is a bug: please report the viewpoints")
        bary /= total
        corners = tri.simplices[f]
        if self.sharpness != 1.0:  # snapped first: at a key the other corners' rounding
            # noise (~1e-17) would outweigh the key's own θ ≈ 0 term when α < 1
            bary = self._sharpen(_snap(bary), _unit_angle(d[:, None, :], tri.points[corners]))
        bary = _snap(bary)
        virtual = corners >= tri.n_keys
        idx = np.where(virtual, -1, corners)
        w = np.where(virtual, 0.0, bary)
        return SphereWeights(idx, w, np.where(virtual, bary, 0.0).sum(axis=1))

    def _sharpen(self, w: np.ndarray, theta: np.ndarray) -> np.ndarray:
        if self.sharpening == "power":
            return sharpen(w, self.sharpness)
        return sharpen_angular(w, theta, self.sharpness)

    def weights(self, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The (up to 3) keys and their weights for one direction (3,).

        Returns ``idx`` (m,) int indices into the models and ``w`` (m,) their non-negative
        weights, m ≤ 3, summing to ``1 − rest_weight(direction)`` (1 wherever a key covers the
        direction). Virtual (base) corners are left out.
        """
        d = as_points("direction", direction, (3,))
        sw = self.weights_batch(d[None, :])
        keep = sw.idx[0] >= 0
        return sw.idx[0][keep], sw.w[0][keep]

    def rest_weight(self, direction: np.ndarray) -> float:
        """The base model's weight for one direction (3,): 0 wherever keys cover it."""
        d = as_points("direction", direction, (3,))
        return float(self.weights_batch(d[None, :]).rest[0])

    def weight_matrix(self, directions: np.ndarray) -> np.ndarray:
        """(N, K) dense key weights for directions (N, 3); the rest of each row is the base's."""
        return self.weights_batch(directions).dense(self.n_keys)

    # -- meshes ----------------------------------------------------------------------------
    def _rig(self) -> MeshBlender:
        if self.rig is None:
            raise InputError("ViewSphere.deform needs the rig or character: ViewSphere(models, "
                             "character=rig)")
        blender = self._blender
        blend = lattice_blend(self.models)
        if blender is None:
            blender = MeshBlender(self.rig, blend=blend or "linear", dtype=self.dtype)
            self._blender = blender
        elif blend is not None and blender.blend != blend:
            raise InputError(f"the key deformations were made with the {blend!r} lattice blend "
                             f"but the blender given uses {blender.blend!r}; build it with "
                             f"MeshBlender(rig, blend={blend!r})")
        if blender.dtype != self.dtype:
            raise InputError(f"the blender's dtype {blender.dtype} is not the sphere's "
                             f"{self.dtype}")
        return blender

    def vertex_blender(self) -> Any:
        """The precomputed key meshes of the "vertex" mode (:class:`vdanim.blending.KeyMeshes`),
        built on first use: each model's deformed mesh at its key pose, and the base mesh."""
        if self._vertex is None:
            rig = self._rig()
            meshes = []
            for k, m in enumerate(self.models):
                pose, keys = _model_pose(m), _model_keys(m)
                pose.check_matches(rig.skeleton)
                for _, key in keys:
                    rig.check_key(key, f"model {k}'s deformation")
                meshes.append(rig.mesh(pose, keys))
            self._vertex = KeyMeshes(np.stack(meshes), rig.mesh(self._base_pose()),
                                     dtype=self.dtype)
        return self._vertex

    def layered_blender(self) -> Any:
        """The precomputed key poses and offsets of the "layered" mode
        (:class:`vdanim.blending.KeyLayers`), built on first use."""
        if self._layered is None:
            self._layered = KeyLayers(self._rig(), [_model_pose(m) for m in self.models],
                                      [getattr(m, "deformation", None) for m in self.models],
                                      self._base_pose())
        return self._layered

    def _base_pose(self) -> Any:
        if self.base is not None:
            return self.base
        return Pose.rest(self.character.skeleton)

    def deform(self, direction: np.ndarray, mode: str = "vertex",
               out: np.ndarray | None = None) -> np.ndarray:
        """The blended mesh (V, 3) for a view direction (3,).

        mode: "vertex" — paper Eq. 5, each vertex the weighted sum of the key deformed meshes
        (and the base mesh for its weight); "layered" — the key poses blended as rotations
        (quaternions, :func:`vdanim.rotations.quat_blend`), the skeleton-relative lattice
        offsets blended linearly, then the mesh posed and deformed through the lattice, which
        keeps limbs from shrinking when key poses differ a lot. out: optional preallocated
        (V, 3) array of the sphere's dtype (C-contiguous), filled and returned.
        """
        if mode not in ("vertex", "layered"):
            raise InputError(f"unknown blend mode {mode!r}; use 'vertex' or 'layered'")
        idx, w = self.weights(direction)
        rest = max(0.0, 1.0 - float(w.sum()))
        if mode == "vertex":
            return self.vertex_blender().blend(idx, w, rest, out=out)
        return self.layered_blender().mesh(idx, w, rest, out=out)


def lattice_blend(models: Sequence[Any]) -> str | None:
    """The lattice blend ("linear" / "dual_quaternion") the models' key deformations were made
    with, None if no model has one; an error if they mix blends or a deformation is not a
    :class:`~vdanim.deform.KeyDeformation`."""
    blends = set()
    for k, m in enumerate(models):
        d = getattr(m, "deformation", None)
        if d is None:
            continue
        if not isinstance(d, KeyDeformation):
            raise InputError(f"model {k}'s deformation must be a KeyDeformation or None, got "
                             f"{type(d).__name__}")
        blends.add(d.blend)
    if len(blends) > 1:
        raise InputError(f"the key deformations mix lattice blends {sorted(blends)}; make them "
                         "with one blend")
    return blends.pop() if blends else None


def _model_pose(m: Any) -> Any:
    try:
        p = m.pose
    except AttributeError:
        raise InputError("ViewSphere.deform needs models with a .pose (ViewDependentModel); "
                         "a sphere from bare viewpoints has only weights") from None
    if not isinstance(p, Pose):
        raise InputError(f"a model's pose must be a Pose, got {type(p).__name__}")
    return p


def _model_keys(m: Any) -> list[tuple[float, Any]]:
    d = getattr(m, "deformation", None)
    return [] if d is None else [(1.0, d)]


def _locate(inverse: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The triangle (N,) whose cone holds each direction d (N, 3), and the unnormalised
    barycentric coordinates (N, 3) there.

    The cones of the hull triangles partition space (the hull holds the centre), so exactly
    one triangle gives coordinates ``[a b c]⁻¹ d`` that are all ≥ 0; it is found as the one
    whose smallest coordinate is largest. (The ray's exit plane alone is not enough: Qhull
    splits a planar face of 4+ viewpoints into triangles that share one plane.)
    """
    F = inverse.shape[0]
    f = np.empty(d.shape[0], dtype=np.int64)
    chunk = max(1, 2_000_000 // (3 * F))
    for s in range(0, d.shape[0], chunk):
        b = np.einsum("fij,nj->nfi", inverse, d[s:s + chunk])
        f[s:s + chunk] = np.argmax(b.min(axis=2), axis=1)
    return f, np.einsum("nij,nj->ni", inverse[f], d)


@dataclass(frozen=True)
class _Viewpoint:
    viewpoint: np.ndarray


def _snap(w: np.ndarray) -> np.ndarray:
    """Weights within SNAP of 0 become 0 and rows within SNAP of a one-hot become it, so a
    key viewpoint reproduces its key deformation exactly (to the last bit)."""
    w = np.where(w < SNAP, 0.0, w)
    w /= w.sum(axis=-1, keepdims=True)
    hot = w.max(axis=-1, keepdims=True) > 1.0 - SNAP
    if np.any(hot):
        one = np.zeros_like(w)
        np.put_along_axis(one, np.argmax(w, axis=-1)[..., None], 1.0, axis=-1)
        w = np.where(hot, one, w)
    return w
