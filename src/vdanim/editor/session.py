"""The editor's server-side session: the open project, every edit made through
:func:`vdanim.project.edit_project` (read afresh under the write lock, changed, checked,
saved) with its undo record, and what a drag needs kept warm — the rig, each sketch's camera,
pose and key deformation, the chain plan — so that a drag is one Algorithm 1 solve for one
chain and no file is read.

Nothing here is geometry: the stages are the stage engine's (:mod:`vdanim.stages`) through
the project's cache (:mod:`vdanim.project.pipeline`), the drags call :mod:`vdanim.posing`,
:mod:`vdanim.deform` and :mod:`vdanim.camera.adjust`.
"""

from __future__ import annotations

import json
import os
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from vdanim.camera import Camera
from vdanim.deform import KeyDeformation
from vdanim.editor.history import (
    Entry,
    History,
    apply_parts,
    check_unchanged,
    diff_parts,
    parts_of,
)
from vdanim.errors import InputError, VdanimError
from vdanim.pose import Pose
from vdanim.posing import decompose_chains
from vdanim.project import Project, ProjectError, edit_project, load_project
from vdanim.project.checks import check_marks
from vdanim.project.pipeline import StageReport, run_pose
from vdanim.project.schema import PROJECT_FILE, SketchSpec
from vdanim.sketch import Sketch

__all__ = ["Session", "SketchResults", "VIEW_DIRECTIONS", "guess_camera", "view_hint_field"]

#: the editor's guess views for marks not placed yet: from the character toward the camera
#: (the mannequin's convention: +z front, +x its left, +y up)
VIEW_DIRECTIONS: Mapping[str, tuple[float, float, float]] = {
    "front": (0.0, 0.0, 1.0), "back": (0.0, 0.0, -1.0), "left": (1.0, 0.0, 0.0),
    "right": (-1.0, 0.0, 0.0), "top": (0.0, 1.0, 0.0), "bottom": (0.0, -1.0, 0.0)}


def view_hint_field() -> str | None:
    """The name of the sketch's view-hint field when this vdanim's :class:`Sketch` and
    project schema have one (issue 10: ``view``), else None — then the editor keeps its guess
    view in the session only and sends no ``view`` to the project."""
    names = {f.name for f in fields(Sketch)}
    for candidate in ("view", "view_hint"):
        if candidate in names and candidate in SketchSpec.FIELDS:
            return candidate
    return None


def guess_camera(character: Any, size: tuple[int, int],
                 view: str | Sequence[float] = "front") -> Camera:
    """A weak-perspective camera that shows the whole rest character from ``view`` (a name of
    :data:`VIEW_DIRECTIONS` or a viewpoint [x, y, z]), centred, 80 % of the sketch's smaller
    side tall: where the joints' marks start before any camera is recovered."""
    if isinstance(view, str):
        if view not in VIEW_DIRECTIONS:
            raise InputError(f"unknown view {view!r}; choose one of "
                             f"{', '.join(VIEW_DIRECTIONS)}")
        d = np.array(VIEW_DIRECTIONS[view])
    else:
        d = np.asarray(view, dtype=float)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-9:
            raise InputError(f"a viewpoint must be 3 finite numbers, not all 0, got {view!r}")
        d = d / np.linalg.norm(d)
    R = character.skeleton.rest_positions
    V = character.vertices
    lo, hi = np.minimum(V.min(0), R.min(0)), np.maximum(V.max(0), R.max(0))
    centre = (lo + hi) / 2
    up = (0.0, 1.0, 0.0)
    if abs(d[1]) > 0.99:    # looking down (top) or up (bottom): the character's front is up
        up = (0.0, 0.0, -1.0) if d[1] > 0 else (0.0, 0.0, 1.0)
    extent = float(np.max(hi - lo))
    scale = 0.8 * min(size) / max(extent, 1e-6)
    return Camera.affine_look_at(d, centre, up, scale, size, model="weak_perspective")


