"""The stage engine of the VDD pipeline (paper §3–4): one sketch → one
:class:`~vdanim.sketch.ViewDependentModel`, in stages that are pure functions.

Each stage takes its inputs and returns a :class:`StageResult` — its value, the residual of
every mark in pixels, JSON-safe details and warnings — and can be run alone, for one sketch,
with a hand-corrected value in place of the computed one (the paper's "correct the recovered
view or pose by hand"):

1. :func:`camera_stage` (§4.2) — the camera from the sketch's *rigid marks* (joints,
   artificial joints or surface points that did not move from the base model), the points
   taken at the rest pose (:func:`vdanim.camera.recover`);
2. :func:`pose_stage` (§4.3.1, Algorithm 1) — the skeleton posed to the sketch's *joint
   marks* through the camera (:func:`vdanim.posing.pose_to_sketch`; the rest pose without
   marks), or with ``Sketch.refine_camera`` the camera and the pose refined together on every
   mark (:func:`vdanim.posing.fit_camera_and_pose`), which then also gives the camera;
3. :func:`deformation_stage` (§4.3.2, Algorithm 2) — the lattice deformed so the sketch's
   *point marks* are met (:func:`vdanim.deform.deform_to_sketch`), kept relative to the
   skeleton; none without point marks (a mannequin sketch: the posed mesh is the key
   deformation, §4.3.1);
4. :func:`key_model` — the key viewpoint (the camera's viewpoint seen from the key pose's root)
   with the key pose and deformation.

:func:`build_model` runs them in order. The project (:mod:`vdanim.project`) and the editor
call the same functions and only add caching and files.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vdanim.camera import Camera, describe_viewpoint, recover
from vdanim.character import Character
from vdanim.deform import deform_to_sketch
from vdanim.dffd import parse_points, point_positions
from vdanim.errors import InputError, VdanimError, add_context, check_options
from vdanim.pose import Pose
from vdanim.posing import fit_camera_and_pose, pose_to_sketch
from vdanim.rig import KeyDeformation, Rig
from vdanim.sketch import Sketch, ViewDependentModel

__all__ = [
    "StageResult",
    "STAGES",
    "camera_stage",
    "pose_stage",
    "deformation_stage",
    "key_model",
    "build_model",
    "refines_camera",
    "check_mark_names",
    "CAMERA_OPTIONS",
    "POSE_OPTIONS",
    "DEFORM_OPTIONS",
]

#: the stages, in order
STAGES = ("camera", "pose", "deformation")
#: a pose mark an unreachable chain misses by more than this (pixels) is warned about
UNREACHABLE_WARN_PX = 3.0
#: the camera models "auto" chooses among for a sketch whose proportions the stretch fit finds
#: (a general affine or projective camera could stretch the figure and take it for a view)
STRETCH_CAMERA_MODELS = ("perspective", "weak_perspective", "orthographic")
#: a silhouette fit that leaves the drawn figure less covered than this is warned about
SILHOUETTE_WARN_IOU = 0.8
#: keywords of :func:`vdanim.camera.recover` a caller may pass (the sketch sets the rest)
#: (robust, threshold, scale, noise_px and the view hint, given here, override the sketch's)
CAMERA_OPTIONS = ("robust", "threshold", "scale", "refine", "seed", "max_trials", "max_iterations",
                  "focal_px", "principal_point", "upright", "noise_px", "view",
                  "view_tolerance_deg", "candidates")
#: keywords of :func:`vdanim.posing.pose_to_sketch` a caller may pass
POSE_OPTIONS = ("simultaneous", "max_segments", "goal", "limits", "pixel_tol", "max_rounds",
                "max_passes", "ik_options")
#: keywords of :func:`vdanim.deform.deform_to_sketch` a caller may pass
DEFORM_OPTIONS = ("blend", "max_iterations", "tolerance", "damping", "copies")


@dataclass(frozen=True, eq=False)
class StageResult:
    """What one stage made of one sketch, and how well.

    stage: "camera", "pose" or "deformation". value: the stage's result — a
    :class:`~vdanim.camera.Camera`, a :class:`~vdanim.pose.Pose`, or a
    :class:`~vdanim.deform.KeyDeformation` (None: no deformation). residuals: {mark: pixels},
    the distance between each mark and where the result puts it. info: JSON-safe details
    (camera model and viewpoint, chains, iterations, converged …). warnings: what the user
    should know about the result, one sentence each. camera: the camera the sketch uses from
    this stage on (the pose stage's refined camera with ``refine_camera``; otherwise the
    camera it was given). detail: the solver's own result object (``CameraFit``,
    ``PoseResult``, ``CameraPoseResult``, ``SketchDeformation``), or None when hand-set.

    A mark whose point the result puts on or behind a perspective camera has no pixel
    (:meth:`vdanim.camera.Camera.project` gives NaN): it is left out of ``residuals``, named
    in ``info["behind_camera"]`` and in a warning — an RMS over it would be NaN, and no
    JSON file can hold one.
    """

    stage: str
    value: Any
    residuals: Mapping[str, float]
    info: Mapping[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    camera: Camera | None = None
    detail: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        unseen = sorted(n for n, v in self.residuals.items() if not np.isfinite(v))
        if not unseen:
            return
        # frozen: the cleaned fields are set once, here
        object.__setattr__(self, "residuals", {n: v for n, v in self.residuals.items()
                                               if n not in unseen})
        object.__setattr__(self, "info", {**self.info, "behind_camera": unseen})
        many = len(unseen) > 1
        object.__setattr__(self, "warnings", (*self.warnings, (
            f"{', '.join(unseen)} {'are' if many else 'is'} on or behind the camera in the "
            f"{self.stage} stage's result: {'they have' if many else 'it has'} no pixel, so "
            "no residual — drag the joints back into view (or the marks), or recover the "
            "camera again")))

    @property
    def rms_px(self) -> float:
        """RMS of the residuals, pixels (0 without marks)."""
        r = np.array(list(self.residuals.values()), dtype=float)
        return float(np.sqrt(np.mean(r * r))) if r.size else 0.0

    @property
    def max_px(self) -> float:
        """Largest residual, pixels."""
        return float(max(self.residuals.values(), default=0.0))

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe: the residuals, their RMS and maximum, the warnings and the details
        (not the value, which each stage stores in its own form)."""
        return {"stage": self.stage, "rms_px": self.rms_px, "max_px": self.max_px,
                "residuals_px": dict(self.residuals), "warnings": list(self.warnings),
                **self.info}


