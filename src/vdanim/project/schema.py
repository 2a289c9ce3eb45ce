"""The ``project.json`` schema: its constants, the field reader that names what is wrong
by its path (``sketches[2].rigid_marks['Pelvis']``), and the specs the file holds — the
character (:class:`CharacterSpec`), each sketch (:class:`SketchSpec`), the camera path, the
timeline, the render settings and the view sphere's options (checked here, turned into
objects by :mod:`vdanim.project.scene`).

The field reader (:class:`Fields`) is the one validator of every JSON file vdanim reads
(``project.json`` and marks files): JSON has its own types (a number, a string, an object),
and its messages name a field's path in the file, which the argument checks of
:mod:`vdanim.errors` (for Python callers) cannot.
"""

from __future__ import annotations

import difflib
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vdanim.camera import CAMERA_MODELS as FIT_CAMERA_MODELS
from vdanim.camera import MODELS, VIEWS, Camera
from vdanim.errors import InputError, VdanimError
from vdanim.pose import Pose
from vdanim.sketch import Sketch

FORMAT = "vdanim-project"
#: the schema this vdanim writes and the newest it reads
SCHEMA_VERSION = 1
PROJECT_FILE = "project.json"
CACHE_DIR = "cache"
SKETCH_DIR = "sketches"
CHARACTER_DIR = "character"
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
#: the camera models a sketch may ask for ("auto": chosen by GRIC) and the default
CAMERA_MODELS = MODELS
DEFAULT_CAMERA_MODEL = "auto"
#: the models of a rendering camera (a camera path)
PATH_CAMERA_MODELS = FIT_CAMERA_MODELS
#: named view hints of a sketch
VIEW_NAMES = tuple(VIEWS)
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
#: largest width or height (pixels) of a sketch or a render: far beyond any drawing (a 50 MP
#: sketch, the image reader's limit, is ~8660 × 5773) yet small enough that pixel arithmetic on
#: it stays exact and a size of 10³⁰ is refused here, not deep in a stage
MAX_SIZE_PX = 100_000
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


class ProjectError(InputError):
    """The project folder or its ``project.json`` is wrong; the message names the file and
    the field, and says what to do."""



# ------------------------------------------------------------------------------------------
# validation helpers: every error names the field as a path, e.g. sketches[2].rigid_marks
# ------------------------------------------------------------------------------------------
class Fields:
    """Typed reads from one JSON object at ``where`` (a field path), naming what is wrong."""

    def __init__(self, data: Any, where: str, file: str, allowed: Sequence[str]) -> None:
        self.file, self.where = file, where
        if not isinstance(data, Mapping):
            self.fail(f"{where or 'the file'} must be a JSON object, got {kind_of(data)}")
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
            self.fail(f"{self.path(key)} must be a string, got {kind_of(v)}")
        if choices is not None and v not in choices:
            self.fail(f"{self.path(key)} is {v!r}; choose one of {', '.join(choices)}")
        return v

    def num(self, key: str, default: float | None = None, *, required: bool = False,
            positive: bool = False) -> float | None:
        v = self.raw(key, default, required=required)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            self.fail(f"{self.path(key)} must be a finite number, got {kind_of(v)}")
        if positive and not v > 0:
            self.fail(f"{self.path(key)} must be positive, got {v}")
        return float(v)

    def relative_path(self, key: str) -> str | None:
        """A path of a file in the project: a relative path, ``/``-separated, with no ``..``
        part (every path in project.json stays inside the project's folder; symbolic links
        are checked when the file is used)."""
        v = self.str_(key)
        if v is None:
            return None
        if (not v or "\x00" in v or v.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:", v)
                or "://" in v or ".." in re.split(r"[/\\]", v)):
            self.fail(f"{self.path(key)} is {v!r}; a path in project.json must be relative to "
                      "the project folder and stay inside it (no absolute path, no '..'): "
                      "copy the file into the project")
        return v

    def bool_(self, key: str, default: bool = False) -> bool:
        v = self.raw(key, default)
        if not isinstance(v, bool):
            self.fail(f"{self.path(key)} must be true or false, got {kind_of(v)}")
        return v

    def xy(self, value: Any, where: str) -> tuple[float, float]:
        if (not isinstance(value, list | tuple) or len(value) != 2
                or not all(is_num(c) for c in value)):
            self.fail(f"{where} must be a pixel position [x, y], got {short(value)}")
        return float(value[0]), float(value[1])

    def size(self, key: str, *, required: bool = False) -> tuple[int, int] | None:
        v = self.raw(key, None, required=required)
        if v is None:
            return None
        if (not isinstance(v, list | tuple) or len(v) != 2
                or not all(isinstance(c, int) and not isinstance(c, bool) and c > 0 for c in v)):
            self.fail(f"{self.path(key)} must be [width, height] in pixels (positive integers), "
                      f"got {short(v)}")
        if max(v) > MAX_SIZE_PX:
            self.fail(f"{self.path(key)} is {short(v)} pixels, more than {MAX_SIZE_PX} on a side; "
                      "give the image's real size in pixels")
        return int(v[0]), int(v[1])


