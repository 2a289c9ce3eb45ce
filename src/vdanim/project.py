"""The project folder: ``project.json`` (versioned schema), the character asset, the sketches
and their marks, and a cache of derived results that can always be rebuilt.

Layout::

    my_project/
      project.json          the schema below; the only file a user edits by hand
      character/            the character asset, copied in by ``vdanim new`` (or "mannequin")
      sketches/             the sketch images (PNG/JPEG)
      cache/<sketch>/       camera-<key>.json, pose-<key>.json, deformation-<key>.npz

``project.json`` (schema 1; every field but ``format``, ``schema`` and ``character.source``
is optional and has the default shown)::

    {
      "format": "vdanim-project", "schema": 1, "name": "my_project",
      "character": {
        "source": "mannequin",                 # or a path relative to the folder (.glb, .obj …)
        "skeleton": null,                      # skeleton JSON for an OBJ/PLY mesh
        "surface_points": {"nose": {"face": 812, "barycentric": [0.2, 0.3, 0.5]}},
        "lattice": {"resolution": 16}          # options of vdanim.lattice.build_lattice:
                                               #   resolution, cell_size, dilation, fill,
                                               #   cell_bones, smoothing, max_influences,
                                               #   weights, separate, refine_error,
                                               #   max_cells, refine_boundaries,
                                               #   split_unrelated
      },
      "sketches": [{
        "name": "front", "image": "sketches/front.png", "size": [512, 512],
        "camera_model": "projective",          # projective | affine | weak_perspective |
        "scale": null,                         #   orthographic (needs scale, px per metre)
        "robust": false,                       # RANSAC camera fit (rejects mis-clicks)
        "refine_camera": false,                # refine camera and pose together on every
                                               #   mark (the pose stage; see below)
        "rigid_marks": {"Pelvis": [256.0, 300.5]},   # camera (paper §4.2), pixels
        "joint_marks": {"L_Wrist": [100.0, 80.0]},   # posing (Algorithm 1)
        "point_marks": [{"point": 1234, "xy": [90.0, 400.0]}],  # Algorithm 2; point is a
                                               #   vertex index, a surface point name or
                                               #   {"face": f, "barycentric": [b0, b1, b2]}
        "chains": null,                        # [[joint, …], …] or null (decomposed)
        "decay": null,                         # null | true | radius in metres
        "camera": null,                        # a hand-corrected camera (Camera.to_dict)
        "pose": null                           # a hand-corrected pose (Pose.to_dict)
      }],
      "view_sphere": {"sharpness": 1.0, "sharpening": "angular", "mode": "vertex"},
                                               # vdanim.viewsphere.ViewSphere's options
      "camera_path": {"preset": "orbit", "radius": 4.0, "elevation_deg": 15.0,
                      "duration": 4.0, "fov_deg": 40.0},   # or {"keys": [...]} (see below)
      "timeline": null,                        # null: one view-dependent segment, all sketches
      "render": {"size": [640, 640], "fps": 24, "style": "toon"}
    }

``refine_camera``: the pose stage starts from the camera stage's camera (fitted to the
rigid marks alone) and refines camera and pose together on every mark
(:func:`vdanim.posing.fit_camera_and_pose`); the refined camera is the sketch's camera from
then on (deformation, model, key viewpoint, sheet). A close projective camera fitted to a
torso alone trades focal length against distance; the limbs' marks settle it. A
hand-corrected ``camera`` or ``pose`` turns the joint fit off for that sketch, as does a
sketch without joint marks.

Pixels are those of the sketch image (x right, y down, origin top-left), with its ``size``.
Loading validates every field and names the one at fault (``sketches[2].size``); a project
written with a newer schema is refused with a message saying so. Saves are atomic (temp file
+ rename, :mod:`vdanim.io.atomic`): an interrupted save leaves the previous ``project.json``.

Cache. Each stage's result is stored under ``cache/<sketch>/`` in a file named by a hash of
everything it depends on (vdanim's version, the character's geometry, skeleton, surface points
and lattice settings — the lattice format version and every build option, defaults included —
the sketch's marks and options, and the key of the stage before), so an
edit anywhere upstream makes it miss and the stage runs again; stale files are removed when a
new result is stored. Deleting ``cache/`` is always safe.
"""

from __future__ import annotations

import csv
import difflib
import hashlib
import io
import json
import math
import os
import re
import shutil
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from vdanim import __version__
from vdanim.errors import InputError, VdanimError
from vdanim.io.atomic import atomic_write_bytes, atomic_write_text

__all__ = [
    "SCHEMA_VERSION",
    "PROJECT_FILE",
    "ProjectError",
    "Project",
    "SketchSpec",
    "CharacterSpec",
    "StageReport",
    "BuildResult",
    "MarksUpdate",
    "create_project",
    "load_project",
    "read_marks_file",
    "image_size",
]

FORMAT = "vdanim-project"
#: the schema this vdanim writes and the newest it reads
SCHEMA_VERSION = 1
PROJECT_FILE = "project.json"
CACHE_DIR = "cache"
SKETCH_DIR = "sketches"
CHARACTER_DIR = "character"
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
CAMERA_MODELS = ("projective", "affine", "weak_perspective", "orthographic")
#: the options of :func:`vdanim.lattice.build_lattice` a project may set (character.lattice)
LATTICE_OPTIONS = ("resolution", "cell_size", "dilation", "fill", "cell_bones", "smoothing",
                   "max_influences", "weights", "separate", "refine_error", "max_cells",
                   "refine_boundaries", "split_unrelated")
LATTICE_WEIGHTS = ("auto", "skin", "cells")
LATTICE_SEPARATE = ("auto", "none", "skin", "limbs")   # "auto", "none" + lattice_skin's modes
PRESETS = ("orbit", "freeze_frame", "crane")
STYLES = ("toon", "plain")
BLEND_MODES = ("vertex", "layered")
SHARPENINGS = ("angular", "power")
DEFAULT_RENDER = {"size": [640, 640], "fps": 24.0, "style": "toon"}
DEFAULT_PATH = {"preset": "orbit", "radius": 4.0, "elevation_deg": 15.0, "duration": 4.0,
                "fov_deg": 40.0}
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


class ProjectError(InputError):
    """The project folder or its ``project.json`` is wrong; the message names the file and
    the field, and says what to do."""