def _check(character: Any, sketch: Any, what: str) -> Character:
    """The character of ``character`` (a Rig, or a Character), once it and ``sketch`` are
    checked (the camera and the pose need the character alone; the deformation the rig)."""
    if not isinstance(character, Rig | Character):
        raise InputError(f"character must be a Rig or a Character, got "
                         f"{type(character).__name__}")
    if not isinstance(sketch, Sketch):
        raise InputError(f"{what} needs a Sketch, got {type(sketch).__name__}")
    return character.character if isinstance(character, Rig) else character


def _check_camera(camera: Any, what: str) -> None:
    if not isinstance(camera, Camera):
        raise InputError(f"{what} must be a Camera, got {type(camera).__name__}")


def _reprojection(camera: Camera, X: np.ndarray, x: Sequence[Sequence[float]]) -> list[float]:
    if len(x) == 0:
        return []
    d = np.asarray(camera.project(X)) - np.asarray(x, float)
    return [float(r) for r in np.linalg.norm(d, axis=1)]


def check_mark_names(character: Character, marks: Mapping[str, Any], what: str, *,
                     joints_only: bool = False, error: type[VdanimError] = InputError) -> None:
    """Raise ``error`` unless every mark of ``marks`` names a joint of the character (or,
    unless ``joints_only``, one of its surface points): the first unknown name, a "did you
    mean", and how many there are."""
    sk = character.skeleton
    known = set(sk.names) | (set() if joints_only else set(character.surface_points.names))
    bad = [n for n in marks if n not in known]
    if bad:
        kind = "joint" if joints_only else "joint or surface point"
        near = difflib.get_close_matches(bad[0], sorted(known), n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        more = f" (and {len(bad) - 1} more unknown names)" if len(bad) > 1 else ""
        raise error(f"{what} {bad[0]!r} is not a {kind} of the character{hint}{more}")


def refines_camera(sketch: Sketch, *, camera: Any = None, pose: Any = None) -> bool:
    """Whether the pose stage refines camera and pose together: ``sketch.refine_camera`` (or
    the stretch fit, which fits the three together) set, joint marks to pose, and neither the
    camera nor the pose hand-set."""
    return ((sketch.refine_camera or sketch.fits_stretch) and bool(sketch.joint_marks)
            and camera is None and pose is None)


# -- stage 1: the camera -------------------------------------------------------------------
def camera_stage(character: Character | Rig, sketch: Sketch, *,
                 camera: Camera | None = None,
                 options: Mapping[str, Any] | None = None) -> StageResult:
    """The sketch's camera (paper §4.2) from its rigid marks, at the rest pose.

    camera: a hand-set camera, used as given (its residuals are reported). options: further
    keywords of :func:`vdanim.camera.recover` (:data:`CAMERA_OPTIONS`); the sketch sets the
    model, the image size, ``scale``, ``robust`` and ``threshold``.
    """
    character = _check(character, sketch, "camera_stage")
    kw = check_options("camera_options", options, CAMERA_OPTIONS, "vdanim.camera.recover")
    names = list(sketch.rigid_marks)
    check_mark_names(character, sketch.rigid_marks, "rigid mark")
    x = [sketch.rigid_marks[n] for n in names]
    X = character.marker_positions(names) if names else np.zeros((0, 3))
    info: dict[str, Any] = {"model": sketch.camera_model}
    warnings: list[str] = []
    detail = None
    if camera is not None:
        _check_camera(camera, "camera")
        cam = camera
        residuals = dict(zip(names, _reprojection(cam, X, x), strict=True))
        info.update(hand_corrected=True, rejected=[])
    else:
        if not names:
            raise InputError("the sketch has no rigid marks to recover a camera from: mark the "
                             "root and the joints (or surface points) that did not move from "
                             "the rest pose, or give the camera")
        if sketch.camera_model == "orthographic" and sketch.scale is None \
                and kw.get("scale") is None:
            raise InputError("the sketch's camera model is 'orthographic', which needs its "
                             "scale: set Sketch.scale (pixels per world unit) or use "
                             "'weak_perspective' to estimate it")
        if sketch.scale is not None:
            kw.setdefault("scale", sketch.scale)
        if sketch.robust:
            kw.setdefault("robust", True)
        if sketch.threshold is not None:
            kw.setdefault("threshold", sketch.threshold)
        if sketch.noise_px is not None:
            kw.setdefault("noise_px", sketch.noise_px)
        if sketch.view is not None:
            kw.setdefault("view", sketch.view)
            kw.setdefault("view_tolerance_deg", sketch.view_tolerance_deg)
            kw.setdefault("view_origin", character.skeleton.rest_positions[0])
        if sketch.camera_model == "auto" and sketch.fits_stretch:
            # the stretch fit explains the drawing's proportions: only the rotation models,
            # which cannot stretch the figure, may explain the view
            kw.setdefault("candidates", STRETCH_CAMERA_MODELS)
        cam = recover(np.array(x), X, model=sketch.camera_model, image_size=sketch.size, **kw)
        fit = cam.fit
        detail = fit
        residuals = {n: float(r) for n, r in zip(names, fit.residuals, strict=True)}
        info.update(model=fit.model or cam.model, iterations=int(fit.iterations),
                    converged=bool(fit.converged), rejected=[names[i] for i in fit.rejected])
        if sketch.camera_model != info["model"]:
            info["requested_model"] = sketch.camera_model
        if fit.selection is not None:
            info["selection"] = fit.selection.to_dict()
        if fit.view is not None:
            info["view"] = fit.view.to_dict()
        if fit.ambiguous:
            info["ambiguous"] = True
        root = character.skeleton.rest_positions[0]
        if fit.alternatives:
            info["alternatives"] = [_alternative(alt, root) for alt in fit.alternatives]
        warnings += list(fit.warnings)
    root = character.skeleton.rest_positions[0]
    info["viewpoint"] = [float(v) for v in cam.viewpoint(root)]
    info["viewpoint_words"] = describe_viewpoint(cam.viewpoint(root))
    info["marks"] = len(residuals)
    return StageResult("camera", cam, residuals, info, tuple(warnings), cam, detail)


def _alternative(cam: Camera, root: np.ndarray) -> dict[str, Any]:
    """A camera the marks also allow (a mirror view), JSON-safe: its viewpoint (also in
    words), its RMS and the camera itself, for the user to pick."""
    vp = cam.viewpoint(root)
    rms = float(cam.fit.rms) if cam.fit is not None else None
    return {"viewpoint": [float(v) for v in vp], "viewpoint_words": describe_viewpoint(vp),
            "rms_px": rms, "camera": cam.to_dict()}


# -- stage 2: the pose ---------------------------------------------------------------------
def pose_stage(character: Character | Rig, sketch: Sketch, camera: Camera, *,
               pose: Pose | None = None, hand_camera: bool = False,
               options: Mapping[str, Any] | None = None) -> StageResult:
    """The sketch's pose (Algorithm 1) through ``camera`` (the camera stage's), and the
    camera the sketch uses from now on (``result.camera``).

    pose: a hand-set pose, used as given (its residuals are reported). hand_camera: the
    camera was hand-set (then it is not refined). With ``sketch.refine_camera`` (and neither
    hand-set) camera and pose are fitted together on every mark from ``camera``
    (:func:`vdanim.posing.fit_camera_and_pose`): the residuals are those of every mark and
    ``info["refined_camera"]`` describes the refined camera. Without joint marks: the rest
    pose. options: keywords of :func:`vdanim.posing.pose_to_sketch` (:data:`POSE_OPTIONS`).
    """
    character = _check(character, sketch, "pose_stage")
    _check_camera(camera, "camera")
    kw = check_options("pose_options", options, POSE_OPTIONS, "vdanim.posing.pose_to_sketch")
    sk = character.skeleton
    info: dict[str, Any] = {}
    warnings: list[str] = []
    detail = None
    out_camera = camera
    chains = None if sketch.chains is None else [list(c) for c in sketch.chains]
    if pose is not None:
        if not isinstance(pose, Pose):
            raise InputError(f"pose must be a Pose (or None to pose to the marks), got "
                             f"{type(pose).__name__}")
        pose.check_matches(sk)
        names = list(sketch.joint_marks)
        check_mark_names(character, sketch.joint_marks, "joint mark", joints_only=True)
        X = character.marker_positions(names, pose) if names else np.zeros((0, 3))
        residuals = dict(zip(names, _reprojection(camera, X, [sketch.joint_marks[n]
                                                                for n in names]), strict=True))
        info["hand_corrected"] = True
    elif not sketch.joint_marks:
        pose = Pose.rest(sk)
        residuals = {}
        info["note"] = "no joint marks: the rest pose"
    elif (sketch.refine_camera or sketch.fits_stretch) and not hand_camera:
        check_mark_names(character, sketch.joint_marks, "joint mark", joints_only=True)
        extra: dict[str, Any] = {}
        if sketch.fits_stretch:     # the bones' lengths fitted with the camera and the pose
            extra["stretch"] = True
        if sketch.view is not None:
            extra.update(view=sketch.view, view_tolerance_deg=sketch.view_tolerance_deg)
        rigid = dict(sketch.rigid_marks)
        left_out: list[str] = []
        if sketch.fits_stretch:
            # a surface point is fixed on the rest mesh in the joint fit, so it would not
            # follow the bones' lengths: the stretch fit uses the joint marks only
            left_out = [n for n in rigid if n not in set(sk.names)]
            rigid = {n: xy for n, xy in rigid.items() if n not in left_out}
            if not rigid:
                rigid, left_out = dict(sketch.rigid_marks), []
        fit = fit_camera_and_pose(character, {**sketch.joint_marks, **rigid},
                                  camera=camera, rigid=list(rigid),
                                  chains=chains, pose_options=kw, **extra)
        if left_out:
            info["left_out_of_stretch"] = left_out
        detail, pose, out_camera = fit, fit.pose, fit.camera
        residuals = {k: float(v) for k, v in fit.residuals.items()}
        used = [residuals[k] for k in fit.camera_marks if k in residuals]
        root = sk.rest_positions[0]
        info.update(chains=[list(c) for c in fit.chains], iterations=int(fit.iterations),
                    rounds=int(fit.rounds), unreachable=list(fit.unreachable),
                    refined_camera={
                        "model": out_camera.model, "stage": fit.stage, "marks": len(used),
                        "rms_px": float(np.sqrt(np.mean(np.square(used)))) if used else 0.0,
                        "max_px": max(used, default=0.0),
                        "initial_rms_px": float(fit.history[0]) if fit.history else None,
                        "viewpoint": [float(v) for v in out_camera.viewpoint(root)],
                        "viewpoint_words": describe_viewpoint(out_camera.viewpoint(root)),
                        "camera": out_camera.to_dict()})
        if sketch.fits_stretch:   # the bones the drawing lengthened or shortened, by name
            info["bone_scales"] = {sk.names[j]: float(v) for j, v in
                                   enumerate(fit.bone_scales) if abs(np.log(v)) > 0.01}
    else:
        check_mark_names(character, sketch.joint_marks, "joint mark", joints_only=True)
        res = pose_to_sketch(character, camera, dict(sketch.joint_marks), chains=chains,
                             rigid=list(sketch.rigid_marks), **kw)
        detail, pose = res, res.pose
        residuals = {k: float(v) for k, v in res.residuals.items()}
        info.update(chains=[list(c) for c in res.chains], fixed=list(res.fixed),
                    converged=bool(res.converged), iterations=int(res.iterations),
                    rounds=int(res.rounds), unreachable=list(res.unreachable))
    # a chain just short of a noisy mark is not news: warn beyond the marks' noise
    far = {n: residuals[n] for n in info.get("unreachable", ())
           if residuals.get(n, 0.0) > UNREACHABLE_WARN_PX}
    if far:
        warnings.append("the chains of " + ", ".join(f"{n} ({v:.1f} px)" for n, v in
                                                     far.items())
                        + " cannot reach their marks (the limbs drawn are longer than the "
                        "skeleton's; stretch fits the bone lengths)")
    info["marks"] = len(residuals)
    return StageResult("pose", pose, residuals, info, tuple(warnings), out_camera, detail)


# -- stage 3: the deformation ------------------------------------------------------------
def deformation_stage(character: Character | Rig, sketch: Sketch, camera: Camera, pose: Pose, *,
                      deformation: KeyDeformation | None | bool = None,
                      options: Mapping[str, Any] | None = None) -> StageResult:
    """The sketch's key deformation (Algorithm 2) at ``pose`` through ``camera``.

    deformation: a hand-set :class:`~vdanim.deform.KeyDeformation`, used as given (its
    residuals are reported), or False to skip the stage (no deformation, whatever the point
    marks). Without point marks: no deformation (the posed mesh is the key deformation).
    options: keywords of :func:`vdanim.deform.deform_to_sketch` (:data:`DEFORM_OPTIONS`).
    """
    _check(character, sketch, "deformation_stage")
    _check_camera(camera, "camera")
    rig = Rig.of(character)
    if not isinstance(pose, Pose):
        raise InputError(f"pose must be a Pose, got {type(pose).__name__}")
    kw = check_options("deform_options", options, DEFORM_OPTIONS,
                       "vdanim.deform.deform_to_sketch")
    info: dict[str, Any] = {}
    labels = [_point_label(p) for p, _ in sketch.point_marks]
    if deformation is None and sketch.silhouette:
        return _silhouette_stage(rig, sketch, camera, pose)
    if deformation is False or (deformation is None and not sketch.point_marks):
        info["note"] = ("deformation skipped" if deformation is False
                        else "no point marks: the posed mesh is the key deformation")
        return StageResult("deformation", None, {}, {**info, "marks": 0}, (), camera)
    if deformation is not None:
        if not isinstance(deformation, KeyDeformation):
            raise InputError(f"deformation must be a KeyDeformation, None (run the stage) or "
                             f"False (skip it), got {type(deformation).__name__}")
        residuals = _point_residuals(rig, sketch, camera,
                                     rig.deformed_vertices(pose, deformation))
        info.update(hand_corrected=True, marks=len(residuals))
        return StageResult("deformation", deformation, residuals, info, (), camera)
    decay = None if sketch.decay is False else sketch.decay
    res = deform_to_sketch(rig, pose, camera, list(sketch.point_marks), decay, **kw)
    residuals = dict(zip(labels, (float(v) for v in res.residuals), strict=True))
    info.update(iterations=int(res.iterations), converged=bool(res.converged),
                rank=int(res.rank),
                max_offset_m=float(np.linalg.norm(res.offsets, axis=1).max()),
                marks=len(residuals))
    return StageResult("deformation", res.key, residuals, info, (), camera, res)


def _silhouette_stage(rig: Rig, sketch: Sketch, camera: Camera, pose: Pose) -> StageResult:
    """The deformation stage of a ``silhouette`` sketch: the model's contour fitted to the
    drawn figure (:func:`vdanim.silhouette.fit_silhouette`), its point and joint marks held."""
    if sketch.outline is None:
        raise InputError("a silhouette sketch needs the drawn figure: give Sketch.outline (a "
                         "mask, the sketch image or a closed polyline), or set silhouette "
                         "to false")
    # scikit-image and the contour code load ~0.5 s: only silhouette sketches pay for them
    from vdanim.silhouette import fit_silhouette

    fit = fit_silhouette(rig, pose, camera, sketch.outline,
                         joint_marks=dict(sketch.joint_marks) or None,
                         point_marks=list(sketch.point_marks) or None)
    residuals = _point_residuals(rig, sketch, camera, fit.vertices)
    summary = fit.summary()
    figure = summary.pop("figure")
    summary["figure"] = {k: figure[k] for k in ("source", "image_size", "area")}
    info = {"silhouette": summary, "iou": float(fit.iou),
            "iou_before": float(fit.iou_before),
            "contour_px": float(fit.contour_distance),
            "contour_px_before": float(fit.contour_distance_before),
            "iterations": int(fit.iterations), "marks": len(residuals),
            "max_offset_m": float(np.linalg.norm(fit.offsets, axis=1).max())}
    warnings = []
    if fit.iou < SILHOUETTE_WARN_IOU:
        warnings.append(f"the model covers the drawn figure only to IoU {fit.iou:.2f}: check "
                        "the segmentation (draw a mask file beside the sketch) or the pose")
    return StageResult("deformation", fit.key, residuals, info, tuple(warnings), camera, fit)


def _point_residuals(rig: Rig, sketch: Sketch, camera: Camera, mesh: np.ndarray
                     ) -> dict[str, float]:
    """{point mark label: pixels}: how far each of the sketch's point marks is from its
    point on ``mesh`` (V, 3) through ``camera``."""
    if not sketch.point_marks:
        return {}
    pts = parse_points([p for p, _ in sketch.point_marks], rig.n_vertices,
                       len(rig.character.faces))
    X = point_positions(pts, mesh, rig.character.faces)
    r = _reprojection(camera, X, [xy for _, xy in sketch.point_marks])
    return {_point_label(p): float(v) for (p, _), v in zip(sketch.point_marks, r, strict=True)}


def _point_label(p: Any) -> str:
    """A point mark's name in residual tables: its surface point name, "vertex i" or
    "face f (b0, b1, b2)"."""
    if isinstance(p, tuple):
        return f"face {p[0]} {tuple(round(float(b), 3) for b in p[1])}"
    return f"vertex {p}" if isinstance(p, int | np.integer) else str(p)


# -- the key model -----------------------------------------------------------------------
def key_model(sketch: Sketch | None, camera: Camera, pose: Pose,
              deformation: KeyDeformation | None = None,
              stages: Mapping[str, StageResult] | None = None) -> ViewDependentModel:
    """The view-dependent model: the key viewpoint is ``camera``'s viewpoint seen from the
    key pose's root. stages: the :class:`StageResult` of each stage that made it."""
    _check_camera(camera, "camera")
    stages = dict(stages or {})
    results = {k: r.detail for k, r in stages.items() if r.detail is not None}
    return ViewDependentModel(camera.viewpoint(pose.root), pose, deformation, camera, sketch,
                              results, stages)


def build_model(
    character: Character | Rig,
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
    refine_camera: bool | None = None,
) -> ViewDependentModel:
    """Run the VDD pipeline for one sketch: camera → pose → deformation → key model.

    camera / pose / deformation: a hand-corrected result for that stage, used as given
    (``deformation=False`` skips the mesh deformation even with point marks). chains, decay,
    refine_camera: override the sketch's own (``Sketch.chains``, ``Sketch.decay``,
    ``Sketch.refine_camera``). *_options: passed to :func:`vdanim.camera.recover`,
    :func:`vdanim.posing.pose_to_sketch` and :func:`vdanim.deform.deform_to_sketch`.
    ``model.results`` holds the :class:`StageResult` of every stage.
    """
    ch = _check(character, sketch, "build_model")
    changes = {k: v for k, v in (("chains", chains), ("decay", decay),
                                 ("refine_camera", refine_camera)) if v is not None}
    if changes:
        sketch = sketch.with_options(**changes)
    # everything is checked before any stage runs
    if camera is not None and not isinstance(camera, Camera):
        raise InputError(f"camera must be a Camera (or None to recover it), got "
                         f"{type(camera).__name__}")
    if pose is not None:
        if not isinstance(pose, Pose):
            raise InputError(f"pose must be a Pose (or None to pose to the marks), got "
                             f"{type(pose).__name__}")
        pose.check_matches(ch.skeleton)
    if not (deformation is None or deformation is False
            or isinstance(deformation, KeyDeformation)):
        raise InputError(f"deformation must be a KeyDeformation, None (run the stage) or False "
                         f"(skip it), got {type(deformation).__name__}")
    check_options("camera_options", camera_options, CAMERA_OPTIONS, "vdanim.camera.recover")
    check_options("pose_options", pose_options, POSE_OPTIONS, "vdanim.posing.pose_to_sketch")
    check_options("deform_options", deform_options, DEFORM_OPTIONS,
                  "vdanim.deform.deform_to_sketch")
    results: dict[str, StageResult] = {}
    try:
        stage = "camera"
        results[stage] = camera_stage(character, sketch, camera=camera,
                                      options=camera_options)
        stage = "pose"
        results[stage] = pose_stage(character, sketch, results["camera"].value, pose=pose,
                                    hand_camera=camera is not None, options=pose_options)
        stage = "deformation"
        cam, p = results["pose"].camera, results["pose"].value
        results[stage] = deformation_stage(character, sketch, cam, p,
                                           deformation=deformation, options=deform_options)
    except VdanimError as exc:
        raise add_context(exc, f"{stage} stage: ") from None
    return key_model(sketch, cam, p, results["deformation"].value, results)