def is_num(v: Any) -> bool:
    return not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v)


def kind_of(v: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean",
            type(None): "null"}.get(type(v), type(v).__name__ if not is_num(v) else "a number")


def short(v: Any) -> str:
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


def point_to_json(p: PointSpec) -> Any:
    if isinstance(p, tuple):
        return {"face": int(p[0]), "barycentric": [float(b) for b in p[1]]}
    return p


def point_from_json(f: Fields, v: Any, where: str) -> PointSpec:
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
        g = Fields(v, where, f.file, ("face", "barycentric"))
        face = g.raw("face", required=True)
        bary = g.raw("barycentric", required=True)
        if not isinstance(face, int) or isinstance(face, bool) or face < 0:
            f.fail(f"{where}.face must be a face index ≥ 0, got {short(face)}")
        if not isinstance(bary, list) or len(bary) != 3 or not all(is_num(b) for b in bary):
            f.fail(f"{where}.barycentric must be three numbers, got {short(bary)}")
        return int(face), (float(bary[0]), float(bary[1]), float(bary[2]))
    f.fail(f"{where} must be a vertex index, a surface point name or "
           f"{{\"face\": f, \"barycentric\": [b0, b1, b2]}}, got {kind_of(v)}")
    raise AssertionError  # unreachable


def marks_from_json(f: Fields, key: str) -> dict[str, tuple[float, float]]:
    v = f.raw(key, {}) or {}
    if not isinstance(v, Mapping):
        f.fail(f"{f.path(key)} must be an object {{name: [x, y]}}, got {kind_of(v)}")
    return {str(k): f.xy(xy, f"{f.path(key)}[{k!r}]") for k, xy in v.items()}


def points_from_json(f: Fields, key: str) -> list[tuple[PointSpec, tuple[float, float]]]:
    v = f.raw(key, []) or []
    if not isinstance(v, list):
        f.fail(f"{f.path(key)} must be a list of {{\"point\": …, \"xy\": [x, y]}}, "
               f"got {kind_of(v)}")
    out = []
    for i, item in enumerate(v):
        where = f"{f.path(key)}[{i}]"
        g = Fields(item, where, f.file, ("point", "xy"))
        p = point_from_json(g, g.raw("point", required=True), f"{where}.point")
        out.append((p, g.xy(g.raw("xy", required=True), f"{where}.xy")))
    return out


def chains_from_json(f: Fields, key: str) -> list[list[str]] | None:
    v = f.raw(key)
    if v is None:
        return None
    if not isinstance(v, list) or not all(
            isinstance(c, list) and len(c) >= 2 and all(isinstance(j, str) for j in c) for c in v):
        f.fail(f"{f.path(key)} must be a list of chains, each a list of ≥ 2 joint names "
               "(chain root first, marked end effector last)")
    return [list(c) for c in v]