# ------------------------------------------------------------------------------------------
# validation helpers: every error names the field as a path, e.g. sketches[2].rigid_marks
# ------------------------------------------------------------------------------------------
class _Fields:
    """Typed reads from one JSON object at ``where`` (a field path), naming what is wrong."""

    def __init__(self, data: Any, where: str, file: str, allowed: Sequence[str]) -> None:
        self.file, self.where = file, where
        if not isinstance(data, Mapping):
            self.fail(f"{where or 'the file'} must be a JSON object, got {_kind(data)}")
        self.data = data
        unknown = [k for k in data if k not in allowed]
        if unknown:
            k = unknown[0]
            near = difflib.get_close_matches(str(k), allowed, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else \
                f"; known fields: {', '.join(allowed)}"
            self.fail(f"{self.path(k)} is not a known field{hint}")

    def path(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else str(key)

    def fail(self, msg: str) -> None:
        raise ProjectError(f"{self.file}: {msg}")

    def has(self, key: str) -> bool:
        return key in self.data and self.data[key] is not None

    def raw(self, key: str, default: Any = None, *, required: bool = False) -> Any:
        if key not in self.data or (required and self.data[key] is None):
            if required:
                self.fail(f"{self.path(key)} is missing")
            return default
        return self.data[key]

    def str_(self, key: str, default: str | None = None, *, required: bool = False,
             choices: Sequence[str] | None = None) -> str | None:
        v = self.raw(key, default, required=required)
        if v is None:
            return None
        if not isinstance(v, str):
            self.fail(f"{self.path(key)} must be a string, got {_kind(v)}")
        if choices is not None and v not in choices:
            self.fail(f"{self.path(key)} is {v!r}; choose one of {', '.join(choices)}")
        return v

    def num(self, key: str, default: float | None = None, *, required: bool = False,
            positive: bool = False) -> float | None:
        v = self.raw(key, default, required=required)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            self.fail(f"{self.path(key)} must be a finite number, got {_kind(v)}")
        if positive and not v > 0:
            self.fail(f"{self.path(key)} must be positive, got {v}")
        return float(v)

    def bool_(self, key: str, default: bool = False) -> bool:
        v = self.raw(key, default)
        if not isinstance(v, bool):
            self.fail(f"{self.path(key)} must be true or false, got {_kind(v)}")
        return v

    def xy(self, value: Any, where: str) -> tuple[float, float]:
        if (not isinstance(value, list | tuple) or len(value) != 2
                or not all(_is_num(c) for c in value)):
            self.fail(f"{where} must be a pixel position [x, y], got {_short(value)}")
        return float(value[0]), float(value[1])

    def size(self, key: str, *, required: bool = False) -> tuple[int, int] | None:
        v = self.raw(key, None, required=required)
        if v is None:
            return None
        if (not isinstance(v, list | tuple) or len(v) != 2
                or not all(isinstance(c, int) and not isinstance(c, bool) and c > 0 for c in v)):
            self.fail(f"{self.path(key)} must be [width, height] in pixels (positive integers), "
                      f"got {_short(v)}")
        return int(v[0]), int(v[1])


def _is_num(v: Any) -> bool:
    return not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v)


def _kind(v: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean",
            type(None): "null"}.get(type(v), type(v).__name__ if not _is_num(v) else "a number")


def _short(v: Any) -> str:
    s = json.dumps(v) if _jsonable(v) else repr(v)
    return s if len(s) <= 40 else s[:37] + "..."


def _jsonable(v: Any) -> bool:
    try:
        json.dumps(v)
    except (TypeError, ValueError):
        return False
    return True


# ------------------------------------------------------------------------------------------
# the schema as data classes
# ------------------------------------------------------------------------------------------
PointSpec = int | str | tuple[int, tuple[float, float, float]]


def _point_to_json(p: PointSpec) -> Any:
    if isinstance(p, tuple):
        return {"face": int(p[0]), "barycentric": [float(b) for b in p[1]]}
    return p


def _point_from_json(f: _Fields, v: Any, where: str) -> PointSpec:
    if isinstance(v, bool):
        f.fail(f"{where} must be a vertex index, a surface point name or "
               "{\"face\": f, \"barycentric\": [b0, b1, b2]}, got a boolean")
    if isinstance(v, int):
        if v < 0:
            f.fail(f"{where} is a negative vertex index ({v})")
        return int(v)
    if isinstance(v, str):
        return v
    if isinstance(v, Mapping):
        g = _Fields(v, where, f.file, ("face", "barycentric"))
        face = g.raw("face", required=True)
        bary = g.raw("barycentric", required=True)
        if not isinstance(face, int) or isinstance(face, bool) or face < 0:
            f.fail(f"{where}.face must be a face index ≥ 0, got {_short(face)}")
        if not isinstance(bary, list) or len(bary) != 3 or not all(_is_num(b) for b in bary):
            f.fail(f"{where}.barycentric must be three numbers, got {_short(bary)}")
        return int(face), (float(bary[0]), float(bary[1]), float(bary[2]))
    f.fail(f"{where} must be a vertex index, a surface point name or "
           f"{{\"face\": f, \"barycentric\": [b0, b1, b2]}}, got {_kind(v)}")
    raise AssertionError  # unreachable


def _marks_from_json(f: _Fields, key: str) -> dict[str, tuple[float, float]]:
    v = f.raw(key, {}) or {}
    if not isinstance(v, Mapping):
        f.fail(f"{f.path(key)} must be an object {{name: [x, y]}}, got {_kind(v)}")
    return {str(k): f.xy(xy, f"{f.path(key)}[{k!r}]") for k, xy in v.items()}


def _points_from_json(f: _Fields, key: str) -> list[tuple[PointSpec, tuple[float, float]]]:
    v = f.raw(key, []) or []
    if not isinstance(v, list):
        f.fail(f"{f.path(key)} must be a list of {{\"point\": …, \"xy\": [x, y]}}, got {_kind(v)}")
    out = []
    for i, item in enumerate(v):
        where = f"{f.path(key)}[{i}]"
        g = _Fields(item, where, f.file, ("point", "xy"))
        p = _point_from_json(g, g.raw("point", required=True), f"{where}.point")
        out.append((p, g.xy(g.raw("xy", required=True), f"{where}.xy")))
    return out


def _chains_from_json(f: _Fields, key: str) -> list[list[str]] | None:
    v = f.raw(key)
    if v is None:
        return None
    if not isinstance(v, list) or not all(
            isinstance(c, list) and len(c) >= 2 and all(isinstance(j, str) for j in c) for c in v):
        f.fail(f"{f.path(key)} must be a list of chains, each a list of ≥ 2 joint names "
               "(chain root first, marked end effector last)")
    return [list(c) for c in v]


@dataclass
class SketchSpec:
    """One sketch and what was clicked on it (see the module docstring for the fields)."""

    name: str
    size: tuple[int, int]
    image: str | None = None
    camera_model: str = "projective"
    scale: float | None = None
    robust: bool = False
    refine_camera: bool = False
    rigid_marks: dict[str, tuple[float, float]] = field(default_factory=dict)
    joint_marks: dict[str, tuple[float, float]] = field(default_factory=dict)
    point_marks: list[tuple[PointSpec, tuple[float, float]]] = field(default_factory=list)
    chains: list[list[str]] | None = None
    decay: bool | float | None = None
    camera: dict[str, Any] | None = None
    pose: dict[str, Any] | None = None

    FIELDS = ("name", "image", "size", "camera_model", "scale", "robust", "refine_camera",
              "rigid_marks", "joint_marks", "point_marks", "chains", "decay", "camera", "pose")

    @property
    def joint_fit(self) -> bool:
        """Whether the pose stage refines camera and pose together: ``refine_camera`` set,
        joint marks to pose, and neither the camera nor the pose hand-corrected."""
        return (self.refine_camera and bool(self.joint_marks) and self.camera is None
                and self.pose is None)

    def sketch(self) -> Any:
        """The :class:`vdanim.vdd.Sketch` the pipeline runs on (point names resolved by the
        DFFD layer; face/barycentric points as ``(face, (b0, b1, b2))``)."""
        from vdanim.vdd import Sketch

        return Sketch(self.size, dict(self.rigid_marks), dict(self.joint_marks),
                      list(self.point_marks), self.camera_model, self.image, self.scale)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"name": self.name, "image": self.image, "size": list(self.size),
                             "camera_model": self.camera_model}
        if self.scale is not None:
            d["scale"] = self.scale
        if self.robust:
            d["robust"] = True
        if self.refine_camera:
            d["refine_camera"] = True
        d["rigid_marks"] = {k: list(v) for k, v in self.rigid_marks.items()}
        d["joint_marks"] = {k: list(v) for k, v in self.joint_marks.items()}
        d["point_marks"] = [{"point": _point_to_json(p), "xy": list(xy)}
                            for p, xy in self.point_marks]
        for key in ("chains", "decay", "camera", "pose"):
            if getattr(self, key) is not None:
                d[key] = getattr(self, key)
        return d

    @classmethod
    def from_dict(cls, data: Any, where: str, file: str) -> SketchSpec:
        f = _Fields(data, where, file, cls.FIELDS)
        name = f.str_("name", required=True)
        if not _NAME.match(name):
            f.fail(f"{f.path('name')} {name!r} must be letters, digits, '_', '-' or '.' "
                   "(it names files in cache/)")
        model = f.str_("camera_model", "projective", choices=CAMERA_MODELS)
        scale = f.num("scale", positive=True)
        if model == "orthographic" and scale is None:
            f.fail(f"{f.path('scale')} is missing: an orthographic camera needs its scale in "
                   "pixels per metre")
        decay = f.raw("decay")
        if decay is not None and not (decay is True or decay is False or
                                      (_is_num(decay) and decay > 0)):
            f.fail(f"{f.path('decay')} must be null, true/false or a radius in metres (> 0), "
                   f"got {_short(decay)}")
        cam = f.raw("camera")
        if cam is not None:
            from vdanim.camera import Camera

            try:
                Camera.from_dict(cam)
            except VdanimError as exc:
                f.fail(f"{f.path('camera')}: {exc}")
        pose = f.raw("pose")
        if pose is not None:
            g = _Fields(pose, f.path("pose"), file, ("root", "rotations"))
            for k in ("root", "rotations"):
                g.raw(k, required=True)
            try:
                _pose_from_dict(pose)
            except (VdanimError, ValueError, TypeError) as exc:
                f.fail(f"{f.path('pose')}: {exc}")
        return cls(
            name=name, size=f.size("size", required=True), image=f.str_("image"),
            camera_model=model, scale=scale, robust=f.bool_("robust"),
            refine_camera=f.bool_("refine_camera"),
            rigid_marks=_marks_from_json(f, "rigid_marks"),
            joint_marks=_marks_from_json(f, "joint_marks"),
            point_marks=_points_from_json(f, "point_marks"),
            chains=_chains_from_json(f, "chains"), decay=decay, camera=cam, pose=pose,
        )


def _pose_from_dict(data: Mapping[str, Any]) -> Any:
    from vdanim.pose import Pose

    p = Pose.from_dict(dict(data))
    if not (np.all(np.isfinite(p.root)) and np.all(np.isfinite(p.rotations))):
        raise InputError("pose has NaN or inf entries")
    return p


