"""The view-dependent mesh deformation (paper §4.3.2, Algorithm 2) and key deformations stored
relative to the skeleton.

Array forms: lattice offsets ``(L, 3)`` metres; mesh ``(V, 3)``; marks ``(N, 2)`` pixels.

**Relative to the skeleton.** A key deformation keeps its lattice offsets in the frames of
their bones: the world offset ``d_l`` of lattice vertex l made at pose p is stored as
``o_l = R_l(p)ᵀ d_l``, where ``R_l(p)`` is the blended rotation of l's bones' rest → posed
motions (:func:`vdanim.lattice.lattice_rotations`). At any pose q it becomes ``R_l(q) o_l``,
so a bump made on the forearm rides along when the elbow bends, and at p itself the round
trip is exact (R is orthonormal). The deformed mesh at pose q is

    mesh(q) = B · skin(L, q) + w ∘ (B · R(q) o)

with B the binding, skin the bones blending of the lattice and w the radial-decay weights
(all 1 without decay) — the paper's layering of skeletal and elastic deformation, which lets
view-dependent and ordinary animation mix (§1, §5).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from vdanim.camera import Camera
from vdanim.dffd import (
    DffdSolver,
    SurfacePoint,
    decay_weights,
    parse_points,
    point_positions,
    point_rows,
    resolve_decay,
)
from vdanim.errors import DegenerateInputError, InputError, as_int, as_number, as_points
from vdanim.lattice import (
    BLENDS,
    COPIES,
    Lattice,
    character_lattice,
    lattice_rotations,
    skin_lattice,
)
from vdanim.pose import Pose
from vdanim.skeleton import Skeleton

__all__ = [
    "KeyDeformation",
    "SketchDeformation",
    "deform_to_sketch",
    "deformed_vertices",
    "DEFAULT_MAX_ITERATIONS",
    "DEFAULT_TOLERANCE_PX",
]

DEFAULT_MAX_ITERATIONS = 20
#: Algorithm 2 stops when every projected input point is this close to its mark (pixels)
DEFAULT_TOLERANCE_PX = 1e-3


@dataclass(frozen=True, eq=False)
class KeyDeformation:
    """A key deformation: lattice offsets in the frames of their bones.

    offsets: (L, 3) metres, each lattice vertex's offset rotated back by the blended rotation
    of its bones (so at the rest pose they are world offsets). vertex_weights: (V,) radial
    decay weights of the mesh vertices, or None (every vertex follows the lattice fully).
    blend: the lattice blend the offsets were made with (their rotations are the same for
    both blends; kept so the mesh is evaluated the way it was made).
    """

    offsets: np.ndarray
    vertex_weights: np.ndarray | None = None
    blend: str = "linear"

    def __post_init__(self) -> None:
        o = np.array(as_points("offsets", self.offsets, (None, 3)))
        o.setflags(write=False)
        object.__setattr__(self, "offsets", o)
        if self.vertex_weights is not None:
            w = np.array(as_points("vertex_weights", self.vertex_weights, (None,)))
            if np.any(w < 0) or np.any(w > 1):
                raise InputError("vertex_weights must lie in [0, 1]")
            w.setflags(write=False)
            object.__setattr__(self, "vertex_weights", w)
        if self.blend not in BLENDS:
            raise InputError(f"unknown blend {self.blend!r}; choose one of {', '.join(BLENDS)}")

    @classmethod
    def zero(cls, lattice: Lattice, blend: str = "linear") -> KeyDeformation:
        """No deformation: the posed mesh model itself."""
        return cls(np.zeros((lattice.n_vertices, 3)), None, blend)

    @classmethod
    def from_world(cls, lattice: Lattice, skeleton: Skeleton, pose: Pose,
                   world_offsets: np.ndarray, vertex_weights: np.ndarray | None = None,
                   blend: str = "linear") -> KeyDeformation:
        """The key deformation of world lattice offsets (L, 3) made at ``pose``."""
        d = as_points("world_offsets", world_offsets, (lattice.n_vertices, 3))
        R = lattice_rotations(lattice, _bone_transforms(lattice, skeleton, pose))
        return cls(np.einsum("lji,lj->li", R, d), vertex_weights, blend)

    def to_world(self, lattice: Lattice, skeleton: Skeleton, pose: Pose) -> np.ndarray:
        """(L, 3) world lattice offsets at ``pose``: ``R_l(pose) · offsets_l``."""
        self._check(lattice)
        R = lattice_rotations(lattice, _bone_transforms(lattice, skeleton, pose))
        return np.einsum("lij,lj->li", R, self.offsets)

    def lattice_positions(self, lattice: Lattice, skeleton: Skeleton, pose: Pose) -> np.ndarray:
        """(L, 3) the deformed lattice at ``pose``: skin(lattice, pose) + world offsets."""
        M = _bone_transforms(lattice, skeleton, pose)
        return skin_lattice(lattice, M, self.blend) + self.to_world(lattice, skeleton, pose)

    def _check(self, lattice: Lattice) -> None:
        if self.offsets.shape[0] != lattice.n_vertices:
            raise InputError(f"the key deformation has offsets for {self.offsets.shape[0]} "
                             f"lattice vertices but the lattice has {lattice.n_vertices}; "
                             "it was made on another lattice")

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Arrays to save (``offsets``, and ``vertex_weights`` when there are any)."""
        out = {"offsets": np.asarray(self.offsets)}
        if self.vertex_weights is not None:
            out["vertex_weights"] = np.asarray(self.vertex_weights)
        return out


