"""The editor's operations on one sketch: marks (set, delete, import), options, the camera
(recover, hand correction), the pose (Algorithm 1 for one chain or all, a joint dragged in
3D by IK) and the deformation (a mesh point dragged with a brush, Algorithm 2).

Each operation has a *preview* (run on the session's warm state, nothing saved: what a drag
shows while the mouse moves) and a *commit* (an edit through :meth:`Session.edit`, saved under
the project's write lock and undoable). The solving is the stage engine's and the posing
package's; nothing here computes geometry of its own.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vdanim.camera import Camera
from vdanim.camera.adjust import adjust_camera
from vdanim.editor.session import VIEW_DIRECTIONS, Session, replace_sketch, sketch_of
from vdanim.errors import InputError
from vdanim.pose import Pose
from vdanim.posing import pose_chain, tweak_joint
from vdanim.project import MarksUpdate, ProjectError, read_marks_file
from vdanim.project.pipeline import outline_digest, sketch_outline
from vdanim.project.schema import PointSpec, point_to_json
from vdanim.stages import camera_stage, deformation_stage

__all__ = ["MARK_KINDS", "set_marks", "set_options", "drag_preview", "recover", "set_view",
           "camera_preview", "camera_commit", "camera_reset", "solve_pose", "joint_preview",
           "joint_commit", "pose_reset", "brush_marks", "deform_preview", "deform_commit",
           "import_marks", "pick_alternative", "MAX_BRUSH_POINTS"]

MARK_KINDS = ("rigid", "joint", "point")
#: the most mesh points one brush drag turns into point marks
MAX_BRUSH_POINTS = 12


def _point_key(p: PointSpec) -> str:
    return repr(point_to_json(p))


# -- marks -----------------------------------------------------------------------------------
def set_marks(session: Session, name: str, put: Sequence[tuple[str, Any, tuple[float, float]]],
              delete: Sequence[tuple[str, Any]], label: str) -> None:
    """Put marks (``(kind, name or point, (x, y))``) and delete marks (``(kind, name or
    point)``) on sketch ``name``, in one undoable edit. Moving a joint mark clears a hand-set
    pose (the marks pose the skeleton again)."""
    def change(proj: Any) -> None:
        s = proj.sketch(name)
        rigid, joints = dict(s.rigid_marks), dict(s.joint_marks)
        points = list(s.point_marks)
        for kind, key in delete:
            table = {"rigid": rigid, "joint": joints}.get(kind)
            if table is not None:
                if key not in table:
                    raise ProjectError(f"sketch {name!r} has no {kind} mark {key!r} to delete")
                del table[key]
            else:
                k = _point_key(key)
                kept = [pm for pm in points if _point_key(pm[0]) != k]
                if len(kept) == len(points):
                    raise ProjectError(f"sketch {name!r} has no point mark {point_to_json(key)}"
                                       " to delete")
                points = kept
        for kind, key, xy in put:
            if kind == "rigid":
                rigid[key] = xy
            elif kind == "joint":
                joints[key] = xy
            else:
                k = _point_key(key)
                points = [pm for pm in points if _point_key(pm[0]) != k] + [(key, xy)]
        pose_moved = s.pose is not None and any(k == "joint" for k, _, _ in put)
        replace_sketch(proj, name, rigid_marks=rigid, joint_marks=joints, point_marks=points,
                       **({"pose": None} if pose_moved else {}))
    session.edit(label, change)


def set_options(session: Session, name: str, options: Mapping[str, Any]) -> None:
    """Change a sketch's options (camera model, robust fit, threshold, refine_camera, decay,
    chains, and the view hint where the schema has it), checked, in one undoable edit."""
    changes = dict(options)
    if "view" in changes:
        view = changes.pop("view")
        if session.hint_field is None:
            raise InputError("this vdanim's sketches have no view hint field; set the guess "
                             "view with /view instead")
        changes[session.hint_field] = view

    def change(proj: Any) -> None:
        s = proj.sketch(name)
        kw = dict(changes)
        if kw.get("camera_model", s.camera_model) != "orthographic":
            kw["scale"] = None        # only the orthographic model is given its scale
        if kw.get("robust") is False:
            kw["threshold"] = None    # the threshold is the robust fit's
        replace_sketch(proj, name, **kw)
    session.edit("sketch options", change)


def set_view(session: Session, name: str, view: str) -> None:
    """The sketch's guess view (where unplaced marks start): saved as the view hint when the
    schema has one, else kept by the session."""
    if view not in VIEW_DIRECTIONS:
        raise InputError(f"unknown view {view!r}; choose one of {', '.join(VIEW_DIRECTIONS)}")
    session.sketch_spec(name)
    if session.hint_field is not None:
        set_options(session, name, {"view": view})
        return
    with session.lock:
        session.views[name] = view
        session.forget(name)


def import_marks(session: Session, name: str, filename: str, content: str,
                 replace_all: bool) -> MarksUpdate:
    """Marks from the text of a marks file (``filename`` ends in .json or .csv: every format
    ``vdanim mark`` reads), merged into (or replacing) the sketch's, in one undoable edit."""
    suffix = Path(filename).suffix.lower()
    if suffix not in (".json", ".csv"):
        raise InputError(f"a marks file must be .json or .csv, got {filename!r}")
    fd, tmp = tempfile.mkstemp(suffix=suffix, prefix="vdanim-marks-")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(content)
        try:
            update = read_marks_file(tmp)
        except ProjectError as exc:
            raise ProjectError(str(exc).replace(tmp, filename)) from None
    finally:
        os.unlink(tmp)
    session.edit(f"import {Path(filename).name}",
                 lambda proj: proj.set_marks(name, update, replace_all=replace_all,
                                             source=filename))
    return update