@dataclass
class CharacterSpec:
    """source: "mannequin" or a path relative to the project folder. skeleton: the skeleton
    JSON of a bare mesh. surface_points: {name: (face, (b0, b1, b2))} added to the character
    (marks on the mesh itself, paper §4.2). lattice: options of
    :func:`vdanim.lattice.build_lattice`."""

    source: str
    skeleton: str | None = None
    surface_points: dict[str, tuple[int, tuple[float, float, float]]] = field(
        default_factory=dict)
    lattice: dict[str, Any] = field(default_factory=dict)

    FIELDS = ("source", "skeleton", "surface_points", "lattice")

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"source": self.source}
        if self.skeleton is not None:
            d["skeleton"] = self.skeleton
        if self.surface_points:
            d["surface_points"] = {k: _point_to_json(v) for k, v in self.surface_points.items()}
        if self.lattice:
            d["lattice"] = dict(self.lattice)
        return d

    @classmethod
    def from_dict(cls, data: Any, file: str) -> CharacterSpec:
        f = _Fields(data, "character", file, cls.FIELDS)
        sp = f.raw("surface_points", {}) or {}
        if not isinstance(sp, Mapping):
            f.fail(f"character.surface_points must be an object {{name: {{face, barycentric}}}}, "
                   f"got {_kind(sp)}")
        points = {}
        for k, v in sp.items():
            p = _point_from_json(f, v, f"character.surface_points[{k!r}]")
            if not isinstance(p, tuple):
                f.fail(f"character.surface_points[{k!r}] must be {{\"face\": f, "
                       "\"barycentric\": [b0, b1, b2]}")
            points[str(k)] = p
        lat = f.raw("lattice", {}) or {}
        g = _Fields(lat, "character.lattice", file, LATTICE_OPTIONS)
        for k in ("resolution", "dilation", "smoothing", "max_influences", "refine_boundaries"):
            v = g.raw(k)
            if v is not None and (not isinstance(v, int) or isinstance(v, bool) or v < 0):
                g.fail(f"character.lattice.{k} must be a whole number ≥ 0, got {_short(v)}")
        v = g.raw("max_cells")
        if v is not None and (not isinstance(v, int) or isinstance(v, bool) or v < 1):
            g.fail(f"character.lattice.max_cells must be a whole number ≥ 1, got {_short(v)}")
        g.num("cell_size", positive=True)
        g.num("refine_error", positive=True)   # null turns the refinement off
        g.bool_("fill", True)
        g.bool_("split_unrelated", False)
        g.str_("cell_bones", "auto", choices=("auto", "skin", "nearest"))
        g.str_("weights", "auto", choices=LATTICE_WEIGHTS)
        g.str_("separate", "auto", choices=LATTICE_SEPARATE)
        return cls(f.str_("source", required=True), f.str_("skeleton"), points, dict(lat))


# ------------------------------------------------------------------------------------------
# camera path and timeline specs (kept as validated JSON; turned into objects on demand)
# ------------------------------------------------------------------------------------------
_PATH_FIELDS = {
    "orbit": ("preset", "target", "radius", "elevation_deg", "start_azimuth_deg", "turns",
              "start", "duration", "fov_deg", "scale", "model"),
    "freeze_frame": ("preset", "target", "radius", "arc_deg", "start_azimuth_deg",
                     "elevation_deg", "start", "duration", "fov_deg", "scale", "model"),
    "crane": ("preset", "target", "radius", "azimuth_deg", "top_deg", "bottom_deg", "start",
              "duration", "fov_deg", "scale", "model"),
}
_KEY_FIELDS = ("time", "eye", "target", "fov_deg", "scale", "up")


def _check_vec3(f: _Fields, key: str, *, allow_root: bool = False) -> None:
    v = f.raw(key)
    if v is None or (allow_root and v == "root"):
        return
    if not isinstance(v, list) or len(v) != 3 or not all(_is_num(c) for c in v):
        extra = ' or "root"' if allow_root else ""
        f.fail(f"{f.path(key)} must be [x, y, z] in metres{extra}, got {_short(v)}")


def _check_camera_path(data: Any, file: str) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        raise ProjectError(f"{file}: camera_path must be an object, got {_kind(data)}")
    if "keys" in data:
        f = _Fields(data, "camera_path", file, ("keys", "interpolation", "model"))
        f.str_("interpolation", "smooth", choices=("smooth", "slerp"))
        f.str_("model", None, choices=CAMERA_MODELS)
        keys = f.raw("keys")
        if not isinstance(keys, list) or not keys:
            f.fail("camera_path.keys must be a non-empty list of camera keys")
        for i, k in enumerate(keys):
            g = _Fields(k, f"camera_path.keys[{i}]", file, _KEY_FIELDS)
            g.num("time", required=True)
            g.raw("eye", required=True)
            for v in ("eye", "up"):
                _check_vec3(g, v)
            _check_vec3(g, "target", allow_root=True)
            if g.has("fov_deg") == g.has("scale"):
                g.fail(f"camera_path.keys[{i}] needs exactly one of fov_deg (projective) or "
                       "scale (affine, pixels per metre)")
            g.num("fov_deg", positive=True)
            g.num("scale", positive=True)
        return dict(data)
    preset = data.get("preset")
    if preset not in PRESETS:
        raise ProjectError(f"{file}: camera_path.preset is {_short(preset)}; choose one of "
                           f"{', '.join(PRESETS)}, or give camera_path.keys")
    f = _Fields(data, "camera_path", file, _PATH_FIELDS[preset])
    for k in _PATH_FIELDS[preset]:
        if k in ("preset", "target", "model"):
            continue
        f.num(k, positive=k in ("radius", "duration", "fov_deg", "scale"))
    _check_vec3(f, "target", allow_root=True)
    f.str_("model", None, choices=CAMERA_MODELS)
    if f.has("fov_deg") and f.has("scale"):
        f.fail("camera_path: give fov_deg (projective) or scale (affine), not both")
    return dict(data)


def _check_timeline(data: Any, file: str) -> dict[str, Any]:
    f = _Fields(data, "timeline", file, ("segments", "mode", "fade"))
    f.str_("mode", None, choices=BLEND_MODES)
    f.num("fade", positive=True)
    segs = f.raw("segments", required=True)
    if not isinstance(segs, list) or not segs:
        f.fail("timeline.segments must be a non-empty list")
    for i, s in enumerate(segs):
        where = f"timeline.segments[{i}]"
        kind = s.get("kind") if isinstance(s, Mapping) else None
        if kind == "view_dependent":
            g = _Fields(s, where, file, ("kind", "start", "end", "keyframes", "sharpness"))
            g.num("sharpness", positive=True)
            kfs = g.raw("keyframes")
            if kfs is not None:
                if not isinstance(kfs, list) or not kfs:
                    g.fail(f"{where}.keyframes must be a non-empty list")
                for j, kf in enumerate(kfs):
                    h = _Fields(kf, f"{where}.keyframes[{j}]", file, ("time", "sketches"))
                    h.num("time", required=True)
                    sk = h.raw("sketches", required=True)
                    if not isinstance(sk, list) or not sk or not all(
                            isinstance(n, str) for n in sk):
                        h.fail(f"{where}.keyframes[{j}].sketches must be a non-empty list of "
                               "sketch names")
        elif kind == "ik":
            g = _Fields(s, where, file, ("kind", "start", "end", "keys"))
            keys = g.raw("keys", required=True)
            if not isinstance(keys, list) or not keys:
                g.fail(f"{where}.keys must be a non-empty list of pose keys")
            for j, k in enumerate(keys):
                h = _Fields(k, f"{where}.keys[{j}]", file, ("time", "sketch", "pose", "rest"))
                h.num("time", required=True)
                n_src = sum(1 for x in ("sketch", "pose") if h.has(x)) + int(
                    h.bool_("rest", False))
                if n_src != 1:
                    h.fail(f"{where}.keys[{j}] needs exactly one of \"sketch\" (its recovered "
                           "pose), \"pose\" ({root, rotations}) or \"rest\": true")
                h.str_("sketch")
        else:
            raise ProjectError(f"{file}: {where}.kind is {_short(kind)}; use \"view_dependent\" "
                               "or \"ik\"")
        g.num("start", required=True)
        g.num("end", required=True)
        if not g.data["end"] > g.data["start"]:
            g.fail(f"{where}.end must be after {where}.start")
    return dict(data)


def _check_render(data: Any, file: str) -> dict[str, Any]:
    f = _Fields(data, "render", file, ("size", "fps", "style"))
    size = f.size("size")
    f.num("fps", positive=True)
    f.str_("style", None, choices=STYLES)
    out = dict(DEFAULT_RENDER)
    out.update({k: v for k, v in data.items() if v is not None})
    if size is not None:
        out["size"] = list(size)
    return out


def _check_view_sphere(data: Any, file: str) -> dict[str, Any]:
    f = _Fields(data, "view_sphere", file, ("sharpness", "sharpening", "mode"))
    f.num("sharpness", positive=True)
    f.str_("sharpening", None, choices=SHARPENINGS)
    f.str_("mode", None, choices=BLEND_MODES)
    return {"sharpness": 1.0, "sharpening": "angular", "mode": "vertex",
            **{k: v for k, v in data.items() if v is not None}}


