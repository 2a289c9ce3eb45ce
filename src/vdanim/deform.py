"""The view-dependent mesh deformation (paper §4.3.2, Algorithm 2) and key deformations stored
relative to the skeleton.

Array forms: lattice offsets ``(L, 3)`` metres; mesh ``(V, 3)``; marks ``(N, 2)`` pixels.

The key deformation itself (:class:`~vdanim.rig.KeyDeformation`) and the mesh it gives
(:meth:`vdanim.rig.Rig.deformed_vertices`) are the rig's; this module finds one for a sketch.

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
from typing import TYPE_CHECKING, Any

import numpy as np

from vdanim.camera import Camera
from vdanim.dffd import (
    DffdSolver,
    SurfacePoint,
    check_in_front,
    decay_weights,
    parse_points,
    point_positions,
    point_rows,
    resolve_decay,
)
from vdanim.errors import InputError, as_int, as_number, as_points
from vdanim.lattice import BLENDS, COPIES
from vdanim.pose import Pose
from vdanim.rig import KeyDeformation, Rig

if TYPE_CHECKING:
    from vdanim.character import Character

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


def deformed_vertices(character: Character | Rig, pose: Pose,
                      key: KeyDeformation | None = None) -> np.ndarray:
    """(V, 3) the deformed mesh at ``pose``: ``B · skin(L, pose) + w ∘ (B · R(pose) o)``,
    through the rig (or the character's default rig); with ``key`` None the posed mesh
    model. See :meth:`vdanim.rig.Rig.deformed_vertices`."""
    return Rig.of(character).deformed_vertices(pose, key)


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
    character: Character | Rig,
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

    character: the :class:`~vdanim.rig.Rig` (or a Character: its default rig). pose: the pose
    found by Algorithm 1. camera: the recovered camera (``closest_on_ray`` — paper Eq. 4 — and
    ``project``). point_marks: ``[(point, (x, y)), …]`` with point a mesh vertex index, a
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
    rig = Rig.of(character)
    lat, sk, binding = rig.lattice, rig.skeleton, rig.binding
    faces = rig.character.faces
    specs, pixels = _parse_marks(rig.character, point_marks)
    pts = parse_points(specs, binding.n_points, len(faces))

    posed = rig.posed_vertices(pose, blend)
    E0 = point_positions(pts, posed, faces)
    dec = resolve_decay(decay, lat.cell_size)
    w = None
    if dec is not None:
        pinned = np.asarray([p for p in pts if not isinstance(p, SurfacePoint)], dtype=np.int64)
        w = decay_weights(posed, E0, dec, pinned)
    solver = DffdSolver(point_rows(binding, pts, faces, w), damping,
                        lat.unknowns(copies, sk))

    check_in_front(camera, E0, "input point")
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
        check_in_front(camera, X_new, "target")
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


def __getattr__(name: str) -> Any:
    """``fit_silhouette`` and ``SilhouetteFit`` (issue 14's contract names them here), loaded
    on first use."""
    if name in ("fit_silhouette", "SilhouetteFit"):
        # scikit-image and the contour code load ~0.5 s: only a silhouette fit pays for them
        from vdanim import silhouette

        return getattr(silhouette, name)
    raise AttributeError(f"module 'vdanim.deform' has no attribute {name!r}")