@dataclass
class SketchResults:
    """One sketch's stages as the editor shows them: each value with its report, or the
    message of the error that stopped it. camera: the camera the sketch uses (the pose
    stage's refined one with ``refine_camera``); guess: the camera of the guess view, when
    no camera could be recovered yet. plan: {effector: chain} of Algorithm 1's chains."""

    spec: SketchSpec
    camera: Camera | None = None
    camera_report: StageReport | None = None
    camera_error: str | None = None
    guess: Camera | None = None
    pose: Pose | None = None
    pose_report: StageReport | None = None
    pose_error: str | None = None
    deformation: KeyDeformation | None = None
    deformation_report: StageReport | None = None
    deformation_error: str | None = None
    plan: dict[str, tuple[str, ...]] = field(default_factory=dict)

    @property
    def view_camera(self) -> Camera:
        """The camera to draw through: the sketch's, else the guess."""
        cam = self.camera if self.camera is not None else self.guess
        assert cam is not None
        return cam


def _stamp(path: Path) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_mtime_ns, st.st_size


class Session:
    """One editor server's view of one project folder (thread-safe)."""

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = Path(folder)
        self.lock = threading.RLock()
        self.history = History()
        self._project = load_project(self.folder)
        self._stamp = _stamp(self.folder / PROJECT_FILE)
        self._results: dict[str, tuple[str, SketchResults]] = {}
        self.views: dict[str, str] = {}      # guess view per sketch (without a view field)
        self.hint_field = view_hint_field()
        self.generation = 0                  # bumped by every change of project.json
        self.cache: dict[str, Any] = {}      # derived data of other modules (the shot)

    # -- the project -----------------------------------------------------------------------
    @property
    def project(self) -> Project:
        """The project, read again when ``project.json`` changed on disk (a vdanim command,
        another editor) — its character and rig kept when the character did not change."""
        with self.lock:
            now = _stamp(self.folder / PROJECT_FILE)
            if now != self._stamp:
                fresh = load_project(self.folder)
                fresh.share_character(self._project)
                self._project, self._stamp = fresh, now
                self.generation += 1
            return self._project

    def edit(self, label: str, change: Callable[[Project], Any]) -> Any:
        """Run ``change(project)`` on the project read afresh under its write lock and save
        it (checked; nothing is saved when ``change`` raises or the result would not load);
        the parts it changed are recorded for undo. Returns what ``change`` returned."""
        with self.lock:
            with edit_project(self.folder, like=self.project) as proj:
                before = parts_of(proj)
                result = change(proj)
                after = parts_of(proj)
            self._adopt(proj)
            self.history.push(Entry(label, diff_parts(before, after)))
            return result

    def _adopt(self, proj: Project) -> None:
        proj.share_character(self._project)
        self._project = proj
        self._stamp = _stamp(self.folder / PROJECT_FILE)
        self.generation += 1

    def step(self, which: str) -> str:
        """Undo (``which="undo"``) or redo the last edit; returns its label. Refused
        (:class:`~vdanim.editor.history.ConflictError`) when a part it would write back has
        been changed elsewhere since."""
        with self.lock:
            entry = self.history.peek(which)
            if entry is None:
                raise InputError(f"nothing to {which}")
            with edit_project(self.folder, like=self.project) as proj:
                apply_parts(proj, check_unchanged(proj, entry, which))
            self._adopt(proj)
            self.history.moved(which)
            return entry.label

    # -- one sketch's results ----------------------------------------------------------------
    def sketch_spec(self, name: str) -> SketchSpec:
        """The sketch named ``name`` (:class:`ProjectError` naming the known ones)."""
        return self.project.sketch(name)

    def view_of(self, spec: SketchSpec) -> str | list[float]:
        """The sketch's guess view: its view hint when the schema has one (a named view, or a
        viewpoint [x, y, z] — a mirror view picked among the camera's alternatives), else the
        one the editor was told (front by default)."""
        if self.hint_field is not None:
            v = getattr(spec, self.hint_field, None)
            if isinstance(v, str) and v in VIEW_DIRECTIONS:
                return v
            if isinstance(v, list | tuple) and len(v) == 3:
                return [float(c) for c in v]
        return self.views.get(spec.name, "front")

    def results(self, name: str) -> SketchResults:
        """The sketch's camera, pose and deformation (through the project's cache), each with
        its report or its error; kept until the sketch or the character changes."""
        with self.lock:
            proj = self.project
            spec = proj.sketch(name)
            key = json.dumps([spec.to_dict(), proj.character_spec.to_dict(), self.view_of(spec),
                              self.generation if proj.character_spec.lattice_file else 0],
                             sort_keys=True)
            hit = self._results.get(name)
            if hit is not None and hit[0] == key:
                return hit[1]
            res = self._compute(proj, spec)
            self._results[name] = (key, res)
            return res

    def forget(self, name: str | None = None) -> None:
        """Drop the kept results of one sketch (all with None)."""
        with self.lock:
            if name is None:
                self._results.clear()
            else:
                self._results.pop(name, None)

    def _compute(self, proj: Project, spec: SketchSpec) -> SketchResults:
        res = SketchResults(spec)
        ch = proj.character()
        try:
            _, res.camera_report = proj.camera(spec.name)
        except VdanimError as exc:
            res.camera_error = str(exc)
        if res.camera_report is not None:
            try:
                res.pose, res.pose_report, res.camera = run_pose(proj, spec.name)
            except VdanimError as exc:
                res.pose_error = str(exc)
                res.camera, _ = proj.camera(spec.name)
        if res.camera is None:
            res.guess = guess_camera(ch, spec.size, self.view_of(spec))
        if res.pose is None:
            res.pose = Pose.rest(ch.skeleton)
        if spec.point_marks and res.pose_report is not None:
            try:
                res.deformation, res.deformation_report = proj.deformation(spec.name)
            except VdanimError as exc:
                res.deformation_error = str(exc)
        res.plan = self.chain_plan(proj, spec)
        return res

    @staticmethod
    def chain_plan(proj: Project, spec: SketchSpec, extra: str | None = None
                   ) -> dict[str, tuple[str, ...]]:
        """{effector joint: chain} the sketch's joints are posed by: its explicit chains, or
        the decomposition of its marked joints (rigid joints counted as marked, as
        :func:`vdanim.posing.pose_to_sketch` does), with ``extra`` marked too."""
        sk = proj.character().skeleton
        if spec.chains:
            return {c[-1]: tuple(c) for c in spec.chains}
        names = set(sk.names)
        marked = [n for n in [*spec.joint_marks, *spec.rigid_marks, *([extra] if extra else [])]
                  if n in names]
        if not marked:
            return {}
        plan = decompose_chains(sk, list(dict.fromkeys(marked)))
        return {c[-1]: tuple(c) for c in plan.chains}