def view_from_json(f: Fields, key: str) -> str | list[float] | None:
    """A sketch's view hint: a named view or a viewpoint [x, y, z] (not zero)."""
    v = f.raw(key)
    if v is None:
        return None
    if isinstance(v, str):
        if v not in VIEW_NAMES:
            f.fail(f"{f.path(key)} is {v!r}; choose one of {', '.join(VIEW_NAMES)}, or give a "
                   "viewpoint [x, y, z]")
        return v
    if (not isinstance(v, list) or len(v) != 3 or not all(is_num(c) for c in v)
            or not any(c != 0 for c in v)):
        f.fail(f"{f.path(key)} must be a named view ({', '.join(VIEW_NAMES)}) or a non-zero "
               f"viewpoint [x, y, z], got {short(v)}")
    return [float(c) for c in v]


def view_tolerance_from_json(f: Fields, key: str) -> float:
    v = f.num(key, 30.0)
    if not 0 < v <= 180:
        f.fail(f"{f.path(key)} must be in (0, 180] degrees, got {v:g}")
    return v


@dataclass
class SketchSpec:
    """One sketch and what was clicked on it (see the module docstring for the fields)."""

    name: str
    size: tuple[int, int]
    image: str | None = None
    camera_model: str = DEFAULT_CAMERA_MODEL
    scale: float | None = None
    robust: bool = False
    threshold: float | None = None
    refine_camera: bool = False
    view: str | list[float] | None = None
    view_tolerance_deg: float = 30.0
    stretch: bool | None = None
    noise_px: float | None = None
    silhouette: bool = False
    rigid_marks: dict[str, tuple[float, float]] = field(default_factory=dict)
    joint_marks: dict[str, tuple[float, float]] = field(default_factory=dict)
    point_marks: list[tuple[PointSpec, tuple[float, float]]] = field(default_factory=list)
    chains: list[list[str]] | None = None
    decay: bool | float | None = None
    camera: dict[str, Any] | None = None
    pose: dict[str, Any] | None = None

    FIELDS = ("name", "image", "size", "camera_model", "scale", "robust", "threshold",
              "refine_camera", "view", "view_tolerance_deg", "stretch", "noise_px",
              "silhouette", "rigid_marks", "joint_marks", "point_marks", "chains", "decay",
              "camera", "pose")

    def sketch(self) -> Sketch:
        """The :class:`vdanim.sketch.Sketch` the stages run on, with this sketch's options
        (point names resolved by the DFFD layer; face/barycentric points as
        ``(face, (b0, b1, b2))``)."""
        return Sketch(self.size, dict(self.rigid_marks), dict(self.joint_marks),
                      list(self.point_marks), self.camera_model, self.image, self.scale,
                      robust=self.robust, threshold=self.threshold,
                      refine_camera=self.refine_camera, chains=self.chains, decay=self.decay,
                      view=tuple(self.view) if isinstance(self.view, list) else self.view,
                      view_tolerance_deg=self.view_tolerance_deg, stretch=self.stretch,
                      noise_px=self.noise_px, silhouette=self.silhouette)

    def hand_camera(self) -> Camera | None:
        """The hand-corrected camera, or None."""
        return None if self.camera is None else Camera.from_dict(self.camera)

    def hand_pose(self) -> Pose | None:
        """The hand-corrected pose, or None."""
        return None if self.pose is None else pose_from_dict(self.pose)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"name": self.name, "image": self.image, "size": list(self.size),
                             "camera_model": self.camera_model}
        if self.scale is not None:
            d["scale"] = self.scale
        if self.robust:
            d["robust"] = True
        if self.threshold is not None:
            d["threshold"] = self.threshold
        if self.refine_camera:
            d["refine_camera"] = True
        if self.view is not None:
            d["view"] = self.view
            d["view_tolerance_deg"] = self.view_tolerance_deg
        if self.stretch is not None:
            d["stretch"] = self.stretch
        if self.noise_px is not None:
            d["noise_px"] = self.noise_px
        if self.silhouette:
            d["silhouette"] = True
        d["rigid_marks"] = {k: list(v) for k, v in self.rigid_marks.items()}
        d["joint_marks"] = {k: list(v) for k, v in self.joint_marks.items()}
        d["point_marks"] = [{"point": point_to_json(p), "xy": list(xy)}
                            for p, xy in self.point_marks]
        for key in ("chains", "decay", "camera", "pose"):
            if getattr(self, key) is not None:
                d[key] = getattr(self, key)
        return d

    @classmethod
    def from_dict(cls, data: Any, where: str, file: str) -> SketchSpec:
        f = Fields(data, where, file, cls.FIELDS)
        name = f.str_("name", required=True)
        if not NAME_PATTERN.match(name):
            f.fail(f"{f.path('name')} {name!r} must be letters, digits, '_', '-' or '.' "
                   "(it names files in cache/)")
        model = f.str_("camera_model", DEFAULT_CAMERA_MODEL, choices=CAMERA_MODELS)
        scale = f.num("scale", positive=True)
        if scale is not None and model not in ("orthographic", "auto"):
            f.fail(f"{f.path('scale')} is only for an orthographic camera (or 'auto', where it "
                   f"makes orthographic a candidate); {model!r} estimates its own scale")
        view = view_from_json(f, "view")
        stretch = f.raw("stretch")
        if stretch is not None and not isinstance(stretch, bool):
            f.fail(f"{f.path('stretch')} must be true, false or null (null: on for an 'auto' "
                   f"sketch with joint marks), got {kind_of(stretch)}")
        if model == "orthographic" and scale is None:
            f.fail(f"{f.path('scale')} is missing: an orthographic camera needs its scale in "
                   "pixels per metre")
        if f.has("threshold") and not f.bool_("robust"):
            f.fail(f"{f.path('threshold')} is the robust camera fit's inlier threshold "
                   "(pixels): set robust to true, or drop the threshold")
        decay = f.raw("decay")
        if decay is not None and not (decay is True or decay is False or
                                      (is_num(decay) and decay > 0)):
            f.fail(f"{f.path('decay')} must be null, true/false or a radius in metres (> 0), "
                   f"got {short(decay)}")
        cam = f.raw("camera")
        if cam is not None:
            try:
                Camera.from_dict(cam)
            except VdanimError as exc:
                f.fail(f"{f.path('camera')}: {exc}")
        pose = f.raw("pose")
        if pose is not None:
            g = Fields(pose, f.path("pose"), file, ("root", "rotations"))
            for k in ("root", "rotations"):
                g.raw(k, required=True)
            try:
                pose_from_dict(pose)
            except (VdanimError, ValueError, TypeError) as exc:
                f.fail(f"{f.path('pose')}: {exc}")
        return cls(
            name=name, size=f.size("size", required=True), image=f.relative_path("image"),
            camera_model=model, scale=scale, robust=f.bool_("robust"),
            threshold=f.num("threshold", positive=True),
            refine_camera=f.bool_("refine_camera"), view=view,
            view_tolerance_deg=view_tolerance_from_json(f, "view_tolerance_deg"),
            stretch=stretch, noise_px=f.num("noise_px", positive=True),
            silhouette=f.bool_("silhouette"), rigid_marks=marks_from_json(f, "rigid_marks"),
            joint_marks=marks_from_json(f, "joint_marks"),
            point_marks=points_from_json(f, "point_marks"),
            chains=chains_from_json(f, "chains"), decay=decay, camera=cam, pose=pose,
        )


