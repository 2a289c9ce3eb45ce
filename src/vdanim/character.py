"""``Character``: a triangle mesh ``V (V, 3)`` / ``F (F, 3)`` with an embedded :class:`Skeleton`,
optional skin weights, and named points on the mesh surface.

Conventions (DESIGN.md; pinned by ``test_convention_*`` tests)
--------------------------------------------------------------
- **World**: +Y up, metres, the character facing +Z, its left on +X (glTF's frame). Loaders
  convert assets into this frame and say so in their docstrings.
- **Rest mesh**: ``vertices`` are the rest positions *consistent with*
  ``skeleton.rest_world``: skinning with the rest pose is the identity, and for a pose
  ``x′ = Σ_b w_b · W_b(pose) · W_b(rest)⁻¹ · x`` (:meth:`Character.skinned_vertices`,
  :func:`vdanim.skinning.linear_blend`). For a glTF skin the rest mesh is the mesh skinned by
  the node rest pose, ``x = Σᵢ wᵢ · jointWorldᵢ · inverseBindᵢ · x_bind`` (glTF 2.0 §3.7.3),
  so that the formula above reproduces the asset's own skinning for any pose of its joints.
  Downstream code (lattice, IK, export) relies on this.
- **Skin**: ``skin_joints (V, K) int`` index joints (a *bone* is the joint whose frame it moves
  with); ``skin_weights (V, K) float`` are ≥ 0 and each row sums to 1. Artificial joints carry
  no weight. ``inverse_bind_matrices`` (J, 4, 4) are derived, ``W_b(rest)⁻¹``: with them and
  ``vertices`` as bind positions, glTF's formula gives exactly :meth:`skinned_vertices`.
- **Surface points**: named ``(face, barycentric)`` points on the mesh (``surface_points``),
  the paper's "point on the base mesh itself" used as a correspondence; they move with
  whatever vertex positions you evaluate them on.

Editing
-------
A ``Character`` is immutable (a frozen dataclass): the embedding-tool edits (:meth:`add_joint`,
:meth:`move_joint`, :meth:`rename_joint`, :meth:`reparent`, :meth:`remove_joint`,
:meth:`add_artificial_joint`, :meth:`add_surface_point`, …) return a **new** Character whose
skin indices follow the new joint order; the mesh never moves. They delegate to the
:class:`~vdanim.skeleton.Skeleton` edits of the same names.

Lattice
-------
The tetrahedral lattice that carries the mesh (paper §4.3.1) is not part of the character:
a :class:`vdanim.rig.Rig` holds the character, its lattice and the binding of its mesh.
:attr:`Character.default_rig` is the rig with a default lattice, built once on first use
(:meth:`Character.posed_vertices` uses it); an edited character is a new object, so it gets
its own.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np

from vdanim.errors import AssetError, InputError, as_int, as_points
from vdanim.pose import Pose
from vdanim.rig import Rig
from vdanim.skeleton import Skeleton, rigid_inverse
from vdanim.skinning import linear_blend

__all__ = [
    "Character",
    "MAX_COORDINATE_M",
    "SurfacePoints",
    "check_skin",
    "closest_surface_point",
    "WEIGHT_SUM_TOL",
]

#: rows of ``skin_weights`` must sum to 1 within this (loaders renormalise first)
WEIGHT_SUM_TOL = 1e-6


# ----------------------------------------------------------------------------------------
# surface points
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SurfacePoints:
    """Named points on the mesh surface: ``names`` (M), ``faces (M,) int`` triangle indices,
    ``barycentric (M, 3) float`` coordinates in those triangles (rows sum to 1)."""

    names: tuple[str, ...] = ()
    faces: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    barycentric: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self) -> None:
        for n in self.names:
            if not isinstance(n, str) or not n.strip():
                raise AssetError(f"a surface point has the name {n!r}; names must be "
                                 "non-empty strings")
        object.__setattr__(self, "names", tuple(str(n) for n in self.names))
        try:
            faces = np.asarray(self.faces)
            bary = np.asarray(self.barycentric, dtype=np.float64).reshape(-1, 3)
        except (TypeError, ValueError) as exc:
            raise AssetError(f"surface points need integer faces and (M, 3) barycentric "
                             f"coordinates ({exc})") from None
        if faces.size and faces.dtype.kind not in "iu":
            raise AssetError(f"surface point faces must be integers, got {faces.dtype}")
        faces = faces.astype(np.int64).reshape(-1)
        object.__setattr__(self, "faces", faces)
        object.__setattr__(self, "barycentric", bary)
        M = len(self.names)
        if faces.size and faces.min() < 0:
            k = int(np.argmin(faces))
            raise AssetError(f"surface point {self.names[k]!r} is on face {int(faces[k])}, "
                             "which does not exist")
        if faces.shape != (M,) or bary.shape != (M, 3):
            raise AssetError(
                f"surface points need one face and one barycentric triple per name ({M}); "
                f"got faces {faces.shape}, barycentric {bary.shape}"
            )
        if len(set(self.names)) != M:
            dup = next(n for n in self.names if self.names.count(n) > 1)
            raise AssetError(f"surface point name {dup!r} appears twice")
        for i in range(M):
            b = bary[i]
            if not np.all(np.isfinite(b)) or np.any(b < -1e-9) or abs(b.sum() - 1) > 1e-9:
                raise AssetError(
                    f"surface point {self.names[i]!r}: barycentric coordinates {b.tolist()} "
                    "must be ≥ 0 and sum to 1"
                )

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise InputError(
                f"no surface point named {name!r}; there are: {', '.join(self.names) or 'none'}"
            ) from None

    def positions(self, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
        """(M, 3) positions of the points on a mesh with these ``vertices (V, 3)``/``faces``."""
        tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)[self.faces]]  # (M,3,3)
        return np.einsum("mk,mkd->md", self.barycentric, tri)

    def added(self, name: str, face: int, barycentric: Sequence[float]) -> SurfacePoints:
        return SurfacePoints(
            self.names + (name,),
            np.append(self.faces, int(face)),
            np.vstack([self.barycentric, np.asarray(barycentric, dtype=np.float64)[None]]),
        )

    def removed(self, name: str) -> SurfacePoints:
        i = self.index(name)
        keep = np.arange(len(self)) != i
        return SurfacePoints(
            tuple(n for n, k in zip(self.names, keep, strict=True) if k),
            self.faces[keep],
            self.barycentric[keep],
        )


def closest_surface_point(
    vertices: np.ndarray, faces: np.ndarray, point: np.ndarray
) -> tuple[int, np.ndarray, float]:
    """The point of the triangle mesh nearest to ``point (3,)``.

    vertices: (V, 3) float; faces: (F, 3) int. Returns ``(face, barycentric (3,), distance)``.
    Vectorised over all triangles (closest point on a triangle by its Voronoi regions,
    Ericson, *Real-Time Collision Detection* §5.1.5); degenerate triangles are skipped.
    """
    V = as_points("vertices", vertices, (None, 3))
    F = np.asarray(faces)
    if F.ndim != 2 or F.shape[1] != 3 or F.shape[0] == 0 or F.dtype.kind not in "iu":
        raise InputError(f"faces must be a non-empty (F, 3) int array, got {F.dtype} {F.shape}")
    F = F.astype(np.int64)
    if F.min() < 0 or F.max() >= len(V):
        raise InputError(f"faces reference vertices outside 0..{len(V) - 1}")
    p = as_points("point", point, (3,))
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    n = len(F)
    # start from the interior solution, then overwrite region by region (later wins)
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v = vb / denom
        w = vc / denom
        u = 1 - v - w
        bary = np.stack([u, v, w], axis=1)

        def put(mask: np.ndarray, uu, vv, ww) -> None:
            bary[mask] = np.stack(
                [np.broadcast_to(x, (n,))[mask] for x in (uu, vv, ww)], axis=1
            )

        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        put((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), 0.0, 1 - t_bc, t_bc)
        t_ac = d2 / (d2 - d6)
        put((vb <= 0) & (d2 >= 0) & (d6 <= 0), 1 - t_ac, 0.0, t_ac)
        t_ab = d1 / (d1 - d3)
        put((vc <= 0) & (d1 >= 0) & (d3 <= 0), 1 - t_ab, t_ab, 0.0)
        put((d6 >= 0) & (d5 <= d6), 0.0, 0.0, 1.0)
        put((d3 >= 0) & (d4 <= d3), 0.0, 1.0, 0.0)
        put((d1 <= 0) & (d2 <= 0), 1.0, 0.0, 0.0)
    q = bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c
    dist = np.linalg.norm(q - p, axis=1)
    dist[~np.all(np.isfinite(bary), axis=1)] = np.inf
    f = int(np.argmin(dist))
    if not np.isfinite(dist[f]):
        raise InputError("the mesh has no non-degenerate triangle to put a surface point on")
    bf = np.clip(bary[f], 0.0, 1.0)
    return f, bf / bf.sum(), float(dist[f])


def _set(obj: object, name: str, value: object) -> None:
    """Set a field of a frozen dataclass while it is being made (``__post_init__``)."""
    object.__setattr__(obj, name, value)


# ----------------------------------------------------------------------------------------
# skin validation
# ----------------------------------------------------------------------------------------
def _rows(idx: np.ndarray) -> str:
    shown = ", ".join(str(int(i)) for i in idx[:8])
    return shown + (f" … ({idx.size} in all)" if idx.size > 8 else "")


def check_skin(
    skeleton: Skeleton, n_vertices: int, joints: np.ndarray, weights: np.ndarray
) -> None:
    """Raise :class:`AssetError` naming the vertices/joints when a skin is unusable.

    joints: (V, K) int, weights: (V, K) float. Checks shape, finiteness, joint range,
    non-negative weights, rows that are all zero, rows not summing to 1
    (±:data:`WEIGHT_SUM_TOL`), and weight on artificial joints.
    """
    if joints.shape != weights.shape or joints.ndim != 2 or joints.shape[0] != n_vertices:
        raise AssetError(
            f"skin_joints {joints.shape} and skin_weights {weights.shape} must both be "
            f"(V, K) with V = {n_vertices} vertices"
        )
    if not np.all(np.isfinite(weights)):
        raise AssetError(
            f"skin weights of vertices {_rows(np.unique(np.argwhere(~np.isfinite(weights))[:, 0]))}"
            " are NaN or inf"
        )
    J = skeleton.n_joints
    out = ((joints < 0) | (joints >= J)) & (weights != 0)
    if np.any(out):
        v = np.unique(np.argwhere(out)[:, 0])
        bad = int(joints[out][0])
        raise AssetError(
            f"vertices {_rows(v)} are weighted to joint {bad}, which does not exist "
            f"(the skeleton has joints 0..{J - 1})"
        )
    if np.any(weights < 0):
        v = np.unique(np.argwhere(weights < 0)[:, 0])
        raise AssetError(f"vertices {_rows(v)} have negative skin weights")
    s = weights.sum(axis=1)
    zero = np.flatnonzero(s == 0)
    if zero.size:
        raise AssetError(
            f"vertices {_rows(zero)} have all-zero skin weights; every vertex needs a bone"
        )
    off = np.flatnonzero(np.abs(s - 1) > WEIGHT_SUM_TOL)
    if off.size:
        raise AssetError(
            f"skin weights of vertices {_rows(off)} sum to {s[off[0]]:.6g}, not 1"
        )
    art = skeleton.artificial[np.clip(joints, 0, J - 1)] & (weights > 0)
    if np.any(art):
        j = int(joints[art][0])
        raise AssetError(
            f"artificial joint {skeleton.names[j]!r} carries skin weight; artificial joints "
            "are marks on a bone and must not move vertices"
        )


# ----------------------------------------------------------------------------------------
# the character
# ----------------------------------------------------------------------------------------
#: metres: a vertex or joint farther from the origin than this is a units or data error (a
#: float32 ±3e38 would overflow every product downstream); a character is metres across
MAX_COORDINATE_M = 1e6


@dataclass(frozen=True, eq=False)
class Character:
    """vertices: (V, 3) float64 rest positions, metres, world (+Y up, facing +Z).
    faces: (F, 3) int64 triangles. skeleton: the embedded :class:`Skeleton`.
    skin_joints / skin_weights: (V, K) int64 / float64, or both ``None`` (no skin).
    surface_points: named (face, barycentric) points. name: a label; source: file it came from.
    meta: loader notes (e.g. what was converted), informational only.
    """

    vertices: np.ndarray
    faces: np.ndarray
    skeleton: Skeleton
    skin_joints: np.ndarray | None = None
    skin_weights: np.ndarray | None = field(default=None, repr=False)
    surface_points: SurfacePoints = field(default_factory=SurfacePoints)
    name: str = "character"
    source: str | None = None
    meta: dict[str, Any] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        try:
            _set(self, "vertices", as_points("vertices", self.vertices, (None, 3)).copy())
        except InputError as exc:
            raise AssetError(str(exc)) from None
        far = np.flatnonzero(np.abs(self.vertices).max(axis=1, initial=0.0) > MAX_COORDINATE_M)
        if far.size:
            raise AssetError(
                f"vertex {int(far[0])} is at {self.vertices[far[0]].tolist()} m, beyond "
                f"±{MAX_COORDINATE_M:.0e} m" + (f" (and {far.size - 1} more)" if far.size > 1
                                               else "")
                + "; a character is metres across — check the file's units or its vertex data"
            )
        joints = np.abs(self.skeleton.rest_positions).max(axis=1, initial=0.0) \
            if isinstance(self.skeleton, Skeleton) else np.zeros(0)
        if joints.size and joints.max() > MAX_COORDINATE_M:
            j = int(np.argmax(joints))
            raise AssetError(f"joint {self.skeleton.names[j]!r} is at "
                             f"{self.skeleton.rest_positions[j].tolist()} m, beyond "
                             f"±{MAX_COORDINATE_M:.0e} m; check the skeleton's units")
        faces = np.asarray(self.faces)
        if faces.ndim != 2 or faces.shape[1] != 3 or (faces.size and faces.dtype.kind not in "iu"):
            raise AssetError(f"faces must be an (F, 3) int array, got {faces.dtype} {faces.shape}")
        _set(self, "faces", faces.astype(np.int64))
        V = self.vertices.shape[0]
        if self.faces.size and (self.faces.min() < 0 or self.faces.max() >= V):
            bad = np.flatnonzero((self.faces < 0).any(1) | (self.faces >= V).any(1))
            raise AssetError(f"faces {_rows(bad)} reference vertices outside 0..{V - 1}")
        if not isinstance(self.skeleton, Skeleton):
            raise AssetError(f"skeleton must be a Skeleton, got {type(self.skeleton).__name__}")
        if (self.skin_joints is None) != (self.skin_weights is None):
            raise AssetError("give both skin_joints and skin_weights, or neither")
        if self.skin_joints is not None:
            j = np.asarray(self.skin_joints)
            if j.dtype.kind not in "iu":
                raise AssetError(f"skin_joints must be integers, got {j.dtype}")
            _set(self, "skin_joints", j.astype(np.int64))
            try:
                _set(self, "skin_weights", np.asarray(self.skin_weights, dtype=np.float64))
            except (TypeError, ValueError) as exc:
                raise AssetError(f"skin_weights must be (V, K) numbers ({exc})") from None
            check_skin(self.skeleton, V, self.skin_joints, self.skin_weights)
            # zero-weight slots may hold any index; make them valid for gathering
            _set(self, "skin_joints", np.where(self.skin_weights > 0, self.skin_joints, 0))
        if self.surface_points.faces.size and self.surface_points.faces.max() >= len(self.faces):
            raise AssetError("a surface point references a face that does not exist")
        clash = set(self.surface_points.names) & set(self.skeleton.names)
        if clash:
            raise AssetError(
                f"surface point {sorted(clash)[0]!r} has the name of a joint; names of marks "
                "must be unique across joints and surface points"
            )

    # -- basic properties --------------------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def has_skin(self) -> bool:
        return self.skin_weights is not None

    @property
    def inverse_bind_matrices(self) -> np.ndarray:
        """(J, 4, 4) ``W_b(rest)⁻¹``: glTF inverse bind matrices for ``vertices`` as bind mesh."""
        return rigid_inverse(self.skeleton.rest_world)

    def bounds(self) -> np.ndarray:
        """(2, 3) min and max corner of the rest mesh, metres."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    # -- skinning ----------------------------------------------------------------------
    def skinned_vertices(self, pose: Pose) -> np.ndarray:
        """(V, 3) vertices in ``pose`` by linear blend skinning with the asset's own weights:
        ``x′ = Σ_b w_b · W_b(pose) · W_b(rest)⁻¹ · x`` (:func:`vdanim.skinning.linear_blend`)."""
        if not self.has_skin:
            raise InputError(
                f"character {self.name!r} has no skin weights (its file had none); pose its "
                "mesh through the lattice instead, or load an asset with a skin"
            )
        return linear_blend(
            self.vertices, self.skin_joints, self.skin_weights, self.skeleton.bone_transforms(pose)
        )

    @cached_property
    def default_rig(self) -> Rig:
        """The :class:`~vdanim.rig.Rig` of this character with a lattice built with the
        defaults of :func:`vdanim.lattice.build_lattice` (once, on first use)."""
        return Rig.build(self)

    def posed_vertices(self, pose: Pose, blend: str = "linear") -> np.ndarray:
        """(V, 3) the paper's *posed mesh model*: the mesh carried by the lattice as the
        skeleton takes ``pose`` (bones blending of the lattice vertices, ``blend`` "linear" or
        "dual_quaternion", then barycentric coordinates), through :attr:`default_rig`; for
        another lattice, ``Rig.from_lattice(ch, lattice).posed_vertices(pose)``."""
        return self.default_rig.posed_vertices(pose, blend)

    # -- marks (correspondence points) ----------------------------------------------------
    def surface_point_positions(self, vertices: np.ndarray | None = None) -> np.ndarray:
        """(M, 3) positions of the surface points on ``vertices`` (default: the rest mesh),
        e.g. ``ch.surface_point_positions(ch.skinned_vertices(pose))``."""
        verts = self.vertices if vertices is None else as_points(
            "vertices", vertices, (self.n_vertices, 3)
        )
        return self.surface_points.positions(verts, self.faces)

    def marker_positions(
        self,
        names: Sequence[str],
        pose: Pose | None = None,
        vertices: np.ndarray | None = None,
    ) -> np.ndarray:
        """(N, 3) world positions of named marks — joints (incl. artificial joints) and surface
        points — in ``pose`` (default: rest). Surface points are evaluated on ``vertices`` if
        given (e.g. lattice-posed vertices), else on the skinned mesh in ``pose``."""
        pose = Pose.rest(self.skeleton) if pose is None else pose
        joints = None
        surf = None
        out = np.zeros((len(names), 3))
        for k, n in enumerate(names):
            if n in self.surface_points.names:
                if surf is None:
                    verts = vertices
                    if verts is None:
                        at_rest = np.allclose(pose.rotations, 0) and np.allclose(
                            pose.root, self.skeleton.rest_positions[0]
                        )
                        verts = self.vertices if at_rest else self.skinned_vertices(pose)
                    surf = self.surface_point_positions(verts)
                out[k] = surf[self.surface_points.index(n)]
            else:
                if joints is None:
                    joints = self.skeleton.joint_positions(pose)
                out[k] = joints[self.skeleton.index(n)]
        return out

    # -- editing (each returns a new Character) -----------------------------------------
    def _with_skeleton(self, skeleton: Skeleton, old_to_new: np.ndarray | None = None,
                       fallback: np.ndarray | None = None) -> Character:
        """A copy on ``skeleton``; skin indices mapped through ``old_to_new`` (−1 = removed,
        whose weight moves to ``fallback[old]``, the new index of an ancestor).

        Every skeleton edit goes through here: anything else indexed by joint must be remapped
        or rebuilt here too. The new character has its own default rig, built for the edited
        skeleton on first use."""
        joints = self.skin_joints
        if joints is not None and old_to_new is not None:
            mapped = old_to_new[joints]
            if fallback is not None:
                mapped = np.where(mapped < 0, fallback[joints], mapped)
            joints = mapped
        return replace(self, skeleton=skeleton, skin_joints=joints,
                       skin_weights=None if self.skin_weights is None else self.skin_weights.copy())

    def add_joint(self, name: str, parent: str | int, position: Sequence[float]) -> Character:
        """New Character with a joint ``name`` under ``parent`` at world rest ``position``
        (appended last; it carries no skin weight). See :meth:`Skeleton.add_joint`."""
        return self._with_skeleton(self.skeleton.add_joint(name, parent, position))

    def add_artificial_joint(
        self,
        name: str,
        bone: str | int,
        position: Sequence[float] | None = None,
        *,
        along: float | None = None,
        toward: str | int | None = None,
    ) -> Character:
        """New Character with an artificial joint (a mark fixed on ``bone``); see
        :meth:`Skeleton.add_artificial_joint`."""
        self._check_mark_name(name)
        return self._with_skeleton(
            self.skeleton.add_artificial_joint(name, bone, position, along=along, toward=toward)
        )

    def move_joint(
        self, joint: str | int, position: Sequence[float], *, children: str = "keep"
    ) -> Character:
        """New Character with ``joint`` moved to world rest ``position``; the mesh stays put
        and the skin weights are unchanged. See :meth:`Skeleton.move_joint`."""
        return self._with_skeleton(self.skeleton.move_joint(joint, position, children=children))

    def rename_joint(self, joint: str | int, new_name: str) -> Character:
        """New Character with ``joint`` renamed (``new_name`` must be unused by joints and
        surface points)."""
        self._check_mark_name(new_name)
        return self._with_skeleton(self.skeleton.rename_joint(joint, new_name))

    def reparent(self, joint: str | int, new_parent: str | int) -> tuple[Character, np.ndarray]:
        """``(new Character, old_to_new (J,) int)``: ``joint`` (with its subtree) moved under
        ``new_parent``, joints reordered topologically, skin indices remapped."""
        sk, old_to_new = self.skeleton.reparent(joint, new_parent)
        return self._with_skeleton(sk, old_to_new), old_to_new

    def remove_joint(self, joint: str | int) -> tuple[Character, np.ndarray]:
        """``(new Character, old_to_new (J,) int, −1 for the removed joint)``. The removed
        joint's children move to its parent; its skin weight goes to its parent (to its only
        child if it was the root)."""
        i = self.skeleton.index(joint)
        sk, old_to_new = self.skeleton.remove_joint(i)
        heir = int(self.skeleton.parents[i])
        if heir < 0:
            heir = self.skeleton.children(i)[0]
        fallback = np.full(self.skeleton.n_joints, -1, dtype=np.int64)
        fallback[i] = old_to_new[heir]
        return self._with_skeleton(sk, old_to_new, fallback), old_to_new

    def add_surface_point(
        self,
        name: str,
        face: int | None = None,
        barycentric: Sequence[float] | None = None,
        *,
        near: Sequence[float] | None = None,
    ) -> Character:
        """New Character with a named surface point, given either as ``face`` + ``barycentric``
        (3,) or as the mesh point nearest to ``near`` (3,) on the rest mesh."""
        if not isinstance(name, str) or not name.strip():
            raise InputError(f"a surface point name must be a non-empty string, got {name!r}")
        self._check_mark_name(name)
        if near is not None:
            if face is not None or barycentric is not None:
                raise InputError("give either face and barycentric, or near — not both")
            face, bary, _ = closest_surface_point(self.vertices, self.faces, np.asarray(near))
        else:
            if face is None or barycentric is None:
                raise InputError("add_surface_point needs face and barycentric, or near=")
            face = as_int("face", face)
            if not 0 <= face < len(self.faces):
                raise InputError(f"face {face} out of range 0..{len(self.faces) - 1}")
            bary = as_points("barycentric", barycentric, (3,))
        try:
            points = self.surface_points.added(name, int(face), bary)
        except AssetError as exc:
            raise InputError(str(exc)) from None
        return replace(self, surface_points=points)

    def remove_surface_point(self, name: str) -> Character:
        return replace(self, surface_points=self.surface_points.removed(name))

    def _check_mark_name(self, name: str) -> None:
        if name in self.surface_points.names or name in self.skeleton.names:
            raise InputError(f"the name {name!r} is already used by a joint or surface point")