def _deform_sketch(session: Session, spec: Any, **changes: Any) -> Any:
    """The stage engine's Sketch for the deformation stage with ``changes``: a silhouette
    sketch gets its drawn figure (:func:`vdanim.project.pipeline.sketch_outline`, as the
    project's own deformation stage does), kept per sketch while its image and mask file
    are unchanged."""
    sk = sketch_of(spec, **changes)
    if getattr(spec, "silhouette", False):
        proj = session.project
        key = ("outline", spec.name, outline_digest(proj, spec))
        outline = session.cache.get(key)
        if outline is None:
            outline = session.cache[key] = sketch_outline(proj, spec).outline
        sk = sk.with_options(outline=outline)
    return sk


# -- drags (previews: nothing saved) -------------------------------------------------------
def drag_preview(session: Session, name: str, kind: str, key: Any,
                 xy: tuple[float, float]) -> dict[str, Any]:
    """What the sketch looks like while a mark is dragged to ``xy``, nothing saved: a joint
    mark poses its chain by Algorithm 1 from the current pose (:func:`vdanim.posing.pose_chain`);
    a rigid mark recovers the camera again (:func:`vdanim.stages.camera_stage`); a point mark
    deforms the mesh again (:func:`vdanim.stages.deformation_stage`). Returns ``camera``,
    ``pose``, ``deformation`` and ``residuals`` ({mark: px})."""
    res = session.results(name)
    proj = session.project
    rig = proj.rig()
    spec = res.spec
    out: dict[str, Any] = {"camera": res.view_camera, "pose": res.pose,
                           "deformation": res.deformation, "residuals": {}}
    if kind == "joint":
        if res.camera is None:
            raise InputError(f"sketch {name!r} has no camera yet: place its rigid marks first")
        plan = res.plan if key in res.plan else session.chain_plan(proj, spec, key)
        chain = plan.get(key)
        if chain is None:
            raise InputError(f"joint {key!r} is posed by no chain (it is the root, or fixed by "
                             "the camera's marks)")
        marks = {**spec.joint_marks, key: xy}
        r = pose_chain(rig.character, res.camera, marks, list(chain), pose=res.pose)
        out.update(pose=r.pose, residuals=dict(r.residuals))
    elif kind == "rigid":
        sk = sketch_of(spec, rigid_marks={**spec.rigid_marks, key: xy})
        r = camera_stage(rig.character, sk)
        out.update(camera=r.value, residuals=dict(r.residuals))
    else:
        if res.camera is None:
            raise InputError(f"sketch {name!r} has no camera yet: place its rigid marks first")
        k = _point_key(key)
        pts = [pm for pm in spec.point_marks if _point_key(pm[0]) != k] + [(key, xy)]
        r = deformation_stage(rig, _deform_sketch(session, spec, point_marks=pts), res.camera,
                              res.pose)
        out.update(deformation=r.value, residuals=dict(r.residuals))
    return out