# ------------------------------------------------------------------------------------------
# stage results
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StageReport:
    """What one stage did for one sketch, and how well.

    stage: "camera", "pose" or "deformation". cached: read from ``cache/`` rather than run.
    residuals: {mark: pixels} — distance between each mark and where the result puts it.
    rms_px / max_px: their RMS and maximum, pixels. info: stage details (camera model and
    viewpoint, chains, iterations, converged …), JSON-safe.
    """

    sketch: str
    stage: str
    cached: bool
    residuals: dict[str, float]
    info: dict[str, Any] = field(default_factory=dict)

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
                "residuals_px": dict(self.residuals), **self.info}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], cached: bool) -> StageReport:
        info = {k: v for k, v in d.items() if k not in (
            "sketch", "stage", "cached", "rms_px", "max_px", "residuals_px")}
        return cls(d["sketch"], d["stage"], cached,
                   {k: float(v) for k, v in d["residuals_px"].items()}, info)


@dataclass(frozen=True)
class MarksUpdate:
    """Marks read from a file (:func:`read_marks_file`): pixels of an image of
    ``image_size`` (None: the sketch's own size)."""

    rigid: dict[str, tuple[float, float]] = field(default_factory=dict)
    joints: dict[str, tuple[float, float]] = field(default_factory=dict)
    points: list[tuple[PointSpec, tuple[float, float]]] = field(default_factory=list)
    chains: list[list[str]] | None = None
    camera_model: str | None = None
    scale: float | None = None
    decay: bool | float | None = None
    robust: bool | None = None
    image_size: tuple[int, int] | None = None
    refine_camera: bool | None = None

    @property
    def count(self) -> int:
        return len(self.rigid) + len(self.joints) + len(self.points)


@dataclass(frozen=True)
class BuildResult:
    """models: {sketch name: ViewDependentModel} in project order; sphere: the
    :class:`~vdanim.viewsphere.ViewSphere` over them; reports: every stage's report."""

    models: dict[str, Any]
    sphere: Any
    reports: list[StageReport]


