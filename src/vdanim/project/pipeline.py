"""The project's stages: the stage engine (:mod:`vdanim.stages`) run on the project's
sketches through its cache (:class:`~vdanim.project.cache.StageCache`).

Nothing here is geometry: each function looks the stage's result up by its key, runs the
stage function when it misses, stores what it returns, and reports it as a
:class:`StageReport` (the stage result, which sketch, whether it came from the cache).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from vdanim.camera import Camera
from vdanim.deform import KeyDeformation
from vdanim.errors import VdanimError, add_context
from vdanim.io.files import read_regular
from vdanim.io.image import MAX_IMAGE_BYTES
from vdanim.io.outline import SketchOutline, load_outline, mask_path
from vdanim.pose import Pose
from vdanim.project.schema import ProjectError, SketchSpec, pose_from_dict
from vdanim.sketch import ViewDependentModel
from vdanim.stages import (
    StageResult,
    camera_stage,
    check_mark_names,
    deformation_stage,
    key_model,
    pose_stage,
    refines_camera,
)
from vdanim.viewsphere import ViewSphere

if TYPE_CHECKING:   # the workspace imports this module
    from vdanim.project.workspace import Project

__all__ = ["StageReport", "BuildResult", "run_camera", "run_pose", "run_deformation",
           "run_model", "run_build", "spec_refines_camera"]


@dataclass(frozen=True)
class StageReport:
    """What one stage did for one sketch, and how well.

    stage: "camera", "pose" or "deformation". cached: read from ``cache/`` rather than run.
    residuals: {mark: pixels} — distance between each mark and where the result puts it.
    rms_px / max_px: their RMS and maximum, pixels. info: stage details (camera model and
    viewpoint, chains, iterations, converged …), JSON-safe. warnings: one sentence each.
    """

    sketch: str
    stage: str
    cached: bool
    residuals: dict[str, float]
    info: dict[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    @classmethod
    def of(cls, sketch: str, result: StageResult, cached: bool = False) -> StageReport:
        return cls(sketch, result.stage, cached, dict(result.residuals), dict(result.info),
                   tuple(result.warnings))

    @property
    def rms_px(self) -> float:
        r = np.array(list(self.residuals.values()), dtype=float)
        return float(np.sqrt(np.mean(r * r))) if r.size else 0.0

    @property
    def max_px(self) -> float:
        return float(max(self.residuals.values(), default=0.0))

    def to_dict(self) -> dict[str, Any]:
        return {"sketch": self.sketch, "stage": self.stage, "cached": self.cached,
                "rms_px": self.rms_px, "max_px": self.max_px,
                "residuals_px": dict(self.residuals), "warnings": list(self.warnings),
                **self.info}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], cached: bool) -> StageReport:
        info = {k: v for k, v in d.items() if k not in (
            "sketch", "stage", "cached", "rms_px", "max_px", "residuals_px", "warnings")}
        return cls(d["sketch"], d["stage"], cached,
                   {k: float(v) for k, v in d["residuals_px"].items()}, info,
                   tuple(d.get("warnings", ())))


@dataclass(frozen=True)
class BuildResult:
    """models: {sketch name: ViewDependentModel} in project order; sphere: the
    :class:`~vdanim.viewsphere.ViewSphere` over the view sphere's sketches (``keys``, in the
    sphere's key order: every built sketch, or those of ``view_sphere.sketches``, the others
    being keyframes of the timeline only; when none of those was built, every built one);
    reports: every stage's report."""

    models: dict[str, ViewDependentModel]
    sphere: ViewSphere
    reports: list[StageReport]
    keys: tuple[str, ...] = ()

    @property
    def sphere_models(self) -> dict[str, ViewDependentModel]:
        """{sketch name: model} of the view sphere's keys, in key order."""
        return {n: self.models[n] for n in (self.keys or tuple(self.models))}


def spec_refines_camera(s: SketchSpec) -> bool:
    """Whether the sketch's pose stage refines its camera (``refine_camera``, joint marks,
    neither camera nor pose hand-set)."""
    return refines_camera(s.sketch(), camera=s.camera, pose=s.pose)


