"""The view-dependent deformation (VDD) pipeline (paper §3–4): one sketch → one
:class:`ViewDependentModel`.

Stages, each replaceable by a hand-corrected result (pass it in and the stage is skipped):

1. **camera** (§4.2) — recovered from the sketch's *rigid marks* (joints, artificial joints or
   surface points that did not move from the base model) with :func:`vdanim.camera.recover`,
   the points taken at the rest pose;
2. **pose** (§4.3.1, Algorithm 1) — the skeleton posed to the sketch's *joint marks* by
   :func:`vdanim.posing.pose_to_sketch` through the recovered camera (rest pose without marks);
3. **deformation** (§4.3.2, Algorithm 2) — the lattice deformed so the sketch's *point marks*
   are met, :func:`vdanim.deform.deform_to_sketch`, kept relative to the skeleton
   (:class:`~vdanim.deform.KeyDeformation`); none without point marks (a mannequin sketch:
   the posed mesh is the key deformation, §4.3.1).

The key viewpoint is the camera's :meth:`~vdanim.camera.Camera.viewpoint` seen from the key
pose's root joint: the unit vector from the root toward the camera.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vdanim.camera import MODELS, Camera, recover
from vdanim.errors import InputError, as_points
from vdanim.pose import Pose

__all__ = ["Sketch", "ViewDependentModel", "build_model", "model_from_pose"]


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


@dataclass(frozen=True)
class Sketch:
    """A sketch and what the user clicked on it.

    image: path of the image file (or None). size: (width, height) pixels. joint_marks:
    {joint name: (x, y)} for posing. rigid_marks: {joint or surface point name: (x, y)} for
    the camera (points that did not move from the base model; the paper clicks the root
    first). point_marks: [(mesh point, (x, y)), …] for the mesh deformation, the point as
    :func:`vdanim.deform.deform_to_sketch` takes it (vertex index, surface point name …).
    camera_model: one of :data:`vdanim.camera.MODELS`. scale: pixels per world unit, known in
    advance: the orthographic model needs it (to recover the camera from rigid marks) and the
    others estimate their own, so giving it with another model is an error. Pixels: x right,
    y down, origin top-left.
    """

    size: tuple[int, int]
    rigid_marks: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    joint_marks: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    point_marks: Sequence[tuple[Any, tuple[float, float]]] = ()
    camera_model: str = "projective"
    image: str | None = None
    scale: float | None = None

    def __post_init__(self) -> None:
        try:
            w, h = (float(v) for v in self.size)
        except (TypeError, ValueError):
            raise InputError(f"Sketch.size must be (width, height), got {self.size!r}") from None
        if not (w == int(w) and h == int(h)):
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
            if self.camera_model != "orthographic":
                raise InputError(
                    f"Sketch.scale is only for camera_model='orthographic' (a known "
                    f"pixels-per-unit scale); {self.camera_model!r} estimates its own scale: "
                    "drop the scale or use the orthographic model")
            try:
                sc = float(self.scale)
            except (TypeError, ValueError):
                raise InputError(f"Sketch.scale must be a number (pixels per world unit), got "
                                 f"{self.scale!r}") from None
            if not (np.isfinite(sc) and sc > 0):
                raise InputError(f"Sketch.scale must be positive (pixels per world unit), got "
                                 f"{self.scale!r}")
            object.__setattr__(self, "scale", sc)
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

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict (point marks must be JSON-safe themselves: indices or names)."""
        return {
            "image": self.image, "size": list(self.size), "camera_model": self.camera_model,
            "scale": self.scale,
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
        return cls(tuple(data["size"]), data.get("rigid_marks") or {},
                   data.get("joint_marks") or {},
                   [tuple(pm) for pm in data.get("point_marks") or []],
                   data.get("camera_model", "projective"), data.get("image"), data.get("scale"))


@dataclass(frozen=True, eq=False)
class ViewDependentModel:
    """A key viewpoint and its key deformation (paper §2).

    viewpoint: (3,) unit vector from the key pose's root toward the camera. pose: the key pose.
    deformation: the key deformation relative to the skeleton
    (:class:`~vdanim.deform.KeyDeformation`), or None (the posed mesh is the key deformation).
    camera: the recovered camera (None when the viewpoint was given directly). sketch: the
    sketch it came from (or None). results: the stage results (``camera``: its fit,
    ``pose``: the posing result, ``deformation``: the :class:`~vdanim.deform.SketchDeformation`)
    for stages that ran.
    """

    viewpoint: np.ndarray
    pose: Pose
    deformation: Any = None
    camera: Camera | None = None
    sketch: Sketch | None = None
    results: Mapping[str, Any] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        v = as_points("viewpoint", self.viewpoint, (3,))
        n = np.linalg.norm(v)
        if not n > 1e-12:
            raise InputError("a key viewpoint must be a non-zero vector")
        object.__setattr__(self, "viewpoint", v / n)
        if not isinstance(self.pose, Pose):
            raise InputError(f"a ViewDependentModel needs a Pose, got {type(self.pose).__name__}")

    def mesh(self, character: Any) -> np.ndarray:
        """(V, 3) the key deformed mesh (at the key pose)."""
        from vdanim.deform import deformed_vertices

        return deformed_vertices(character, self.pose, self.deformation)


def model_from_pose(pose: Pose, viewpoint: np.ndarray | None = None, *,
                    camera: Camera | None = None, deformation: Any = None) -> ViewDependentModel:
    """A view-dependent model from a pose (e.g. the last IK pose, paper §5): the viewpoint
    given, or that of ``camera`` seen from the pose's root."""
    if viewpoint is None:
        if camera is None:
            raise InputError("model_from_pose needs a viewpoint or a camera")
        viewpoint = camera.viewpoint(pose.root)
    return ViewDependentModel(np.asarray(viewpoint, float), pose, deformation, camera)


def _check_character(character: Any) -> None:
    from vdanim.character import Character

    if not isinstance(character, Character):
        raise InputError(f"character must be a Character, got {type(character).__name__}")


def _options(name: str, options: Any, fn: Any, reserved: Sequence[str]) -> dict[str, Any]:
    """``options`` as a dict of keyword arguments ``fn`` takes (minus those the pipeline sets),
    or an :class:`InputError` naming the one it does not."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise InputError(f"{name} must map option names to values, got "
                         f"{type(options).__name__}")
    params = inspect.signature(fn).parameters
    known = [p for p in params if p not in reserved
             and params[p].kind in (inspect.Parameter.KEYWORD_ONLY,
                                    inspect.Parameter.POSITIONAL_OR_KEYWORD)]
    for k in options:
        if k not in known:
            raise InputError(f"{name}: unknown option {k!r}; {fn.__module__}.{fn.__name__} "
                             f"takes {', '.join(known)}")
    return dict(options)


def recover_sketch_camera(character: Any, sketch: Sketch, **options: Any) -> Camera:
    """Stage 1: the camera from the sketch's rigid marks, their 3D points at the rest pose.

    The sketch's camera model is used, with ``Sketch.scale`` for the orthographic one.
    options: further keywords of :func:`vdanim.camera.recover` (``robust``, ``threshold``
    with it, ``refine``, ``seed`` …)."""
    _check_character(character)
    if not isinstance(sketch, Sketch):
        raise InputError(f"recover_sketch_camera needs a Sketch, got {type(sketch).__name__}")
    kw = _options("camera options", options, recover,
                  ("points2d", "points3d", "model", "image_size"))
    if not sketch.rigid_marks:
        raise InputError("the sketch has no rigid marks to recover a camera from; click rigid "
                         "joints (or pass camera=)")
    if sketch.camera_model == "orthographic":
        if sketch.scale is None and kw.get("scale") is None:
            raise InputError("the sketch's camera model is 'orthographic', which needs its "
                             "scale: set Sketch.scale (pixels per world unit) or use "
                             "'weak_perspective' to estimate it")
        if sketch.scale is not None:
            kw.setdefault("scale", sketch.scale)
    names = list(sketch.rigid_marks)
    X = character.marker_positions(names)
    x = np.array([sketch.rigid_marks[n] for n in names])
    return recover(x, X, model=sketch.camera_model, image_size=sketch.size, **kw)


def build_model(
    character: Any,
    sketch: Sketch,
    *,
    camera: Camera | None = None,
    pose: Pose | None = None,
    deformation: Any = None,
    chains: Any = None,
    decay: Any = None,
    camera_options: Mapping[str, Any] | None = None,
    pose_options: Mapping[str, Any] | None = None,
    deform_options: Mapping[str, Any] | None = None,
    refine_camera: bool = False,
) -> ViewDependentModel:
    """Run the VDD pipeline for one sketch: camera → pose → deformation.

    camera / pose / deformation: a hand-corrected result for that stage, which is then not
    run (``deformation=False`` skips the mesh deformation even with point marks). chains:
    the kinematic chains for posing (Algorithm 1). decay: the radial decay of Algorithm 2.
    *_options: passed to :func:`vdanim.camera.recover`, :func:`vdanim.posing.pose_to_sketch`
    and :func:`vdanim.deform.deform_to_sketch`.
    refine_camera: when both the camera and the pose are recovered, start from the
    rigid-marks camera and then refine camera and pose together on every mark
    (:func:`vdanim.posing.fit_camera_and_pose`): a projective camera fitted to a torso
    alone trades focal length against distance, and the limbs' marks settle it.
    ``results["pose"]`` is then the :class:`~vdanim.posing.CameraPoseResult`.
    """
    from vdanim.deform import KeyDeformation, deform_to_sketch
    from vdanim.posing import pose_to_sketch

    _check_character(character)
    if not isinstance(sketch, Sketch):
        raise InputError(f"build_model needs a Sketch, got {type(sketch).__name__}")
    if camera is not None and not isinstance(camera, Camera):
        raise InputError(f"camera must be a Camera (or None to recover it), got "
                         f"{type(camera).__name__}")
    if pose is not None:
        if not isinstance(pose, Pose):
            raise InputError(f"pose must be a Pose (or None to pose to the marks), got "
                             f"{type(pose).__name__}")
        pose.check_matches(character.skeleton)
    if not (deformation is None or deformation is False
            or isinstance(deformation, KeyDeformation)):
        raise InputError(f"deformation must be a KeyDeformation, None (run the stage) or False "
                         f"(skip it), got {type(deformation).__name__}")
    cam_kw = _options("camera_options", camera_options, recover,
                      ("points2d", "points3d", "model", "image_size"))
    pose_kw = _options("pose_options", pose_options, pose_to_sketch,
                       ("character", "camera", "marks", "pose", "chains"))
    deform_kw = _options("deform_options", deform_options, deform_to_sketch,
                         ("character", "pose", "camera", "point_marks", "decay"))
    if not isinstance(refine_camera, bool):
        raise InputError(f"refine_camera must be True or False, got {refine_camera!r}")
    results: dict[str, Any] = {}
    joint_fit = refine_camera and camera is None and pose is None and bool(sketch.joint_marks)
    if camera is None:
        camera = recover_sketch_camera(character, sketch, **cam_kw)
        results["camera"] = camera.fit
    if joint_fit:
        from vdanim.posing import fit_camera_and_pose

        fit = fit_camera_and_pose(
            character, {**sketch.joint_marks, **sketch.rigid_marks}, camera=camera,
            rigid=list(sketch.rigid_marks), chains=chains, pose_options=pose_kw)
        camera, pose = fit.camera, fit.pose
        results["camera"], results["pose"] = camera.fit, fit
    if pose is None:
        if sketch.joint_marks:
            kw = {"rigid": list(sketch.rigid_marks), **pose_kw}   # chains never move them
            res = pose_to_sketch(character, camera, dict(sketch.joint_marks), pose=None,
                                 chains=chains, **kw)
            results["pose"] = res
            pose = res.pose
        else:
            pose = Pose.rest(character.skeleton)
    pose.check_matches(character.skeleton)
    if deformation is False:
        deformation = None
    elif deformation is None and sketch.point_marks:
        res = deform_to_sketch(character, pose, camera, list(sketch.point_marks), decay,
                               **deform_kw)
        results["deformation"] = res
        deformation = res.key
    return ViewDependentModel(camera.viewpoint(pose.root), pose, deformation, camera, sketch,
                              results)