def deformed_vertices(character: Any, pose: Pose, key: KeyDeformation | None = None,
                      ) -> np.ndarray:
    """(V, 3) the deformed mesh at ``pose``: ``B · skin(L, pose) + w ∘ (B · R(pose) o)``.

    With ``key`` None it is the posed mesh model (:func:`vdanim.lattice.posed_vertices`).
    """
    if key is not None and not isinstance(key, KeyDeformation):
        raise InputError(f"key must be a KeyDeformation or None, got {type(key).__name__}")
    lat = character_lattice(character)
    binding = lat.bind(character.vertices)
    blend = "linear" if key is None else key.blend
    M = _bone_transforms(lat, character.skeleton, pose)
    mesh = binding.apply(skin_lattice(lat, M, blend))
    if key is None:
        return mesh
    key._check(lat)
    if key.vertex_weights is not None and key.vertex_weights.shape[0] != binding.n_points:
        raise InputError(f"the key deformation has weights for {key.vertex_weights.shape[0]} "
                         f"mesh vertices but the mesh has {binding.n_points}")
    d = binding.apply(key.to_world(lat, character.skeleton, pose))
    if key.vertex_weights is not None:
        d = d * key.vertex_weights[:, None]
    return mesh + d


@dataclass(frozen=True, eq=False)
class SketchDeformation:
    """The result of :func:`deform_to_sketch`.

    vertices: (V, 3) the deformed mesh model at the pose. residuals: (N,) pixels, distance
    between each mark and the projection of its input point. offsets: (L, 3) world lattice
    offsets at the pose. key: the same deformation relative to the skeleton (store this).
    targets: (N, 3) the last target points (on the marks' rays). input_points: (N, 3) where
    the input points were on the posed mesh. iterations, converged: of the Algorithm 2 loop.
    rank: rank of the input points' lattice rows (< N: some could not all be met exactly).
    """

    vertices: np.ndarray
    residuals: np.ndarray
    offsets: np.ndarray
    key: KeyDeformation
    targets: np.ndarray
    input_points: np.ndarray
    iterations: int
    converged: bool
    rank: int

    @property
    def max_residual(self) -> float:
        return float(self.residuals.max(initial=0.0))