# -- the camera ----------------------------------------------------------------------------
def recover(session: Session, name: str) -> None:
    """Recover the sketch's camera from its rigid marks again: a hand-set camera is dropped
    (undoably) and the stage recomputed."""
    spec = session.sketch_spec(name)
    if spec.camera is not None:
        session.edit("recover the camera", lambda proj: replace_sketch(proj, name, camera=None))
    session.project.camera(name, recompute=True)
    session.forget(name)


def camera_preview(session: Session, name: str, yaw: float, pitch: float, dolly: float,
                   zoom: float) -> Camera:
    """The sketch's camera corrected by hand (orbit ``yaw``/``pitch`` degrees about the root,
    ``dolly`` and ``zoom`` factors; :func:`vdanim.camera.adjust.adjust_camera`), not saved."""
    res = session.results(name)
    if res.camera is None:
        raise InputError(f"sketch {name!r} has no camera to correct yet: recover one first")
    root = res.pose.root if res.pose is not None else \
        session.project.character().skeleton.rest_positions[0]
    base = res.spec.hand_camera() or res.camera
    return adjust_camera(base, root, yaw=yaw, pitch=pitch, dolly=dolly, zoom=zoom)


def pick_alternative(session: Session, name: str, index: int) -> list[float]:
    """Choose the camera stage's mirror view ``index`` (its report's ``alternatives``, best
    first): its viewpoint becomes the sketch's view hint, so the recovery itself takes that
    view from now on — and keeps following the marks (:func:`vdanim.camera.recover`'s
    ``view=``, "pass view= to choose"). Returns the viewpoint."""
    if session.hint_field is None:
        raise InputError("this vdanim's sketches have no view hint field: a mirror view "
                         "cannot be chosen")
    res = session.results(name)
    rep = res.camera_report
    alts = [] if rep is None else list(rep.info.get("alternatives") or [])
    if not alts:
        raise InputError(f"sketch {name!r}'s camera has no mirror views to choose from "
                         "(recover it first; only marks that leave the view ambiguous have "
                         "them)")
    if not 0 <= index < len(alts):
        raise InputError(f"sketch {name!r}'s camera has {len(alts)} mirror view(s): choose an "
                         f"index 0–{len(alts) - 1}, got {index}")
    v = np.asarray(alts[index]["viewpoint"], dtype=float)
    view = (v / np.linalg.norm(v)).tolist()
    session.edit(f"mirror view {alts[index]['viewpoint_words']}",
                 lambda proj: replace_sketch(proj, name, camera=None, view=view))
    session.forget(name)
    return view


def camera_commit(session: Session, name: str, camera: Camera) -> None:
    """Keep ``camera`` as the sketch's hand-set camera (undoable)."""
    d = camera.to_dict()
    session.edit("correct the camera", lambda proj: replace_sketch(proj, name, camera=d))


def camera_reset(session: Session, name: str) -> None:
    """Drop the sketch's hand-set camera (the recovered one is used again)."""
    if session.sketch_spec(name).camera is None:
        raise InputError(f"sketch {name!r} has no hand-set camera")
    session.edit("drop the hand-set camera", lambda proj: replace_sketch(proj, name, camera=None))


# -- the pose --------------------------------------------------------------------------------
def solve_pose(session: Session, name: str, chain: Sequence[str] | None) -> None:
    """Algorithm 1 for all the sketch's chains (``chain`` None: the pose stage on its marks;
    a hand-set pose is dropped) or for one chain from the current pose (kept as the sketch's
    hand-set pose)."""
    res = session.results(name)
    if chain is None:
        if res.spec.pose is not None:
            session.edit("pose from the marks",
                         lambda proj: replace_sketch(proj, name, pose=None))
        session.project.pose(name, recompute=True)
        session.forget(name)
        return
    if res.camera is None:
        raise InputError(f"sketch {name!r} has no camera yet: place its rigid marks first")
    ch = session.project.character()
    r = pose_chain(ch, res.camera, dict(res.spec.joint_marks), list(chain), pose=res.pose)
    d = r.pose.to_dict()
    session.edit(f"pose the chain {' → '.join(chain)}",
                 lambda proj: replace_sketch(proj, name, pose=d))


