"""The camera of a sketch from its *rigid* marks (paper §4.2): the marks that have not moved
from the rest pose, the skeleton root among them, matched to their rest positions
(:func:`rest_points`) and resected by :func:`vdanim.camera.recover`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from vdanim.camera import MIN_POINTS, Camera, recover
from vdanim.errors import DegenerateInputError, InputError, as_points
from vdanim.ik import skeleton_of
from vdanim.posing._inputs import check_points
from vdanim.posing.chains import decompose_chains
from vdanim.skeleton import Skeleton

__all__ = [
    "RigidCameraResult",
    "recover_camera_from_rigid_marks",
    "rest_points",
    "rigid_mark_names",
    "RECOVER_OPTIONS",
]

#: the options of :func:`vdanim.camera.recover` that may be passed through
RECOVER_OPTIONS = frozenset({"refine", "robust", "scale", "threshold", "seed", "max_trials",
                             "max_iterations", "image_size", "focal_px", "principal_point",
                             "upright", "noise_px", "view", "view_tolerance_deg",
                             "view_origin"})


@dataclass(frozen=True, eq=False)
class RigidCameraResult:
    """camera: the recovered :class:`vdanim.camera.Camera`. used: the names of the marks it was
    fitted to (the root first); residuals: {name: pixels} reprojection distance of each used
    mark; rejected: used marks that a robust fit rejected as mis-clicks."""

    camera: Camera
    used: tuple[str, ...]
    residuals: dict[str, float]
    rejected: tuple[str, ...] = ()

    @property
    def rms(self) -> float:
        """RMS of the residuals of the used marks a robust fit kept, pixels."""
        r = np.array([v for k, v in self.residuals.items() if k not in self.rejected])
        return float(np.sqrt(np.mean(r * r))) if r.size else 0.0


def rest_points(character: Any, names: Sequence[str],
                points: Mapping[str, Any] | None = None) -> np.ndarray:
    """(N, 3) float64 rest-pose world positions, metres, of the marks ``names``: a key of
    ``points`` ({name: (3,)} metres; these win), a joint (artificial joints included) or a
    named surface point of the character, on its rest mesh.

    character: a :class:`~vdanim.character.Character` (joints and surface points are looked
    up by :meth:`Character.marker_positions` at the rest pose) or a bare Skeleton (joints
    only). A name that is none of these is an :class:`InputError`.
    """
    skel = skeleton_of(character)
    if isinstance(names, str | bytes):
        raise InputError(f"names must be a list of mark names, got the string {names!r}")
    pts = check_points(points)
    names = list(names)
    joint_names = set(skel.names)
    surface = set(getattr(getattr(character, "surface_points", None), "names", ()))
    for name in names:
        if name not in pts and name not in joint_names and name not in surface:
            raise InputError(
                f"mark {name!r} is neither a joint, a key of points=, nor a surface point of "
                "the character; give its rest position in points={name: (x, y, z)}"
            )
    out = np.zeros((len(names), 3))
    looked_up = [k for k, n in enumerate(names) if n not in pts]
    for k, name in enumerate(names):
        if name in pts:
            out[k] = pts[name]
    if looked_up:
        wanted = [names[k] for k in looked_up]
        if callable(getattr(character, "marker_positions", None)):
            out[looked_up] = character.marker_positions(wanted)
        else:  # a bare Skeleton: every name left is a joint
            out[looked_up] = skel.rest_positions[skel.indices(wanted)]
    return out


def recover_camera_from_rigid_marks(
    character: Any,
    marks: Mapping[str, Any],
    model: str = "projective",
    rigid: Sequence[str] | str | None = None,
    *,
    points: Mapping[str, Any] | None = None,
    **kw: Any,
) -> RigidCameraResult:
    """Recover the camera of a sketch from its *rigid* marks (paper §4.2): joints, artificial
    joints or mesh points that have not moved from the rest pose, the root among them.

    marks: {name: (x, y)} pixels; a name is a joint, a key of ``points``, or a named surface
        point of the character (``character.surface_points``).
    model: "projective", "affine", "weak_perspective" or "orthographic".
    rigid: the names of the marks to use; None — the root, the marked joints that no chain
        could move (:func:`~vdanim.posing.chains.decompose_chains`'s fixed joints, rigid with
        the root by construction) and every mesh/3D point mark; "all" — every mark.
    points: {name: (3,)} rest-pose world positions of extra marked points, metres.
    kw: passed to :func:`vdanim.camera.recover` (refine, robust, scale, threshold, …).

    The skeleton's root must be marked and used: it anchors the sketch to the skeleton
    (the paper requires it to be the first mark). Raises :class:`DegenerateInputError` when
    the rigid marks are too few for the model, naming them.
    """
    skel = skeleton_of(character)
    if not isinstance(marks, Mapping):
        raise InputError(f"marks must be a dict {{name: (x, y)}}, got {type(marks).__name__}")
    root = skel.names[0]
    if root not in marks:
        raise InputError(
            f"the root joint {root!r} is not marked; mark it first — it anchors the sketch to "
            "the skeleton (paper §4.2)"
        )
    unknown = sorted(set(kw) - RECOVER_OPTIONS)
    if unknown:
        raise InputError(f"unknown camera option(s) {unknown} for vdanim.camera.recover; the "
                         "options are " + ", ".join(sorted(RECOVER_OPTIONS)))
    pts = check_points(points)
    used = rigid_mark_names(skel, marks, rigid)
    need = MIN_POINTS.get(model)
    if need is not None and len(used) < need:
        raise DegenerateInputError(
            f"only {len(used)} rigid mark(s) ({', '.join(used)}) but a {model} camera needs at "
            f"least {need}; pass rigid=[…] naming the marks that have not moved from the rest "
            "pose (artificial joints or mesh points count too)"
        )
    x = np.array([as_points(f"marks[{n!r}]", marks[n], (2,)) for n in used])
    X = rest_points(character, used, pts)
    cam = recover(x, X, model=model, **kw)
    res = np.linalg.norm(np.asarray(cam.project(X)) - x, axis=1)
    rejected: tuple[str, ...] = ()
    fit = getattr(cam, "fit", None)
    if fit is not None and getattr(fit, "inliers", None) is not None:
        rejected = tuple(n for n, ok in zip(used, fit.inliers, strict=True) if not ok)
    return RigidCameraResult(cam, tuple(used), {n: float(r) for n, r in zip(used, res,
                                                                           strict=True)},
                             rejected)


def rigid_mark_names(skeleton: Skeleton | Any, marks: Mapping[str, Any],
                     rigid: Sequence[str] | str | None, *, require_root: bool = True
                     ) -> list[str]:
    """The names of the rigid marks, the root first, as
    :func:`recover_camera_from_rigid_marks` chooses them from ``rigid`` (None, "all" or a
    list of names of ``marks``). ``require_root=False`` lets a list leave the root out (it
    is then returned as given)."""
    skel = skeleton_of(skeleton)
    joint_names = set(skel.names)
    root = skel.names[0]
    if rigid is None:
        joint_marks = [n for n in marks if n in joint_names]
        plan = decompose_chains(skel, joint_marks)
        used = [root] + [n for n in plan.fixed if n != root]
        return used + [n for n in marks if n not in joint_names and n not in used]
    if isinstance(rigid, str):
        if rigid != "all":
            raise InputError(f"rigid must be a list of mark names, 'all' or None, got {rigid!r}")
        return [root] + [n for n in marks if n != root]
    if not isinstance(rigid, Sequence):
        raise InputError(f"rigid must be a list of mark names, 'all' or None, got {rigid!r}")
    dup = sorted({n for n in rigid if list(rigid).count(n) > 1})
    if dup:
        raise InputError(f"rigid names {dup} more than once; name each mark once")
    missing = [n for n in rigid if n not in marks]
    if missing:
        raise InputError(f"rigid names marks that are not given: {missing}")
    if root not in rigid:
        if not require_root:
            return [str(n) for n in rigid]
        raise InputError(
            f"the rigid marks must include the root {root!r} (paper §4.2: the first mark "
            "is the root)"
        )
    return [root] + [str(n) for n in rigid if n != root]