# ------------------------------------------------------------------------------------------
# the project
# ------------------------------------------------------------------------------------------
class Project:
    """A project folder (``root``) and its validated ``project.json``.

    Build one with :func:`create_project` or :func:`load_project`; edit the fields (or use
    :meth:`add_sketch`, :meth:`set_marks`) and :meth:`save`. The stage methods
    (:meth:`camera`, :meth:`pose`, :meth:`deformation`, :meth:`model`, :meth:`build`) run
    the VDD pipeline through the cache.
    """

    def __init__(self, root: str | os.PathLike[str], name: str, character: CharacterSpec,
                 sketches: Sequence[SketchSpec] = (), *, view_sphere: Mapping | None = None,
                 camera_path: Mapping | None = None, timeline: Mapping | None = None,
                 render: Mapping | None = None) -> None:
        self.root = Path(root)
        self.name = name
        self.character_spec = character
        self.sketches = list(sketches)
        self.view_sphere = _check_view_sphere(dict(view_sphere or {}), PROJECT_FILE)
        self.camera_path = None if camera_path is None else _check_camera_path(
            dict(camera_path), PROJECT_FILE)
        self.timeline = None if timeline is None else _check_timeline(dict(timeline),
                                                                      PROJECT_FILE)
        self.render = _check_render(dict(render or {}), PROJECT_FILE)
        self._character: Any = None
        self._fingerprint: str | None = None

    # -- schema ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"format": FORMAT, "schema": SCHEMA_VERSION, "name": self.name,
                             "vdanim": __version__,
                             "character": self.character_spec.to_dict(),
                             "sketches": [s.to_dict() for s in self.sketches],
                             "view_sphere": dict(self.view_sphere)}
        if self.camera_path is not None:
            d["camera_path"] = dict(self.camera_path)
        if self.timeline is not None:
            d["timeline"] = dict(self.timeline)
        d["render"] = dict(self.render)
        return d

    @classmethod
    def from_dict(cls, data: Any, root: str | os.PathLike[str],
                  file: str = PROJECT_FILE) -> Project:
        """Validate ``data`` (the parsed project.json); errors name the field."""
        if not isinstance(data, Mapping):
            raise ProjectError(f"{file}: the file must hold a JSON object, got {_kind(data)}")
        if data.get("format") != FORMAT:
            raise ProjectError(f"{file}: format is {_short(data.get('format'))}, expected "
                               f"{FORMAT!r}: this is not a vdanim project file")
        schema = data.get("schema")
        if not isinstance(schema, int) or isinstance(schema, bool) or schema < 1:
            raise ProjectError(f"{file}: schema is {_short(schema)}; expected a version "
                               f"number (this vdanim writes {SCHEMA_VERSION})")
        if schema > SCHEMA_VERSION:
            by = data.get("vdanim")
            raise ProjectError(
                f"{file}: the project uses schema {schema}"
                + (f" (written by vdanim {by})" if isinstance(by, str) else "")
                + f", but this vdanim ({__version__}) reads schema {SCHEMA_VERSION} at most; "
                "upgrade vdanim to open it")
        f = _Fields(data, "", file, ("format", "schema", "vdanim", "name", "character",
                                     "sketches", "view_sphere", "camera_path", "timeline",
                                     "render"))
        name = f.str_("name", Path(root).resolve().name) or "project"
        character = CharacterSpec.from_dict(f.raw("character", required=True), file)
        sk = f.raw("sketches", []) or []
        if not isinstance(sk, list):
            f.fail(f"sketches must be a list, got {_kind(sk)}")
        sketches = [SketchSpec.from_dict(s, f"sketches[{i}]", file) for i, s in enumerate(sk)]
        seen: set[str] = set()
        for i, s in enumerate(sketches):
            if s.name in seen:
                f.fail(f"sketches[{i}].name {s.name!r} is used twice; sketch names are unique")
            seen.add(s.name)
        cp = f.raw("camera_path")
        tl = f.raw("timeline")
        proj = cls(root, name, character, sketches,
                   view_sphere=_check_view_sphere(f.raw("view_sphere", {}) or {}, file),
                   camera_path=None if cp is None else _check_camera_path(cp, file),
                   timeline=None if tl is None else _check_timeline(tl, file),
                   render=_check_render(f.raw("render", {}) or {}, file))
        proj._check_timeline_names(file)
        return proj

    def _check_timeline_names(self, file: str) -> None:
        if self.timeline is None:
            return
        names = {s.name for s in self.sketches}
        for i, seg in enumerate(self.timeline["segments"]):
            refs = [(f"keyframes[{j}].sketches", n) for j, kf in enumerate(seg.get("keyframes")
                                                                           or [])
                    for n in kf["sketches"]]
            refs += [(f"keys[{j}].sketch", k["sketch"]) for j, k in enumerate(seg.get("keys")
                                                                              or [])
                     if k.get("sketch") is not None]
            for where, n in refs:
                if n not in names:
                    raise ProjectError(f"{file}: timeline.segments[{i}].{where} names the "
                                       f"sketch {n!r}, which the project does not have")

    # -- files ---------------------------------------------------------------------------
    @property
    def file(self) -> Path:
        return self.root / PROJECT_FILE

    @property
    def cache_dir(self) -> Path:
        return self.root / CACHE_DIR

    def save(self) -> Path:
        """Write ``project.json`` atomically (the whole text is built first, then written to a
        temporary file and renamed over the old one)."""
        text = json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"
        return atomic_write_text(self.file, text)

    def path(self, relative: str) -> Path:
        """A path of the project (relative to its folder) as an absolute path."""
        p = Path(relative)
        return p if p.is_absolute() else self.root / p

    # -- sketches and marks --------------------------------------------------------------
    def sketch(self, name: str) -> SketchSpec:
        for s in self.sketches:
            if s.name == name:
                return s
        known = ", ".join(s.name for s in self.sketches) or "none yet"
        raise ProjectError(f"the project has no sketch named {name!r} (sketches: {known}); "
                           "add it with `vdanim add-sketch`")

    def select(self, names: Iterable[str] | None) -> list[SketchSpec]:
        """The named sketches (all of them for None or empty), in project order."""
        names = list(names or [])
        if not names:
            if not self.sketches:
                raise ProjectError(f"{self.file}: the project has no sketches; add one with "
                                   "`vdanim add-sketch`")
            return list(self.sketches)
        return [self.sketch(n) for n in names]

    def add_sketch(self, image: str | os.PathLike[str], name: str | None = None, *,
                   camera_model: str = "projective", scale: float | None = None,
                   copy: bool = True, refine_camera: bool = False) -> SketchSpec:
        """Add a sketch image (PNG/JPEG): copied into ``sketches/`` (atomically) unless it is
        there already or ``copy`` is False. Call :meth:`save` afterwards."""
        src = Path(image)
        if src.suffix.lower() not in IMAGE_SUFFIXES:
            raise ProjectError(f"{src}: a sketch must be a PNG or JPEG image (.png, .jpg)")
        if not src.is_file():
            raise ProjectError(f"{src}: no such image file")
        size = image_size(src)
        name = name or src.stem
        if not _NAME.match(name):
            raise ProjectError(f"sketch name {name!r}: use letters, digits, '_', '-' or '.'")
        if any(s.name == name for s in self.sketches):
            raise ProjectError(f"the project already has a sketch named {name!r}; pick another "
                               "with --name")
        if camera_model not in CAMERA_MODELS:
            raise ProjectError(f"camera model {camera_model!r}: choose one of "
                               + ", ".join(CAMERA_MODELS))
        if camera_model == "orthographic" and scale is None:
            raise ProjectError("an orthographic camera needs --scale (pixels per metre)")
        sketch_dir = self.root / SKETCH_DIR
        try:
            inside = src.resolve().is_relative_to(self.root.resolve())
        except OSError:
            inside = False
        if inside:
            rel = src.resolve().relative_to(self.root.resolve()).as_posix()
        elif copy:
            sketch_dir.mkdir(exist_ok=True)
            dest = sketch_dir / f"{name}{src.suffix.lower()}"
            atomic_write_bytes(dest, src.read_bytes())
            rel = dest.relative_to(self.root).as_posix()
        else:
            rel = str(src.resolve())
        if not isinstance(refine_camera, bool):
            raise ProjectError(f"refine_camera must be True or False, got {refine_camera!r}")
        spec = SketchSpec(name=name, size=size, image=rel, camera_model=camera_model,
                          scale=scale, refine_camera=refine_camera)
        self.sketches.append(spec)
        return spec

    def set_marks(self, name: str, update: MarksUpdate, *, replace_all: bool = False
                  ) -> SketchSpec:
        """Merge (or with ``replace_all``, replace) a sketch's marks and options with
        ``update``; marks given for another ``image_size`` are scaled to the sketch's pixels.
        Call :meth:`save` afterwards."""
        s = self.sketch(name)
        sx = sy = 1.0
        if update.image_size is not None and tuple(update.image_size) != tuple(s.size):
            sx = s.size[0] / update.image_size[0]
            sy = s.size[1] / update.image_size[1]

        def scaled(xy: tuple[float, float]) -> tuple[float, float]:
            return (xy[0] * sx, xy[1] * sy)

        rigid = {} if replace_all else dict(s.rigid_marks)
        joints = {} if replace_all else dict(s.joint_marks)
        rigid.update({k: scaled(v) for k, v in update.rigid.items()})
        joints.update({k: scaled(v) for k, v in update.joints.items()})
        points = [] if replace_all else list(s.point_marks)
        new_pts = [(p, scaled(xy)) for p, xy in update.points]
        new_keys = {json.dumps(_point_to_json(p)) for p, _ in new_pts}
        points = [pm for pm in points if json.dumps(_point_to_json(pm[0])) not in new_keys]
        points += new_pts
        kw: dict[str, Any] = {"rigid_marks": rigid, "joint_marks": joints,
                              "point_marks": points}
        for attr in ("chains", "camera_model", "scale", "decay", "robust", "refine_camera"):
            v = getattr(update, attr)
            if v is not None:
                kw[attr] = v
        new = replace(s, **kw)
        if new.camera_model == "orthographic" and new.scale is None:
            raise ProjectError(f"sketch {name!r}: an orthographic camera needs a scale "
                               "(pixels per metre) in the marks file")
        self.sketches[self.sketches.index(s)] = new
        return new

    # -- the character -------------------------------------------------------------------
    def character(self) -> Any:
        """The :class:`~vdanim.character.Character` (loaded once), with the project's surface
        points added and its lattice built with the project's lattice settings."""
        if self._character is None:
            from vdanim.character import load_character

            spec = self.character_spec
            src = spec.source
            try:
                if src.strip().lower().startswith("mannequin"):
                    ch = load_character(src)
                else:
                    skel = None if spec.skeleton is None else self.path(spec.skeleton)
                    ch = load_character(self.path(src), skeleton=skel)
            except VdanimError as exc:
                raise ProjectError(f"{self.file}: character.source {src!r}: {exc}") from None
            for pname, (face, bary) in spec.surface_points.items():
                try:
                    ch = ch.add_surface_point(pname, face, bary)
                except VdanimError as exc:
                    raise ProjectError(
                        f"{self.file}: character.surface_points[{pname!r}]: {exc}") from None
            self._character = ch
            self._attach_lattice(ch)
        return self._character

    def _attach_lattice(self, ch: Any) -> None:
        """Give ``ch`` its lattice: from ``cache/lattice-<key>.npz`` when the character and
        the lattice settings are those it was built for, else built (and cached)."""
        from vdanim.io.lattice_npz import load_lattice, save_lattice
        from vdanim.lattice import character_lattice

        spec = self.character_spec
        path = self.cache_dir / f"lattice-{self._key({'stage': 'lattice'})}.npz"
        if path.is_file():
            try:
                lat = load_lattice(path)
                lat.check_skeleton(ch.skeleton)
                ch.lattice = lat
                return
            except (VdanimError, OSError, ValueError, KeyError):
                path.unlink(missing_ok=True)   # unreadable: rebuild it
        try:
            lat = character_lattice(ch, **spec.lattice)
        except (VdanimError, TypeError) as exc:
            self._character = None
            raise ProjectError(f"{self.file}: character.lattice: {exc}") from None
        try:
            self.cache_dir.mkdir(exist_ok=True)
            for old in self.cache_dir.glob("lattice-*.npz"):
                old.unlink(missing_ok=True)
            save_lattice(lat, path)
        except OSError:
            pass   # a read-only project still works, it only rebuilds the lattice each time

    def fingerprint(self) -> str:
        """A hash of everything about the character a result depends on (geometry, skeleton,
        surface points, lattice settings)."""
        if self._fingerprint is None:
            ch = self._character if self._character is not None else self.character()
            h = hashlib.sha256()
            for arr in (ch.vertices, ch.faces, ch.skeleton.parents, ch.skeleton.rest_local,
                        ch.surface_points.faces, ch.surface_points.barycentric):
                a = np.ascontiguousarray(arr)
                h.update(str(a.dtype).encode() + str(a.shape).encode() + a.tobytes())
            if ch.skin_weights is not None:
                h.update(np.ascontiguousarray(ch.skin_weights).tobytes())
                h.update(np.ascontiguousarray(ch.skin_joints).tobytes())
            h.update(json.dumps([list(ch.skeleton.names), list(ch.surface_points.names),
                                 self.lattice_settings()], sort_keys=True).encode())
            self._fingerprint = h.hexdigest()
        return self._fingerprint

    def lattice_settings(self) -> dict[str, Any]:
        """What the character's lattice is built from, for the cache keys: the lattice format
        (:data:`vdanim.io.lattice_npz.LATTICE_VERSION`) and every option of
        :func:`vdanim.lattice.build_lattice` the project may set, its default where the
        project sets none — so a new lattice format or new defaults rebuild the lattice and
        every result that depends on it."""
        import inspect

        from vdanim.io.lattice_npz import LATTICE_VERSION
        from vdanim.lattice import build_lattice

        params = inspect.signature(build_lattice).parameters
        options = {k: params[k].default for k in LATTICE_OPTIONS if k in params}
        options.update(self.character_spec.lattice)
        return {"version": LATTICE_VERSION, "options": options}

    # -- stage keys ----------------------------------------------------------------------
    def _key(self, payload: Mapping[str, Any]) -> str:
        text = json.dumps({"vdanim": __version__, "character": self.fingerprint(),
                           **payload}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:20]

    def camera_key(self, s: SketchSpec) -> str:
        return self._key({"stage": "camera", "size": list(s.size), "model": s.camera_model,
                          "scale": s.scale, "robust": s.robust,
                          "rigid": sorted((k, list(v)) for k, v in s.rigid_marks.items()),
                          "hand": s.camera})

    def pose_key(self, s: SketchSpec) -> str:
        extra = {"refine_camera": True} if s.joint_fit else {}   # absent: keys unchanged
        return self._key({"stage": "pose", "camera": self.camera_key(s),
                          "joints": sorted((k, list(v)) for k, v in s.joint_marks.items()),
                          "chains": s.chains, "hand": s.pose, **extra})

    def deformation_key(self, s: SketchSpec) -> str:
        return self._key({"stage": "deformation", "pose": self.pose_key(s),
                          "points": [[_point_to_json(p), list(xy)] for p, xy in s.point_marks],
                          "decay": s.decay})

    # -- cache ---------------------------------------------------------------------------
    def _cache_file(self, s: SketchSpec, stage: str, key: str, ext: str) -> Path:
        return self.cache_dir / s.name / f"{stage}-{key}.{ext}"

    def _store(self, s: SketchSpec, stage: str, key: str, ext: str, data: bytes) -> None:
        d = self.cache_dir / s.name
        d.mkdir(parents=True, exist_ok=True)
        target = self._cache_file(s, stage, key, ext)
        atomic_write_bytes(target, data)
        for old in d.glob(f"{stage}-*.{ext}"):
            if old != target:
                old.unlink(missing_ok=True)

    def _read_json(self, path: Path, key: str) -> dict[str, Any] | None:
        try:
            d = json.loads(path.read_text())
        except (OSError, ValueError):
            return None
        return d if isinstance(d, dict) and d.get("key") == key else None

    def clear_cache(self) -> None:
        """Delete every cached result (they are rebuilt on demand)."""
        shutil.rmtree(self.cache_dir, ignore_errors=True)

    # -- stages --------------------------------------------------------------------------
    def camera(self, name: str, *, recompute: bool = False) -> tuple[Any, StageReport]:
        """The sketch's camera (paper §4.2) and its report: residuals of the rigid marks."""
        from vdanim.camera import Camera

        s = self.sketch(name)
        key = self.camera_key(s)
        path = self._cache_file(s, "camera", key, "json")
        if not recompute and (d := self._read_json(path, key)) is not None:
            return Camera.from_dict(d["camera"]), StageReport.from_dict(d["report"], True)
        ch = self.character()
        info: dict[str, Any] = {"model": s.camera_model}
        if s.camera is not None:
            cam = Camera.from_dict(s.camera)
            info["hand_corrected"] = True
            names = list(s.rigid_marks)
            res = _reprojection(cam, ch.marker_positions(names),
                                [s.rigid_marks[n] for n in names]) if names else []
            residuals = dict(zip(names, res, strict=True))
            info["rejected"] = []
        else:
            if not s.rigid_marks:
                raise ProjectError(
                    f"sketch {s.name!r} has no rigid marks: mark the root and the joints (or "
                    "surface points) that did not move from the rest pose, with `vdanim mark`")
            from vdanim.vdd import recover_sketch_camera

            _check_mark_names(ch, s.rigid_marks, f"sketch {s.name!r} rigid mark")
            opts = {"robust": True} if s.robust else {}
            try:
                cam = recover_sketch_camera(ch, s.sketch(), **opts)
            except VdanimError as exc:
                raise type(exc)(f"sketch {s.name!r}, camera: {exc}") from None
            names = list(s.rigid_marks)
            residuals = {n: float(r) for n, r in zip(names, cam.fit.residuals, strict=True)}
            info.update(iterations=int(cam.fit.iterations), converged=bool(cam.fit.converged),
                        rejected=[names[i] for i in cam.fit.rejected])
            if cam.fit.ambiguous:
                info["ambiguous"] = True
        root = ch.skeleton.rest_positions[0]
        info["viewpoint"] = [float(v) for v in cam.viewpoint(root)]
        info["marks"] = len(residuals)
        rep = StageReport(s.name, "camera", False, residuals, info)
        self._store(s, "camera", key, "json", _dumps({"key": key, "camera": cam.to_dict(),
                                                      "report": rep.to_dict()}))
        return cam, rep

    def pose(self, name: str, *, recompute: bool = False) -> tuple[Any, StageReport]:
        """The sketch's pose (Algorithm 1) and its report: residuals of the joint marks.

        With ``refine_camera`` (:attr:`SketchSpec.joint_fit`), camera and pose fitted
        together (:func:`vdanim.posing.fit_camera_and_pose`, from the camera stage's
        camera): the residuals are those of every mark, and ``info["refined_camera"]``
        holds the refined camera, its RMS and its viewpoint (see :meth:`final_camera`)."""
        pose, rep, _ = self._pose_stage(name, recompute)
        return pose, rep

    def final_camera(self, name: str, *, recompute: bool = False) -> Any:
        """The camera the sketch's model uses: the pose stage's refined camera with
        ``refine_camera``, else the camera stage's."""
        s = self.sketch(name)
        if s.joint_fit:
            return self._pose_stage(name, recompute)[2]
        return self.camera(name, recompute=recompute)[0]

    def _pose_stage(self, name: str, recompute: bool) -> tuple[Any, StageReport, Any]:
        """(pose, report, refined camera or None)."""
        from vdanim.camera import Camera

        s = self.sketch(name)
        key = self.pose_key(s)
        path = self._cache_file(s, "pose", key, "json")
        if not recompute and (d := self._read_json(path, key)) is not None:
            try:
                refined = None if d.get("camera") is None else Camera.from_dict(d["camera"])
                if refined is not None or not s.joint_fit:
                    return (_pose_from_dict(d["pose"]), StageReport.from_dict(d["report"], True),
                            refined)
            except (VdanimError, KeyError, TypeError, ValueError):
                pass   # unreadable: run the stage again
        ch = self.character()
        cam, _ = self.camera(name)
        from vdanim.pose import Pose

        info: dict[str, Any] = {}
        refined = None
        if s.joint_fit:
            from vdanim.posing import fit_camera_and_pose

            _check_mark_names(ch, s.joint_marks, f"sketch {s.name!r} joint mark",
                              joints_only=True)
            try:
                fit = fit_camera_and_pose(ch, {**s.joint_marks, **s.rigid_marks}, camera=cam,
                                          rigid=list(s.rigid_marks), chains=s.chains)
            except VdanimError as exc:
                raise type(exc)(f"sketch {s.name!r}, pose: {exc}") from None
            pose, refined = fit.pose, fit.camera
            residuals = {k: float(v) for k, v in fit.residuals.items()}
            used = [residuals[k] for k in fit.camera_marks if k in residuals]
            root = ch.skeleton.rest_positions[0]
            info.update(chains=[list(c) for c in fit.chains], iterations=int(fit.iterations),
                        rounds=int(fit.rounds), unreachable=list(fit.unreachable),
                        refined_camera={
                            "model": refined.model, "stage": fit.stage,
                            "marks": len(used),
                            "rms_px": float(np.sqrt(np.mean(np.square(used)))) if used else 0.0,
                            "max_px": max(used, default=0.0),
                            "initial_rms_px": float(fit.history[0]) if fit.history else None,
                            "viewpoint": [float(v) for v in refined.viewpoint(root)],
                            "camera": refined.to_dict()})
        elif s.pose is not None:
            pose = _pose_from_dict(s.pose)
            try:
                pose.check_matches(ch.skeleton)
            except VdanimError as exc:
                raise ProjectError(f"{self.file}: sketches[{self.sketches.index(s)}].pose: "
                                   f"{exc}") from None
            names = list(s.joint_marks)
            res = _reprojection(cam, ch.marker_positions(names, pose),
                                [s.joint_marks[n] for n in names]) if names else []
            residuals = dict(zip(names, res, strict=True))
            info["hand_corrected"] = True
        elif not s.joint_marks:
            pose = Pose.rest(ch.skeleton)
            residuals = {}
            info["note"] = "no joint marks: the rest pose"
        else:
            from vdanim.posing import pose_to_sketch

            _check_mark_names(ch, s.joint_marks, f"sketch {s.name!r} joint mark",
                              joints_only=True)
            try:
                res = pose_to_sketch(ch, cam, dict(s.joint_marks), chains=s.chains,
                                     rigid=list(s.rigid_marks))
            except VdanimError as exc:
                raise type(exc)(f"sketch {s.name!r}, pose: {exc}") from None
            pose = res.pose
            residuals = {k: float(v) for k, v in res.residuals.items()}
            info.update(chains=[list(c) for c in res.chains], fixed=list(res.fixed),
                        converged=bool(res.converged), iterations=int(res.iterations),
                        rounds=int(res.rounds), unreachable=list(res.unreachable))
        info["marks"] = len(residuals)
        rep = StageReport(s.name, "pose", False, residuals, info)
        self._store(s, "pose", key, "json", _dumps({
            "key": key, "pose": pose.to_dict(), "report": rep.to_dict(),
            "camera": None if refined is None else refined.to_dict()}))
        return pose, rep, refined

    def deformation(self, name: str, *, recompute: bool = False
                    ) -> tuple[Any, StageReport]:
        """The sketch's key deformation (Algorithm 2, a
        :class:`~vdanim.deform.KeyDeformation`, or None without point marks) and its report:
        residuals of the point marks."""
        from vdanim.deform import KeyDeformation

        s = self.sketch(name)
        key = self.deformation_key(s)
        path = self._cache_file(s, "deformation", key, "npz")
        if not recompute and path.is_file():
            try:
                with np.load(path, allow_pickle=False) as z:
                    meta = json.loads(str(z["meta"]))
                    if meta.get("key") == key:
                        kd = None
                        if "offsets" in z:
                            kd = KeyDeformation(z["offsets"], z["vertex_weights"]
                                                if "vertex_weights" in z else None,
                                                meta["blend"])
                        return kd, StageReport.from_dict(meta["report"], True)
            except (OSError, ValueError, KeyError):
                pass
        ch = self.character()
        cam = self.final_camera(name)
        pose, _ = self.pose(name)
        info: dict[str, Any] = {}
        if not s.point_marks:
            kd = None
            residuals: dict[str, float] = {}
            info["note"] = "no point marks: the posed mesh is the key deformation"
        else:
            from vdanim.deform import deform_to_sketch

            decay = None if s.decay is False else s.decay
            try:
                res = deform_to_sketch(ch, pose, cam, list(s.point_marks), decay)
            except VdanimError as exc:
                raise type(exc)(f"sketch {s.name!r}, deformation: {exc}") from None
            kd = res.key
            residuals = {_point_label(p): float(r)
                         for (p, _), r in zip(s.point_marks, res.residuals, strict=True)}
            info.update(iterations=int(res.iterations), converged=bool(res.converged),
                        rank=int(res.rank),
                        max_offset_m=float(np.linalg.norm(res.offsets, axis=1).max()))
        info["marks"] = len(residuals)
        rep = StageReport(s.name, "deformation", False, residuals, info)
        arrays: dict[str, Any] = {}
        meta = {"key": key, "report": rep.to_dict(), "blend": "linear"}
        if kd is not None:
            arrays.update(kd.to_arrays())
            meta["blend"] = kd.blend
        buf = io.BytesIO()
        np.savez_compressed(buf, meta=np.array(json.dumps(meta)), **arrays)
        self._store(s, "deformation", key, "npz", buf.getvalue())
        return kd, rep

    def model(self, name: str, *, recompute: bool = False
              ) -> tuple[Any, list[StageReport]]:
        """The sketch's :class:`~vdanim.vdd.ViewDependentModel` (all three stages) and the
        three reports."""
        from vdanim.vdd import build_model

        cam, r1 = self.camera(name, recompute=recompute)
        pose, r2, refined = self._pose_stage(name, recompute)
        kd, r3 = self.deformation(name, recompute=recompute)
        s = self.sketch(name)
        if refined is not None:
            cam = refined
        m = build_model(self.character(), s.sketch(), camera=cam, pose=pose,
                        deformation=False if kd is None else kd)
        return m, [r1, r2, r3]

    def build(self, names: Iterable[str] | None = None, *, recompute: bool = False
              ) -> BuildResult:
        """Every (or the named) sketch's model and the :class:`~vdanim.viewsphere.ViewSphere`
        over them."""
        from vdanim.viewsphere import ViewSphere

        models: dict[str, Any] = {}
        reports: list[StageReport] = []
        for s in self.select(names):
            m, r = self.model(s.name, recompute=recompute)
            models[s.name] = m
            reports += r
        try:
            sphere = ViewSphere(list(models.values()), self.view_sphere["sharpness"],
                                sharpening=self.view_sphere["sharpening"],
                                character=self.character())
        except VdanimError as exc:
            keys = ", ".join(f"{i} = {n!r}" for i, n in enumerate(models))
            raise type(exc)(f"view sphere: {exc} (key viewpoints: {keys})") from None
        return BuildResult(models, sphere, reports)

    # -- animation -----------------------------------------------------------------------
    def camera_path_object(self, preset: str | None = None, *,
                           image_size: Sequence[int] | None = None,
                           duration: float | None = None) -> Any:
        """The :class:`~vdanim.camerapath.CameraPath` of ``camera_path`` (or of ``preset`` with
        its defaults), aimed at the root's rest position unless a target is given."""
        from vdanim import camerapath as cp

        spec = dict(self.camera_path or DEFAULT_PATH)
        if preset is not None:
            if preset not in PRESETS:
                raise ProjectError(f"unknown camera preset {preset!r}; choose one of "
                                   + ", ".join(PRESETS))
            spec = {"preset": preset}
        size = tuple(int(v) for v in (image_size or self.render["size"]))
        root = self.character().skeleton.rest_positions[0]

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

    def timeline_object(self, built: BuildResult, path: Any) -> Any:
        """The :class:`~vdanim.timeline.Timeline` of ``timeline`` (default: one view-dependent
        segment over the whole camera path with every built model)."""
        from vdanim.animation import PoseKey, PoseTrack
        from vdanim.pose import Pose
        from vdanim.timeline import IKSegment, Timeline, ViewDependentSegment

        ch = self.character()
        sharp = self.view_sphere["sharpness"]
        rule = self.view_sphere["sharpening"]
        mode = self.view_sphere["mode"]
        by_name = built.models
        if self.timeline is None:
            segs: list[Any] = [ViewDependentSegment(path.start, path.end,
                                                    [(path.start, list(by_name.values()))],
                                                    sharp, sharpening=rule)]
            return Timeline(ch, segs, path, mode=mode)
        segs = []
        for seg in self.timeline["segments"]:
            if seg["kind"] == "view_dependent":
                kfs = seg.get("keyframes") or [{"time": seg["start"],
                                                "sketches": list(by_name)}]
                segs.append(ViewDependentSegment(
                    seg["start"], seg["end"],
                    [(kf["time"], [self._model_named(by_name, n) for n in kf["sketches"]])
                     for kf in kfs], seg.get("sharpness", sharp), sharpening=rule))
            else:
                keys = []
                for k in seg["keys"]:
                    if k.get("sketch") is not None:
                        p = self._model_named(by_name, k["sketch"]).pose
                    elif k.get("pose") is not None:
                        p = _pose_from_dict(k["pose"])
                    else:
                        p = Pose.rest(ch.skeleton)
                    keys.append(PoseKey(k["time"], p))
                segs.append(IKSegment(seg["start"], seg["end"], PoseTrack(keys)))
        try:
            return Timeline(ch, segs, path, mode=self.timeline.get("mode", mode),
                            fade=self.timeline.get("fade"))
        except VdanimError as exc:
            raise type(exc)(f"timeline: {exc}") from None

    def _model_named(self, by_name: Mapping[str, Any], name: str) -> Any:
        if name not in by_name:
            raise ProjectError(f"the timeline uses sketch {name!r}, which was not built; run "
                               "`vdanim build` on every sketch the timeline names")
        return by_name[name]