# -- edits of a sketch's spec (checked as `vdanim mark` checks them) ---------------------------
def replace_sketch(proj: Project, name: str, source: str = "editor", **changes: Any
                   ) -> SketchSpec:
    """Replace fields of sketch ``name`` in ``proj`` (a project opened for editing), checked
    against the character (:func:`vdanim.project.checks.check_marks`) and the schema before
    anything changes."""
    s = proj.sketch(name)
    new = replace(s, **changes)
    d = new.to_dict()
    SketchSpec.from_dict(json.loads(json.dumps(d)), f"sketch {name!r}", source)  # the schema
    check_marks(proj.character(), new, source)
    proj.sketches[proj.sketches.index(s)] = new
    return new


def sketch_of(spec: SketchSpec, **changes: Any) -> Sketch:
    """The stage engine's :class:`Sketch` of ``spec`` with some of its marks changed (a drag
    that is not saved)."""
    s = spec.sketch()
    return s.with_options(**changes) if changes else s


def require_sketch(proj: Project, name: Any) -> SketchSpec:
    """The sketch ``name`` (a string) or :class:`ProjectError`."""
    if not isinstance(name, str):
        raise InputError(f"a sketch name must be a string, got {type(name).__name__}")
    return proj.sketch(name)


def as_spec_dict(value: Mapping[str, Any]) -> dict[str, Any]:
    """A JSON copy (plain dicts and lists)."""
    return json.loads(json.dumps(value))


def not_found(name: str, known: list[str], what: str) -> ProjectError:
    return ProjectError(f"no {what} named {name!r} (known: {', '.join(known) or 'none'})")