def pose_from_dict(data: Mapping[str, Any]) -> Pose:
    """A pose from its ``{root, rotations}`` dict, every entry finite."""
    p = Pose.from_dict(dict(data))
    if not (np.all(np.isfinite(p.root)) and np.all(np.isfinite(p.rotations))):
        raise InputError("pose has NaN or inf entries")
    return p


@dataclass
class CharacterSpec:
    """source: "mannequin" or a path relative to the project folder. skeleton: the skeleton
    JSON of a bare mesh. surface_points: {name: (face, (b0, b1, b2))} added to the character
    (marks on the mesh itself, paper §4.2). lattice: options of
    :func:`vdanim.lattice.build_lattice`. lattice_file: a lattice saved in the project
    (:func:`vdanim.io.lattice_npz.save_lattice`; the editor's hand edits: moved vertices,
    reassigned cell bones), used instead of building one; None builds it."""

    source: str
    skeleton: str | None = None
    surface_points: dict[str, tuple[int, tuple[float, float, float]]] = field(
        default_factory=dict)
    lattice: dict[str, Any] = field(default_factory=dict)
    lattice_file: str | None = None

    FIELDS = ("source", "skeleton", "surface_points", "lattice", "lattice_file")

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"source": self.source}
        if self.skeleton is not None:
            d["skeleton"] = self.skeleton
        if self.surface_points:
            d["surface_points"] = {k: point_to_json(v) for k, v in self.surface_points.items()}
        if self.lattice:
            d["lattice"] = dict(self.lattice)
        if self.lattice_file is not None:
            d["lattice_file"] = self.lattice_file
        return d

    @classmethod
    def from_dict(cls, data: Any, file: str) -> CharacterSpec:
        f = Fields(data, "character", file, cls.FIELDS)
        sp = f.raw("surface_points", {}) or {}
        if not isinstance(sp, Mapping):
            f.fail(f"character.surface_points must be an object {{name: {{face, barycentric}}}}, "
                   f"got {kind_of(sp)}")
        points = {}
        for k, v in sp.items():
            p = point_from_json(f, v, f"character.surface_points[{k!r}]")
            if not isinstance(p, tuple):
                f.fail(f"character.surface_points[{k!r}] must be {{\"face\": f, "
                       "\"barycentric\": [b0, b1, b2]}")
            points[str(k)] = p
        lat = f.raw("lattice", {}) or {}
        g = Fields(lat, "character.lattice", file, LATTICE_OPTIONS)
        for k in ("resolution", "dilation", "smoothing", "max_influences", "refine_boundaries"):
            v = g.raw(k)
            if v is not None and (not isinstance(v, int) or isinstance(v, bool) or v < 0):
                g.fail(f"character.lattice.{k} must be a whole number ≥ 0, got {short(v)}")
        v = g.raw("max_cells")
        if v is not None and (not isinstance(v, int) or isinstance(v, bool) or v < 1):
            g.fail(f"character.lattice.max_cells must be a whole number ≥ 1, got {short(v)}")
        g.num("cell_size", positive=True)
        g.num("refine_error", positive=True)   # null turns the refinement off
        g.bool_("fill", True)
        g.bool_("split_unrelated", False)
        g.str_("cell_bones", "auto", choices=("auto", "skin", "nearest"))
        g.str_("weights", "auto", choices=LATTICE_WEIGHTS)
        g.str_("separate", "auto", choices=LATTICE_SEPARATE)
        source = f.str_("source", required=True)
        if not source.strip().lower().startswith("mannequin"):
            f.relative_path("source")
        return cls(source, f.relative_path("skeleton"), points, dict(lat),
                   f.relative_path("lattice_file"))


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