def _stage_error(s: SketchSpec, stage: str, exc: VdanimError) -> VdanimError:
    return add_context(exc, f"sketch {s.name!r}, {stage}: ")


def _hand_set(project: Project, s: SketchSpec, what: str, fn: Any) -> Any:
    try:
        return fn()
    except VdanimError as exc:
        raise ProjectError(f"{project.file}: sketches[{project.sketches.index(s)}].{what}: "
                           f"{exc}") from None


# -- the stages through the cache -----------------------------------------------------------
def run_camera(project: Project, name: str, recompute: bool = False
               ) -> tuple[Camera, StageReport]:
    """The sketch's camera (paper §4.2) and its report: residuals of the rigid marks."""
    s = project.sketch(name)
    cache = project.cache
    key = cache.camera_key(s)
    if not recompute and (d := cache.read_json(s.name, "camera", key)) is not None:
        try:
            return Camera.from_dict(d["camera"]), StageReport.from_dict(d["report"], True)
        except (VdanimError, KeyError, TypeError):
            pass   # unreadable: run the stage again
    ch = project.character()
    hand = _hand_set(project, s, "camera", s.hand_camera)
    if hand is None and not s.rigid_marks:
        raise ProjectError(
            f"sketch {s.name!r} has no rigid marks: mark the root and the joints (or surface "
            "points) that did not move from the rest pose, with `vdanim mark`")
    check_mark_names(ch, s.rigid_marks, f"sketch {s.name!r} rigid mark", error=ProjectError)
    try:
        res = camera_stage(ch, s.sketch(), camera=hand)
    except VdanimError as exc:
        raise _stage_error(s, "camera", exc) from None
    rep = StageReport.of(s.name, res)
    cache.store_json(s.name, "camera", key, {"camera": res.value.to_dict(),
                                             "report": rep.to_dict()})
    return res.value, rep


def run_pose(project: Project, name: str, recompute: bool = False
             ) -> tuple[Pose, StageReport, Camera]:
    """The sketch's pose (Algorithm 1), its report (residuals of the joint marks, or of every
    mark when the camera is refined with it) and the camera the sketch uses from then on."""
    s = project.sketch(name)
    cache = project.cache
    refine = spec_refines_camera(s)
    key = cache.pose_key(s)
    if not recompute and (d := cache.read_json(s.name, "pose", key)) is not None:
        try:
            refined = None if d.get("camera") is None else Camera.from_dict(d["camera"])
            if refined is not None or not refine:
                cam = refined if refined is not None else run_camera(project, name)[0]
                return (pose_from_dict(d["pose"]), StageReport.from_dict(d["report"], True),
                        cam)
        except (VdanimError, KeyError, TypeError, ValueError):
            pass   # unreadable: run the stage again
    ch = project.character()
    cam, _ = run_camera(project, name)
    hand = _hand_set(project, s, "pose", s.hand_pose)
    if hand is not None:
        _hand_set(project, s, "pose", lambda: hand.check_matches(ch.skeleton))
    check_mark_names(ch, s.joint_marks, f"sketch {s.name!r} joint mark", joints_only=True,
                     error=ProjectError)
    try:
        res = pose_stage(ch, s.sketch(), cam, pose=hand, hand_camera=s.camera is not None)
    except VdanimError as exc:
        raise _stage_error(s, "pose", exc) from None
    rep = StageReport.of(s.name, res)
    refined = res.camera if refine else None
    cache.store_json(s.name, "pose", key, {
        "pose": res.value.to_dict(), "report": rep.to_dict(),
        "camera": None if refined is None else refined.to_dict()})
    return res.value, rep, res.camera