def joint_preview(session: Session, name: str, joint: str, target: Sequence[float],
                  chain: Sequence[str] | None = None) -> Pose:
    """The pose with ``joint`` dragged to world point ``target`` (3,) metres by IK
    (:func:`vdanim.posing.tweak_joint`, from the current pose), not saved."""
    res = session.results(name)
    ch = session.project.character()
    return tweak_joint(ch, res.pose, joint, np.asarray(target, float),
                       chain=None if chain is None else list(chain)).pose


def joint_commit(session: Session, name: str, pose: Pose, joint: str) -> None:
    """Keep ``pose`` as the sketch's hand-set pose (undoable)."""
    d = pose.to_dict()
    session.edit(f"drag {joint}", lambda proj: replace_sketch(proj, name, pose=d))


def pose_reset(session: Session, name: str) -> None:
    """Drop the sketch's hand-set pose: Algorithm 1 poses the skeleton from its marks again."""
    if session.sketch_spec(name).pose is None:
        raise InputError(f"sketch {name!r} has no hand-set pose")
    session.edit("drop the hand-set pose", lambda proj: replace_sketch(proj, name, pose=None))


# -- the deformation: a brush drag ----------------------------------------------------------
def brush_marks(session: Session, name: str, anchor: tuple[int, tuple[float, float, float]],
                radius: float, to_xy: tuple[float, float]
                ) -> list[tuple[PointSpec, tuple[float, float]]]:
    """The point marks of a brush drag: the picked surface point ``anchor`` (face,
    barycentric) dragged to pixel ``to_xy``, and the mesh vertices within ``radius`` metres of
    it (on the current mesh; the nearest :data:`MAX_BRUSH_POINTS`) moved by the same pixel
    offset — the group the brush holds."""
    res = session.results(name)
    if res.camera is None:
        raise InputError(f"sketch {name!r} has no camera yet: place its rigid marks first")
    rig = session.project.rig()
    faces = rig.faces
    face, bary = anchor
    if not 0 <= face < len(faces):
        raise InputError(f"anchor face {face} out of range 0..{len(faces) - 1}")
    mesh = rig.deformed_vertices(res.pose, res.deformation)
    A = np.asarray(bary, float) @ mesh[faces[face]]
    a_px = res.camera.project(A)
    delta = np.asarray(to_xy, float) - a_px
    marks: list[tuple[PointSpec, tuple[float, float]]] = [
        ((int(face), tuple(float(b) for b in bary)), (float(to_xy[0]), float(to_xy[1])))]
    if radius > 0:
        d = np.linalg.norm(mesh - A, axis=1)
        near = np.flatnonzero(d <= radius)
        near = near[np.argsort(d[near])][:MAX_BRUSH_POINTS - 1]
        near = [int(v) for v in near if int(v) not in faces[face]]
        px = res.camera.project(mesh[near]) + delta if near else np.zeros((0, 2))
        marks += [(v, (float(p[0]), float(p[1]))) for v, p in zip(near, px, strict=True)]
    return marks


def deform_preview(session: Session, name: str,
                   marks: Sequence[tuple[PointSpec, tuple[float, float]]]) -> Any:
    """The key deformation with the brush's point marks added (Algorithm 2,
    :func:`vdanim.stages.deformation_stage`), not saved: its StageResult."""
    res = session.results(name)
    rig = session.project.rig()
    keys = {_point_key(p) for p, _ in marks}
    pts = [pm for pm in res.spec.point_marks if _point_key(pm[0]) not in keys] + list(marks)
    return deformation_stage(rig, _deform_sketch(session, res.spec, point_marks=pts),
                             res.camera, res.pose)


def deform_commit(session: Session, name: str,
                  marks: Sequence[tuple[PointSpec, tuple[float, float]]]) -> None:
    """Add the brush's point marks to the sketch (undoable); its deformation follows."""
    set_marks(session, name, [("point", p, xy) for p, xy in marks], [],
              f"deform ({len(marks)} mesh points)")

