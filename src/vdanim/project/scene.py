"""The project's shot: its camera path (:class:`~vdanim.camerapath.CameraPath`) and its
timeline (:class:`~vdanim.timeline.Timeline`), turned from the validated ``camera_path`` and
``timeline`` fields of ``project.json`` into objects.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from vdanim import camerapath as cp
from vdanim.animation import PoseKey, PoseTrack
from vdanim.errors import VdanimError, add_context
from vdanim.pose import Pose
from vdanim.project.pipeline import BuildResult
from vdanim.project.schema import DEFAULT_PATH, PRESETS, ProjectError, pose_from_dict
from vdanim.sketch import ViewDependentModel
from vdanim.timeline import IKSegment, Timeline, ViewDependentSegment

if TYPE_CHECKING:   # the workspace imports this module
    from vdanim.project.workspace import Project

__all__ = ["camera_path", "timeline"]


def camera_path(project: Project, preset: str | None = None, *,
                image_size: Sequence[int] | None = None,
                duration: float | None = None, shot: bool = False) -> cp.CameraPath:
    """The camera path of the project's ``camera_path`` (or of ``preset`` with its
    defaults), aimed at the root's rest position unless a target is given. shot: the path
    the timeline is seen through — its own ``timeline.camera_path`` when it has one."""
    spec = dict(project.camera_path_spec or DEFAULT_PATH)
    if shot and preset is None and project.timeline_spec is not None \
            and project.timeline_spec.get("camera_path") is not None:
        spec = dict(project.timeline_spec["camera_path"])
    if preset is not None:
        if preset not in PRESETS:
            raise ProjectError(f"unknown camera preset {preset!r}; choose one of "
                               + ", ".join(PRESETS))
        spec = {"preset": preset}
    size = tuple(int(v) for v in (image_size or project.render["size"]))
    root = project.character().skeleton.rest_positions[0]

    def target(v: Any) -> np.ndarray:
        return root.copy() if v is None or v == "root" else np.asarray(v, float)

    if "keys" in spec:
        if duration is not None:
            raise ProjectError("a duration applies to preset camera paths; the project's "
                               "camera_path is keyframed (its key times set the timing): "
                               "edit them, or pass a preset")
        keys = [cp.CameraKey(k["time"], k["eye"], target(k.get("target")),
                             k.get("fov_deg"), k.get("scale"),
                             k.get("up", [0.0, 1.0, 0.0])) for k in spec["keys"]]
        return cp.KeyframedPath(keys, interpolation=spec.get("interpolation", "smooth"),
                                image_size=size, model=spec.get("model"))
    kind = spec.pop("preset")
    tgt = target(spec.pop("target", None))
    if duration is not None:
        spec["duration"] = float(duration)
    if spec.get("scale") is not None:
        spec.setdefault("model", "orthographic")
        spec["fov_deg"] = None
    elif "model" not in spec or spec["model"] == "projective":
        spec.setdefault("fov_deg", 40.0)
    return getattr(cp, kind)(tgt, image_size=size, **spec)


def timeline(project: Project, built: BuildResult, path: cp.CameraPath, *,
             default: bool = False) -> Timeline:
    """The timeline of the project's ``timeline`` (or, when there is none or ``default``,
    one view-dependent segment over the whole camera path with the view sphere's models,
    :attr:`BuildResult.sphere_models`)."""
    ch = project.rig()
    vs = project.view_sphere
    by_name = built.models
    if project.timeline_spec is None or default:
        segs: list[Any] = [ViewDependentSegment(path.start, path.end,
                                                [(path.start,
                                                  list(built.sphere_models.values()))],
                                                vs["sharpness"], sharpening=vs["sharpening"])]
        return Timeline(ch, segs, path, mode=vs["mode"])
    spec = project.timeline_spec
    segs = []
    for seg in spec["segments"]:
        if seg["kind"] == "view_dependent":
            kfs = seg.get("keyframes") or [{"time": seg["start"],
                                            "sketches": list(built.sphere_models)}]
            segs.append(ViewDependentSegment(
                seg["start"], seg["end"],
                [(kf["time"], [_model_named(by_name, n) for n in kf["sketches"]])
                 for kf in kfs], seg.get("sharpness", vs["sharpness"]),
                sharpening=vs["sharpening"]))
        else:
            keys = []
            for k in seg["keys"]:
                if k.get("sketch") is not None:
                    p = _model_named(by_name, k["sketch"]).pose
                elif k.get("pose") is not None:
                    p = pose_from_dict(k["pose"])
                else:
                    p = Pose.rest(ch.skeleton)
                keys.append(PoseKey(k["time"], p))
            segs.append(IKSegment(seg["start"], seg["end"], PoseTrack(keys)))
    try:
        return Timeline(ch, segs, path, mode=spec.get("mode", vs["mode"]),
                        fade=spec.get("fade"))
    except VdanimError as exc:
        raise add_context(exc, "timeline: ") from None


def _model_named(by_name: Mapping[str, ViewDependentModel], name: str) -> ViewDependentModel:
    if name not in by_name:
        raise ProjectError(f"the timeline uses sketch {name!r}, which was not built; run "
                           "`vdanim build` on every sketch the timeline names")
    return by_name[name]