def _check_vec3(f: Fields, key: str, *, allow_root: bool = False) -> None:
    v = f.raw(key)
    if v is None or (allow_root and v == "root"):
        return
    if not isinstance(v, list) or len(v) != 3 or not all(is_num(c) for c in v):
        extra = ' or "root"' if allow_root else ""
        f.fail(f"{f.path(key)} must be [x, y, z] in metres{extra}, got {short(v)}")


def check_camera_path(data: Any, file: str) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        raise ProjectError(f"{file}: camera_path must be an object, got {kind_of(data)}")
    if "keys" in data:
        f = Fields(data, "camera_path", file, ("keys", "interpolation", "model"))
        f.str_("interpolation", "smooth", choices=("smooth", "slerp"))
        f.str_("model", None, choices=PATH_CAMERA_MODELS)
        keys = f.raw("keys")
        if not isinstance(keys, list) or not keys:
            f.fail("camera_path.keys must be a non-empty list of camera keys")
        for i, k in enumerate(keys):
            g = Fields(k, f"camera_path.keys[{i}]", file, _KEY_FIELDS)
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
        raise ProjectError(f"{file}: camera_path.preset is {short(preset)}; choose one of "
                           f"{', '.join(PRESETS)}, or give camera_path.keys")
    f = Fields(data, "camera_path", file, _PATH_FIELDS[preset])
    for k in _PATH_FIELDS[preset]:
        if k in ("preset", "target", "model"):
            continue
        f.num(k, positive=k in ("radius", "duration", "fov_deg", "scale"))
    _check_vec3(f, "target", allow_root=True)
    f.str_("model", None, choices=PATH_CAMERA_MODELS)
    if f.has("fov_deg") and f.has("scale"):
        f.fail("camera_path: give fov_deg (projective) or scale (affine), not both")
    return dict(data)