# ------------------------------------------------------------------------------------------
# creating and loading
# ------------------------------------------------------------------------------------------
def create_project(folder: str | os.PathLike[str], character: str = "mannequin", *,
                   skeleton: str | os.PathLike[str] | None = None, name: str | None = None,
                   exist_ok: bool = False) -> Project:
    """Create a project folder with ``project.json``, ``sketches/`` and the character asset
    copied into ``character/`` (glTF buffers and images it references, and an OBJ/PLY's
    skeleton JSON, come along). ``character``: "mannequin" or an asset path."""
    root = Path(folder)
    if (root / PROJECT_FILE).exists() and not exist_ok:
        raise ProjectError(f"{root / PROJECT_FILE} already exists; open it instead, or choose "
                           "another folder")
    if root.exists() and not root.is_dir():
        raise ProjectError(f"{root} exists and is not a folder")
    source = str(character)
    skel_rel = None
    to_copy: list[tuple[Path, Path]] = []
    if not source.strip().lower().startswith("mannequin"):
        src = Path(source)
        if not src.is_file():
            raise ProjectError(f"{src}: no such character file")
        from vdanim.character import load_character

        try:  # check it loads before creating anything
            load_character(src, skeleton=skeleton)
        except VdanimError as exc:
            raise ProjectError(f"{src}: {exc}") from None
        to_copy.append((src, Path(CHARACTER_DIR) / src.name))
        if src.suffix.lower() == ".gltf":
            to_copy += [(src.parent / u, Path(CHARACTER_DIR) / u) for u in _gltf_uris(src)]
        source = (Path(CHARACTER_DIR) / src.name).as_posix()
        if skeleton is not None:
            sk = Path(skeleton)
            to_copy.append((sk, Path(CHARACTER_DIR) / sk.name))
            skel_rel = (Path(CHARACTER_DIR) / sk.name).as_posix()
    elif skeleton is not None:
        raise ProjectError("the mannequin has its own skeleton; do not pass --skeleton")
    root.mkdir(parents=True, exist_ok=True)
    (root / SKETCH_DIR).mkdir(exist_ok=True)
    for src, rel in to_copy:
        dest = root / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        if src.resolve() != dest.resolve():
            atomic_write_bytes(dest, src.read_bytes())
    proj = Project(root, name or root.resolve().name, CharacterSpec(source, skel_rel))
    proj.save()
    return proj