def run_deformation(project: Project, name: str, recompute: bool = False
                    ) -> tuple[KeyDeformation | None, StageReport]:
    """The sketch's key deformation (Algorithm 2; None without point marks) and its report:
    residuals of the point marks."""
    s = project.sketch(name)
    cache = project.cache
    key = cache.deformation_key(s, outline_digest(project, s) if s.silhouette else None)
    if not recompute and (hit := cache.read_npz(s.name, "deformation", key)) is not None:
        meta, arrays = hit
        try:
            kd = None
            if "offsets" in arrays:
                kd = KeyDeformation.from_arrays(arrays, meta["blend"])
            return kd, StageReport.from_dict(meta["report"], True)
        except (VdanimError, KeyError, TypeError):
            pass   # unreadable: run the stage again
    pose, _, cam = run_pose(project, name)
    sketch = s.sketch()
    if s.silhouette:
        sketch = sketch.with_options(outline=sketch_outline(project, s).outline)
    try:
        res = deformation_stage(project.rig(), sketch, cam, pose)
    except VdanimError as exc:
        raise _stage_error(s, "deformation", exc) from None
    rep = StageReport.of(s.name, res)
    kd = res.value
    meta = {"report": rep.to_dict(), "blend": "linear" if kd is None else kd.blend}
    cache.store_npz(s.name, "deformation", key, meta, {} if kd is None else kd.to_arrays())
    return kd, rep


def sketch_outline(project: Project, s: SketchSpec) -> SketchOutline:
    """A silhouette sketch's figure: its mask file (``<sketch>.mask.png`` beside the image)
    when there is one, else the sketch image, segmented by the fit."""
    if s.image is None:
        raise ProjectError(f"sketch {s.name!r} fits its silhouette but has no image: add the "
                           "drawing (vdanim add-sketch) or set silhouette to false")
    try:
        out = load_outline(project.path(s.image))
    except VdanimError as exc:
        raise ProjectError(f"sketch {s.name!r}: {exc}") from None
    if tuple(out.size) != tuple(s.size):
        raise ProjectError(f"sketch {s.name!r}: the image is {out.size[0]}×{out.size[1]} px but "
                           f"the sketch is {s.size[0]}×{s.size[1]}: re-add the right image")
    return out


def outline_digest(project: Project, s: SketchSpec) -> str:
    """What a silhouette sketch's figure depends on: the hashes of its image and of its mask
    file (or that there is none), so editing either reruns the fit."""
    h = hashlib.sha256()
    for p in (None if s.image is None else project.path(s.image),
              None if s.image is None else mask_path(project.path(s.image))):
        h.update(b"-" if p is None or not p.is_file() else hashlib.sha256(
            read_regular(p, what=str(p), max_bytes=MAX_IMAGE_BYTES,
                         error=ProjectError)).digest())
    return h.hexdigest()[:20]


def run_model(project: Project, name: str, recompute: bool = False
              ) -> tuple[ViewDependentModel, list[StageReport]]:
    """The sketch's :class:`~vdanim.sketch.ViewDependentModel` (all three stages) and the
    three reports."""
    _, r1 = run_camera(project, name, recompute)
    pose, r2, cam = run_pose(project, name, recompute)
    kd, r3 = run_deformation(project, name, recompute)
    s = project.sketch(name)
    return key_model(s.sketch(), cam, pose, kd), [r1, r2, r3]


def run_build(project: Project, names: Iterable[str] | None = None, recompute: bool = False,
              progress: Callable[[int, int, str], None] | None = None) -> BuildResult:
    """Every (or the named) sketch's model and the view sphere over them. progress: called
    as ``progress(done, total, sketch)`` before each sketch (done = sketches finished so far)
    and once more at the end with done = total (the editor's progress bar)."""
    models: dict[str, ViewDependentModel] = {}
    reports: list[StageReport] = []
    specs = project.select(names)
    for i, s in enumerate(specs):
        if progress is not None:
            progress(i, len(specs), s.name)
        m, r = run_model(project, s.name, recompute)
        models[s.name] = m
        reports += r
    if progress is not None:
        progress(len(specs), len(specs), "")
    vs = project.view_sphere
    chosen = vs.get("sketches")
    # a build of only some sketches (`vdanim build NAME`) none of which is in the view sphere
    # gets the sphere of what it built
    keys = tuple(n for n in models if chosen is None or n in chosen) or tuple(models)
    try:
        sphere = ViewSphere([models[n] for n in keys], vs["sharpness"],
                            sharpening=vs["sharpening"], character=project.rig())
    except VdanimError as exc:
        listed = ", ".join(f"{i} = {n!r}" for i, n in enumerate(keys))
        raise add_context(exc, "view sphere: ", f" (key viewpoints: {listed})") from None
    return BuildResult(models, sphere, reports, keys)