def check_timeline(data: Any, file: str) -> dict[str, Any]:
    f = Fields(data, "timeline", file, ("segments", "mode", "fade"))
    f.str_("mode", None, choices=BLEND_MODES)
    f.num("fade", positive=True)
    segs = f.raw("segments", required=True)
    if not isinstance(segs, list) or not segs:
        f.fail("timeline.segments must be a non-empty list")
    for i, s in enumerate(segs):
        where = f"timeline.segments[{i}]"
        kind = s.get("kind") if isinstance(s, Mapping) else None
        if kind == "view_dependent":
            g = Fields(s, where, file, ("kind", "start", "end", "keyframes", "sharpness"))
            g.num("sharpness", positive=True)
            kfs = g.raw("keyframes")
            if kfs is not None:
                if not isinstance(kfs, list) or not kfs:
                    g.fail(f"{where}.keyframes must be a non-empty list")
                for j, kf in enumerate(kfs):
                    h = Fields(kf, f"{where}.keyframes[{j}]", file, ("time", "sketches"))
                    h.num("time", required=True)
                    sk = h.raw("sketches", required=True)
                    if not isinstance(sk, list) or not sk or not all(
                            isinstance(n, str) for n in sk):
                        h.fail(f"{where}.keyframes[{j}].sketches must be a non-empty list of "
                               "sketch names")
        elif kind == "ik":
            g = Fields(s, where, file, ("kind", "start", "end", "keys"))
            keys = g.raw("keys", required=True)
            if not isinstance(keys, list) or not keys:
                g.fail(f"{where}.keys must be a non-empty list of pose keys")
            for j, k in enumerate(keys):
                h = Fields(k, f"{where}.keys[{j}]", file, ("time", "sketch", "pose", "rest"))
                h.num("time", required=True)
                n_src = sum(1 for x in ("sketch", "pose") if h.has(x)) + int(
                    h.bool_("rest", False))
                if n_src != 1:
                    h.fail(f"{where}.keys[{j}] needs exactly one of \"sketch\" (its recovered "
                           "pose), \"pose\" ({root, rotations}) or \"rest\": true")
                h.str_("sketch")
        else:
            raise ProjectError(f"{file}: {where}.kind is {short(kind)}; use \"view_dependent\" "
                               "or \"ik\"")
        g.num("start", required=True)
        g.num("end", required=True)
        if not g.data["end"] > g.data["start"]:
            g.fail(f"{where}.end must be after {where}.start")
    return dict(data)


def check_render(data: Any, file: str) -> dict[str, Any]:
    f = Fields(data, "render", file, ("size", "fps", "style"))
    size = f.size("size")
    f.num("fps", positive=True)
    f.str_("style", None, choices=STYLES)
    out = dict(DEFAULT_RENDER)
    out.update({k: v for k, v in data.items() if v is not None})
    if size is not None:
        out["size"] = list(size)
    return out


def check_view_sphere(data: Any, file: str) -> dict[str, Any]:
    f = Fields(data, "view_sphere", file, ("sharpness", "sharpening", "mode"))
    f.num("sharpness", positive=True)
    f.str_("sharpening", None, choices=SHARPENINGS)
    f.str_("mode", None, choices=BLEND_MODES)
    return {"sharpness": 1.0, "sharpening": "angular", "mode": "vertex",
            **{k: v for k, v in data.items() if v is not None}}