def _gltf_uris(path: Path) -> list[str]:
    """The relative file URIs (buffers, images) a .gltf references."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return []
    uris = []
    for key in ("buffers", "images"):
        for item in doc.get(key) or []:
            u = item.get("uri") if isinstance(item, dict) else None
            if isinstance(u, str) and not u.startswith("data:") and "://" not in u:
                from urllib.parse import unquote

                u = unquote(u)
                if not Path(u).is_absolute() and ".." not in Path(u).parts:
                    uris.append(u)
    return uris


def load_project(folder: str | os.PathLike[str]) -> Project:
    """Open a project folder (or its ``project.json``) and validate it."""
    p = Path(folder)
    if p.name == PROJECT_FILE and p.is_file():
        p = p.parent
    file = p / PROJECT_FILE
    if not file.is_file():
        hint = ("create one with `vdanim new " + str(p) + "`") if not p.exists() or p.is_dir() \
            else "give the project folder"
        raise ProjectError(f"{file}: no project here; {hint}")
    try:
        text = file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ProjectError(f"{file}: cannot read it ({exc})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ProjectError(f"{file}: not valid JSON (line {exc.lineno}, column {exc.colno}: "
                           f"{exc.msg}); fix the file or restore it from version control"
                           ) from None
    return Project.from_dict(data, p, str(file))


# ------------------------------------------------------------------------------------------
# marks files
# ------------------------------------------------------------------------------------------
_MARKS_FIELDS = ("sketch", "image_size", "rigid", "joints", "points", "chains",
                 "camera_model", "scale", "decay", "robust", "refine_camera", "rigid_marks",
                 "joint_marks", "point_marks")


def read_marks_file(path: str | os.PathLike[str]) -> MarksUpdate:
    """Marks from a JSON or CSV file (chosen by extension).

    JSON::

        {"image_size": [512, 512],                  # optional: pixels of another size
         "rigid":  {"Pelvis": [256, 300], …},       # camera marks (paper §4.2)
         "joints": {"L_Wrist": [120, 80], …},       # posing marks (Algorithm 1)
         "points": [{"point": 1234, "xy": [90, 400]}, …],   # Algorithm 2
         "chains": [["L_Shoulder", "L_Elbow", "L_Wrist"]],  # optional
         "camera_model": "affine", "scale": null, "decay": null, "robust": false,
         "refine_camera": false}

    (``rigid_marks``/``joint_marks``/``point_marks`` are accepted as the field names of
    ``project.json``.) CSV: rows ``kind,name,x,y`` with kind ``rigid``, ``joint`` or
    ``point`` (a point's name is a vertex index or a surface point name); a header row
    ``kind,name,x,y`` is optional.
    """
    p = Path(path)
    if not p.is_file():
        raise ProjectError(f"{p}: no such marks file")
    suffix = p.suffix.lower()
    if suffix == ".json":
        return _marks_json(p)
    if suffix == ".csv":
        return _marks_csv(p)
    raise ProjectError(f"{p}: a marks file must be .json or .csv")


def _marks_json(p: Path) -> MarksUpdate:
    file = str(p)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ProjectError(f"{file}: not valid JSON ({exc})") from None
    f = _Fields(data, "", file, _MARKS_FIELDS)
    for a, b in (("rigid", "rigid_marks"), ("joints", "joint_marks"), ("points", "point_marks")):
        if f.has(a) and f.has(b):
            f.fail(f"give {a} or {b}, not both")
    rigid = _marks_from_json(f, "rigid" if f.has("rigid") else "rigid_marks")
    joints = _marks_from_json(f, "joints" if f.has("joints") else "joint_marks")
    points = _points_from_json(f, "points" if f.has("points") else "point_marks")
    decay = f.raw("decay")
    if decay is not None and not (isinstance(decay, bool) or (_is_num(decay) and decay > 0)):
        f.fail(f"decay must be null, true/false or a radius in metres, got {_short(decay)}")
    robust = f.raw("robust")
    if robust is not None and not isinstance(robust, bool):
        f.fail(f"robust must be true or false, got {_kind(robust)}")
    refine = f.raw("refine_camera")
    if refine is not None and not isinstance(refine, bool):
        f.fail(f"refine_camera must be true or false, got {_kind(refine)}")
    up = MarksUpdate(rigid, joints, points, _chains_from_json(f, "chains"),
                     f.str_("camera_model", None, choices=CAMERA_MODELS),
                     f.num("scale", positive=True), decay, robust, f.size("image_size"),
                     refine)
    if up.count == 0 and up.chains is None and up.camera_model is None:
        f.fail("the file holds no marks (rigid, joints or points)")
    return up


def _marks_csv(p: Path) -> MarksUpdate:
    rigid: dict[str, tuple[float, float]] = {}
    joints: dict[str, tuple[float, float]] = {}
    points: list[tuple[PointSpec, tuple[float, float]]] = []
    try:
        rows = list(csv.reader(io.StringIO(p.read_text(encoding="utf-8"))))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ProjectError(f"{p}: cannot read it as CSV ({exc})") from None
    for n, row in enumerate(rows, start=1):
        row = [c.strip() for c in row]
        if not row or not any(row) or row[0].startswith("#"):
            continue
        if n == 1 and [c.lower() for c in row[:4]] == ["kind", "name", "x", "y"]:
            continue
        if len(row) != 4:
            raise ProjectError(f"{p}: line {n}: expected 4 columns kind,name,x,y, got "
                               f"{len(row)}")
        kind, name, xs, ys = row
        try:
            xy = (float(xs), float(ys))
        except ValueError:
            raise ProjectError(f"{p}: line {n}: x and y must be numbers, got {xs!r}, {ys!r}"
                               ) from None
        if not all(math.isfinite(c) for c in xy):
            raise ProjectError(f"{p}: line {n}: x and y must be finite")
        kind = kind.lower()
        if kind == "rigid":
            rigid[name] = xy
        elif kind == "joint":
            joints[name] = xy
        elif kind == "point":
            points.append((int(name) if re.fullmatch(r"\d+", name) else name, xy))
        else:
            raise ProjectError(f"{p}: line {n}: kind must be rigid, joint or point, got "
                               f"{kind!r}")
    if not (rigid or joints or points):
        raise ProjectError(f"{p}: the file holds no marks (rows kind,name,x,y)")
    return MarksUpdate(rigid, joints, points)


# ------------------------------------------------------------------------------------------
# small helpers
# ------------------------------------------------------------------------------------------
def _exif_turned(path: Path) -> bool:
    """True when a JPEG's EXIF orientation turns it a quarter (a phone photo or some scans):
    viewers, and :func:`vdanim.render.read_png`, show it with width and height swapped."""
    try:
        from PIL import Image

        with Image.open(path) as im:
            return im.getexif().get(0x0112, 1) in (5, 6, 7, 8)
    except (ImportError, OSError, ValueError):
        return False


def image_size(path: str | os.PathLike[str]) -> tuple[int, int]:
    """(width, height) of a PNG or JPEG file as a viewer shows it (its EXIF orientation
    applied), read from its header."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            head = fh.read(32)
            if head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR":
                w, h = struct.unpack(">II", head[16:24])
                return int(w), int(h)
            if head[:2] == b"\xff\xd8":
                fh.seek(2)
                while True:
                    b = fh.read(1)
                    while b and b != b"\xff":
                        b = fh.read(1)
                    while b == b"\xff":
                        b = fh.read(1)
                    if not b:
                        break
                    marker = b[0]
                    if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
                        continue
                    seg = fh.read(2)
                    if len(seg) < 2:
                        break
                    length = struct.unpack(">H", seg)[0]
                    if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
                        data = fh.read(5)
                        h, w = struct.unpack(">HH", data[1:5])
                        if _exif_turned(p):   # shown turned a quarter: as a viewer shows it
                            w, h = h, w
                        return int(w), int(h)
                    fh.seek(length - 2, 1)
    except OSError as exc:
        raise ProjectError(f"{p}: cannot read it ({exc})") from None
    raise ProjectError(f"{p}: not a PNG or JPEG image (or a damaged one)")


def _dumps(d: Any) -> bytes:
    return (json.dumps(d, indent=1, allow_nan=False) + "\n").encode()


def _reprojection(cam: Any, X: np.ndarray, x: Sequence[Sequence[float]]) -> list[float]:
    return [float(r) for r in np.linalg.norm(np.asarray(cam.project(X)) - np.asarray(x, float),
                                             axis=1)]


def _point_label(p: PointSpec) -> str:
    if isinstance(p, tuple):
        return f"face {p[0]} {tuple(round(b, 3) for b in p[1])}"
    return f"vertex {p}" if isinstance(p, int) else str(p)


def _check_mark_names(ch: Any, marks: Mapping[str, Any], what: str, *,
                      joints_only: bool = False) -> None:
    known = set(ch.skeleton.names) | (set() if joints_only else set(ch.surface_points.names))
    for n in marks:
        if n not in known:
            near = difflib.get_close_matches(n, sorted(known), n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            kind = "joint" if joints_only else "joint or surface point"
            raise ProjectError(f"{what} {n!r} is not a {kind} of the character{hint}")
