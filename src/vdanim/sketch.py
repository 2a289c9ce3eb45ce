"""A sketch and what was clicked on it (:class:`Sketch`), and what the VDD pipeline makes of it:
a key viewpoint with its key deformation (:class:`ViewDependentModel`, paper §2).

Model layer: plain, validated, frozen data; the stages that turn one into the other are
:mod:`vdanim.stages`.

Marks are pixels of the sketch image: x right, y down, origin at the top-left corner.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from vdanim.camera import MODELS, Camera, view_direction
from vdanim.camera.views import check_view_tolerance
from vdanim.errors import InputError, as_flag, as_number, as_points
from vdanim.pose import Pose
from vdanim.rig import Rig

if TYPE_CHECKING:
    from vdanim.character import Character

__all__ = ["Sketch", "ViewDependentModel", "model_from_pose", "check_chains", "check_decay"]


def _marks(name: str, marks: Any) -> dict[str, tuple[float, float]]:
    if marks is None:
        return {}
    if not isinstance(marks, Mapping):
        raise InputError(f"{name} must map mark names to (x, y) pixels, got "
                         f"{type(marks).__name__}")
    out = {}
    for k, v in marks.items():
        xy = as_points(f"{name}[{k!r}]", v, (2,))
        out[str(k)] = (float(xy[0]), float(xy[1]))
    return out


def check_chains(name: str, chains: Any) -> tuple[tuple[str, ...], ...] | None:
    """``chains`` as a tuple of chains of joint names (each ≥ 2, root first, marked end
    effector last), or None; else :class:`InputError` naming ``name``."""
    if chains is None:
        return None
    ok = isinstance(chains, Sequence) and not isinstance(chains, str)
    out = []
    for c in chains if ok else ():
        if (isinstance(c, str) or not isinstance(c, Sequence) or len(c) < 2
                or not all(isinstance(j, str) for j in c)):
            ok = False
            break
        out.append(tuple(c))
    if not ok:
        raise InputError(f"{name} must be a list of chains, each a list of ≥ 2 joint names "
                         "(chain root first, marked end effector last)")
    return tuple(out)


def check_decay(name: str, decay: Any) -> bool | float | None:
    """The radial decay option of Algorithm 2: None (off), True/False, or a radius in metres
    (> 0); else :class:`InputError`."""
    if decay is None or isinstance(decay, bool | np.bool_):
        return None if decay is None else bool(decay)
    return as_number(f"{name} (a radius in metres)", decay, positive=True)


@dataclass(frozen=True)
class Sketch:
    """A sketch and what the user clicked on it, with the options its stages run with.

    size: (width, height) pixels. rigid_marks: {joint or surface point name: (x, y)} for the
    camera (points that did not move from the base model; the paper clicks the root first).
    joint_marks: {joint name: (x, y)} for posing. point_marks: [(mesh point, (x, y)), …] for
    the mesh deformation, the point as :func:`vdanim.deform.deform_to_sketch` takes it
    (vertex index, surface point name, ``(face, (b0, b1, b2))``).
    camera_model: one of :data:`vdanim.camera.MODELS` ("auto" chooses among them by GRIC).
    image: path of the image file (or None). scale: pixels per world unit, known in advance:
    the orthographic model needs it ("auto" makes orthographic a candidate with it) and the
    others estimate their own, so giving it with another model is an error.
    view: the view the animator knows the sketch was drawn from — "front", "back", "left",
    "right", "top", "bottom" or a viewpoint (x, y, z) — kept within ``view_tolerance_deg``
    by the camera fit (:func:`vdanim.camera.recover`'s ``view=``), or None.
    stretch: fit the bones' lengths to the drawing with the pose (squash and stretch,
    :func:`vdanim.posing.fit_camera_and_pose` ``stretch=True``); None: on for an "auto"
    sketch with joint marks to pose. noise_px: the marks' noise (pixels), or None to estimate
    it (the model selection's σ).
    silhouette: fit the key deformation to the drawn figure's outline too
    (:func:`vdanim.silhouette.fit_silhouette`: the model's contour moved onto the figure's
    edge, point and joint marks held), from ``outline`` — the figure as a boolean mask
    (H, W), the sketch image (uint8, segmented) or a closed polyline (N, 2) in pixels.
    robust: fit the camera robustly (RANSAC; mis-clicked rigid marks are rejected), with
    ``threshold`` pixels as the inlier threshold (None: the fit's default).
    refine_camera: when the camera and the pose are both recovered, refine them together on
    every mark (:func:`vdanim.posing.fit_camera_and_pose`).
    chains: the kinematic chains for posing (None: decomposed from the marks). decay: the
    radial decay of Algorithm 2 (None, True/False, or a radius in metres).
    """

    size: tuple[int, int]
    rigid_marks: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    joint_marks: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    point_marks: Sequence[tuple[Any, tuple[float, float]]] = ()
    camera_model: str = "projective"
    image: str | None = None
    scale: float | None = None
    robust: bool = False
    threshold: float | None = None
    refine_camera: bool = False
    chains: tuple[tuple[str, ...], ...] | None = None
    decay: bool | float | None = None
    view: str | tuple[float, float, float] | None = None
    view_tolerance_deg: float = 30.0
    stretch: bool | None = None
    noise_px: float | None = None
    silhouette: bool = False
    outline: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            w, h = (float(v) for v in self.size)
        except (TypeError, ValueError):
            raise InputError(f"Sketch.size must be (width, height), got {self.size!r}") from None
        if not (np.isfinite(w) and np.isfinite(h) and w == int(w) and h == int(h)):
            raise InputError(f"Sketch.size must be whole pixels, got {self.size!r}")
        if w <= 0 or h <= 0:
            raise InputError(f"Sketch.size must be positive, got {(w, h)}")
        object.__setattr__(self, "size", (int(w), int(h)))
        if self.image is not None and not isinstance(self.image, str | os.PathLike):
            raise InputError(f"Sketch.image must be a path (or None), got "
                             f"{type(self.image).__name__}")
        object.__setattr__(self, "rigid_marks", _marks("rigid_marks", self.rigid_marks))
        object.__setattr__(self, "joint_marks", _marks("joint_marks", self.joint_marks))
        if not isinstance(self.camera_model, str) or self.camera_model not in MODELS:
            raise InputError(f"unknown camera model {self.camera_model!r}; choose one of "
                             + ", ".join(MODELS))
        if self.scale is not None:
            if self.camera_model not in ("orthographic", "auto"):
                raise InputError(
                    f"Sketch.scale is only for camera_model='orthographic' (a known "
                    f"pixels-per-unit scale); {self.camera_model!r} estimates its own scale: "
                    "drop the scale or use the orthographic model")
            object.__setattr__(self, "scale", as_number(
                "Sketch.scale (pixels per world unit)", self.scale, positive=True))
        object.__setattr__(self, "robust", as_flag("Sketch.robust", self.robust))
        if self.threshold is not None:
            object.__setattr__(self, "threshold", as_number(
                "Sketch.threshold (pixels)", self.threshold, positive=True))
        object.__setattr__(self, "refine_camera",
                           as_flag("Sketch.refine_camera", self.refine_camera))
        object.__setattr__(self, "chains", check_chains("Sketch.chains", self.chains))
        object.__setattr__(self, "decay", check_decay("Sketch.decay", self.decay))
        if self.view is not None:
            label, d = view_direction(self.view)
            object.__setattr__(self, "view", label if isinstance(self.view, str)
                               else tuple(float(c) for c in d))
        object.__setattr__(self, "view_tolerance_deg",
                           check_view_tolerance(self.view_tolerance_deg))
        if self.stretch is not None:
            object.__setattr__(self, "stretch", as_flag("Sketch.stretch", self.stretch))
        if self.noise_px is not None:
            object.__setattr__(self, "noise_px", as_number("Sketch.noise_px (pixels)",
                                                           self.noise_px, positive=True))
        object.__setattr__(self, "silhouette", as_flag("Sketch.silhouette", self.silhouette))
        pm = []
        for k, item in enumerate(self.point_marks or ()):
            try:
                point, xy = item
            except (TypeError, ValueError):
                raise InputError(f"point_marks[{k}] must be (point, (x, y)), got {item!r}"
                                 ) from None
            xy = as_points(f"point_marks[{k}] pixel", xy, (2,))
            pm.append((point, (float(xy[0]), float(xy[1]))))
        object.__setattr__(self, "point_marks", tuple(pm))

    @property
    def fits_stretch(self) -> bool:
        """Whether the pose stage fits the bones' lengths: ``stretch``, or when it is None, an
        "auto" sketch with joint marks to pose."""
        if self.stretch is not None:
            return self.stretch
        return self.camera_model == "auto" and bool(self.joint_marks)

    def with_options(self, **changes: Any) -> Sketch:
        """A copy with some fields changed (checked again)."""
        known = {f.name for f in fields(self)}
        for k in changes:
            if k not in known:
                raise InputError(f"Sketch has no field {k!r}; it has {', '.join(sorted(known))}")
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict (point marks must be JSON-safe themselves: indices or names)."""
        return {
            "image": None if self.image is None else os.fspath(self.image),
            "size": list(self.size), "camera_model": self.camera_model, "scale": self.scale,
            "robust": self.robust, "threshold": self.threshold,
            "refine_camera": self.refine_camera,
            "chains": None if self.chains is None else [list(c) for c in self.chains],
            "decay": self.decay,
            "view": list(self.view) if isinstance(self.view, tuple) else self.view,
            "view_tolerance_deg": self.view_tolerance_deg, "stretch": self.stretch,
            "noise_px": self.noise_px, "silhouette": self.silhouette,
            "rigid_marks": {k: list(v) for k, v in self.rigid_marks.items()},
            "joint_marks": {k: list(v) for k, v in self.joint_marks.items()},
            "point_marks": [[p, list(xy)] for p, xy in self.point_marks],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Sketch:
        if not isinstance(data, Mapping):
            raise InputError(f"a sketch must be a mapping of its fields, got "
                             f"{type(data).__name__}")
        if "size" not in data:
            raise InputError("sketch.size is missing")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InputError(f"sketch: unknown field(s) {', '.join(unknown)}")
        kw = {k: v for k, v in data.items() if v is not None or k in ("scale", "image")}
        if isinstance(kw.get("view"), list):
            kw["view"] = tuple(kw["view"])
        kw["size"] = tuple(data["size"])
        if "point_marks" in kw:
            kw["point_marks"] = [tuple(pm) for pm in kw["point_marks"]]
        return cls(**kw)


@dataclass(frozen=True, eq=False)
class ViewDependentModel:
    """A key viewpoint and its key deformation (paper §2).

    viewpoint: (3,) unit vector from the key pose's root toward the camera. pose: the key pose.
    deformation: the key deformation relative to the skeleton
    (:class:`~vdanim.deform.KeyDeformation`), or None (the posed mesh is the key deformation).
    camera: the recovered camera (None when the viewpoint was given directly). sketch: the
    sketch it came from (or None). stages: the :class:`vdanim.stages.StageResult` of each
    stage by name (``camera``, ``pose``, ``deformation``): value, residuals, details and
    warnings. results: the solvers' own results, for the stages that ran one (``camera``: the
    :class:`~vdanim.camera.CameraFit`, ``pose``: the
    :class:`~vdanim.posing.PoseResult` or :class:`~vdanim.posing.CameraPoseResult`,
    ``deformation``: the :class:`~vdanim.deform.SketchDeformation`).
    """

    viewpoint: np.ndarray
    pose: Pose
    deformation: Any = None
    camera: Camera | None = None
    sketch: Sketch | None = None
    results: Mapping[str, Any] = field(default_factory=dict, repr=False)
    stages: Mapping[str, Any] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        v = as_points("viewpoint", self.viewpoint, (3,))
        n = np.linalg.norm(v)
        if not n > 1e-12:
            raise InputError("a key viewpoint must be a non-zero vector")
        object.__setattr__(self, "viewpoint", v / n)
        if not isinstance(self.pose, Pose):
            raise InputError(f"a ViewDependentModel needs a Pose, got {type(self.pose).__name__}")

    def mesh(self, rig: Rig | Character) -> np.ndarray:
        """(V, 3) the key deformed mesh (at the key pose), carried by ``rig`` (or a
        character's default rig)."""
        return Rig.of(rig).deformed_vertices(self.pose, self.deformation)

    @property
    def warnings(self) -> tuple[str, ...]:
        """Every warning of the stages that made this model, in stage order."""
        return tuple(w for r in self.stages.values() for w in r.warnings)


def model_from_pose(pose: Pose, viewpoint: np.ndarray | None = None, *,
                    camera: Camera | None = None, deformation: Any = None) -> ViewDependentModel:
    """A view-dependent model from a pose (e.g. the last IK pose, paper §5): the viewpoint
    given, or that of ``camera`` seen from the pose's root."""
    if viewpoint is None:
        if camera is None:
            raise InputError("model_from_pose needs a viewpoint or a camera")
        viewpoint = camera.viewpoint(pose.root)
    return ViewDependentModel(np.asarray(viewpoint, float), pose, deformation, camera)