def deform_to_sketch(
    character: Any,
    pose: Pose,
    camera: Any,
    point_marks: Sequence[tuple[Any, Sequence[float]]],
    decay: Any = None,
    *,
    blend: str = "linear",
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    tolerance: float = DEFAULT_TOLERANCE_PX,
    damping: float = 0.0,
    copies: str = "limbs",
) -> SketchDeformation:
    """Algorithm 2: deform the posed mesh so that the input points project onto their marks.

    character: has ``vertices``, ``faces``, ``skeleton`` and a ``lattice`` (built with
    defaults on first use). pose: the pose found by Algorithm 1. camera: the recovered
    camera (``closest_on_ray`` — paper Eq. 4 — and ``project``). point_marks:
    ``[(point, (x, y)), …]`` with point a mesh vertex index, a
    :class:`~vdanim.dffd.SurfacePoint`, ``(face, (b0, b1, b2))`` or the name of one of the
    character's surface points; (x, y) in pixels of the sketch. decay: None (off), True
    (Wendland, radius one lattice cell), a radius in metres, or a
    :class:`~vdanim.dffd.RadialDecay`. copies: how the DFFD moves the copies of a lattice
    node that hold separately skinned parts (:meth:`vdanim.lattice.Lattice.unknowns`):
    ``"limbs"`` (default) moves copies of one limb together (a move of the thigh drags the
    knee ball and shin in its cells, not the other leg), ``"apart"`` moves only the copies
    of the marked part, ``"together"`` every copy (the lattice without copies). Joined
    copies always move as one, so no connected mesh piece tears. blend, max_iterations,
    tolerance (pixels, ≥ 0), damping (≥ 0, see :class:`~vdanim.dffd.DffdSolver`).

    Each iteration back-projects every mark and takes as target the point of its ray nearest
    the input point's current position (Eq. 4), then solves the DFFD for the minimum-norm
    lattice displacement that takes the input points from the posed mesh to their targets.
    It stops when every projected input point is within ``tolerance`` pixels of its mark
    (usually after one iteration: the solve is exact when the points' lattice rows are
    independent), when the residuals stop shrinking, or after ``max_iterations``.
    """
    if blend not in BLENDS:
        raise InputError(f"unknown blend {blend!r}; choose one of {', '.join(BLENDS)}")
    if copies not in COPIES:
        raise InputError(f"unknown copies {copies!r}; choose one of {', '.join(COPIES)}")
    max_iterations = as_int("max_iterations", max_iterations, minimum=1)
    tolerance = as_number("tolerance", tolerance, nonnegative=True)
    damping = as_number("damping", damping, nonnegative=True)
    if not isinstance(camera, Camera):
        raise InputError(f"camera must be a vdanim.camera.Camera (recovered, or built with "
                         f"Camera(P)), got {type(camera).__name__}")
    lat = character_lattice(character)
    sk = character.skeleton
    binding = lat.bind(character.vertices)
    faces = getattr(character, "faces", None)
    specs, pixels = _parse_marks(character, point_marks)
    pts = parse_points(specs, binding.n_points, None if faces is None else len(faces))

    M = _bone_transforms(lat, sk, pose)
    posed = binding.apply(skin_lattice(lat, M, blend))
    E0 = point_positions(pts, posed, faces)
    dec = resolve_decay(decay, lat.cell_size)
    w = None
    if dec is not None:
        pinned = np.asarray([p for p in pts if not isinstance(p, SurfacePoint)], dtype=np.int64)
        w = decay_weights(posed, E0, dec, pinned)
    solver = DffdSolver(point_rows(binding, pts, faces, w), damping,
                        lat.unknowns(copies, sk))

    _check_in_front(camera, E0, "input point")
    E = E0
    dL = np.zeros((lat.n_vertices, 3))
    X = E0
    res = np.linalg.norm(np.asarray(camera.project(E0)) - pixels, axis=1)
    best = np.inf
    converged = bool(res.max() <= tolerance)
    it = 0
    while not converged and it < max_iterations:
        it += 1
        X_new = np.asarray(camera.closest_on_ray(pixels, E), dtype=np.float64)  # Eq. 4
        _check_in_front(camera, X_new, "target")
        dL_new = solver.solve(X_new - E0)
        E_new = E0 + solver.apply(dL_new)
        res_new = np.linalg.norm(np.asarray(camera.project(E_new)) - pixels, axis=1)
        if res_new.max() >= best * (1 - 1e-9):                     # no longer improving
            break
        X, dL, E, res = X_new, dL_new, E_new, res_new
        best = float(res.max())
        converged = bool(best <= tolerance)

    d = binding.apply(dL)
    if w is not None:
        d = d * w[:, None]
    key = KeyDeformation.from_world(lat, sk, pose, dL, w, blend)
    return SketchDeformation(posed + d, res, dL, key, X, E0, it, converged, solver.rank)


# --- helpers --------------------------------------------------------------------------------
def _parse_marks(character: Any, point_marks: Sequence[tuple[Any, Sequence[float]]]
                 ) -> tuple[list[Any], np.ndarray]:
    if point_marks is None or len(point_marks) == 0:
        raise InputError("deform_to_sketch needs at least one (point, (x, y)) mark")
    specs: list[Any] = []
    pix = []
    names = getattr(character, "surface_points", None)
    for k, item in enumerate(point_marks):
        try:
            point, xy = item
        except (TypeError, ValueError):
            raise InputError(f"mark {k} must be (point, (x, y)), got {item!r}") from None
        if isinstance(point, str):
            if names is None or point not in names.names:
                raise InputError(f"mark {k}: no surface point named {point!r} on the character")
            i = names.index(point)
            point = SurfacePoint(int(names.faces[i]), tuple(names.barycentric[i]))
        specs.append(point)
        pix.append(xy)
    pixels = as_points("mark pixels", pix, (len(specs), 2))
    return specs, pixels


def _check_in_front(camera: Any, points: np.ndarray, what: str) -> None:
    """Raise :class:`DegenerateInputError` for points (N, 3) behind a projective camera: they
    project onto their marks only through the sign ambiguity of homogeneous coordinates."""
    if camera.is_affine:
        return
    C = camera.center()
    depth = (points - C[:3] / C[3]) @ camera.forward()
    behind = np.flatnonzero(depth <= 0)
    if behind.size:
        raise DegenerateInputError(
            f"mark {', '.join(str(int(k)) for k in behind[:6])}: the {what} lies behind the "
            "camera (depth ≤ 0); check the camera and the marks")


def _bone_transforms(lattice: Lattice, skeleton: Skeleton, pose: Pose) -> np.ndarray:
    lattice.check_skeleton(skeleton)
    return skeleton.bone_transforms(pose)
