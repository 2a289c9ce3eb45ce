"""Marks files: the marks of a sketch read from a file another tool (or a person) wrote —
vdanim's own JSON and CSV — as a :class:`MarksUpdate` that
:meth:`vdanim.project.Project.set_marks` merges into the sketch.
"""

from __future__ import annotations

import csv
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from vdanim.io.files import read_regular
from vdanim.io.jsonfile import read_json
from vdanim.project.keypoints import KeypointMap, detect, read_keypoints
from vdanim.project.schema import (
    CAMERA_MODELS,
    Fields,
    PointSpec,
    ProjectError,
    chains_from_json,
    is_num,
    kind_of,
    marks_from_json,
    points_from_json,
    short,
    view_from_json,
    view_tolerance_from_json,
)

__all__ = ["MarksUpdate", "read_marks_file", "MAX_MARKS_BYTES"]

#: the largest marks file read
MAX_MARKS_BYTES = 64 << 20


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
    threshold: float | None = None
    view: str | list[float] | None = None
    view_tolerance_deg: float | None = None
    stretch: bool | None = None
    noise_px: float | None = None
    silhouette: bool | None = None
    #: where the marks came from: "vdanim" (JSON/CSV), "coco", "openpose-body25" …
    format: str = "vdanim"
    #: keypoints of a COCO/OpenPose file that the mapping has no joint for (left out)
    unmapped: tuple[str, ...] = ()
    #: a keypoint file's person read, and how many it holds
    person: int = 0
    people: int = 1

    @property
    def count(self) -> int:
        return len(self.rigid) + len(self.joints) + len(self.points)



_MARKS_FIELDS = ("sketch", "image_size", "rigid", "joints", "points", "chains",
                 "camera_model", "scale", "decay", "robust", "threshold", "refine_camera",
                 "view", "view_tolerance_deg", "stretch", "noise_px", "silhouette",
                 "rigid_marks", "joint_marks", "point_marks")


def read_marks_file(path: str | os.PathLike[str], *, mapping: KeypointMap | None = None,
                    person: int | None = None) -> MarksUpdate:
    """Marks from a JSON or CSV file (chosen by extension): vdanim's own, or a COCO keypoint
    or OpenPose JSON (:mod:`vdanim.project.keypoints`) read through ``mapping`` (keypoint →
    joint; the mannequin's is built in: ``keypoints.MANNEQUIN_MAP``), ``person`` choosing among
    several people (default: the one with the most keypoints).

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
    ``kind,name,x,y`` is optional; blank lines and ``#`` comments (a line starting with ``#``,
    or the rest of a line after an unquoted ``#``) are skipped.
    """
    p = Path(path)
    if not p.is_file():
        raise ProjectError(f"{p}: no such marks file")
    suffix = p.suffix.lower()
    if suffix == ".json":
        return _marks_json(p, mapping, person)
    if suffix == ".csv":
        return _marks_csv(p)
    raise ProjectError(f"{p}: a marks file must be .json or .csv")


def _marks_json(p: Path, mapping: KeypointMap | None, person: int | None) -> MarksUpdate:
    file = str(p)
    data = read_json(p, max_bytes=MAX_MARKS_BYTES, error=ProjectError)
    if detect(data) is not None:
        if mapping is None:
            raise ProjectError(f"{file}: a {detect(data)} keypoint file needs a keypoint → joint "
                               "mapping for this character; give one with --mapping FILE "
                               "(docs/cli.md, \"Marks files\")")
        kp = read_keypoints(data, file, mapping, person=person)
        rigid = {n: xy for n, xy in kp.marks.items() if n in kp.rigid}
        joints = {n: xy for n, xy in kp.marks.items() if n not in kp.rigid}
        return MarksUpdate(rigid, joints, image_size=kp.image_size, format=kp.format,
                           unmapped=kp.unmapped, person=kp.person, people=kp.people)
    f = Fields(data, "", file, _MARKS_FIELDS)
    for a, b in (("rigid", "rigid_marks"), ("joints", "joint_marks"), ("points", "point_marks")):
        if f.has(a) and f.has(b):
            f.fail(f"give {a} or {b}, not both")
    rigid = marks_from_json(f, "rigid" if f.has("rigid") else "rigid_marks")
    joints = marks_from_json(f, "joints" if f.has("joints") else "joint_marks")
    points = points_from_json(f, "points" if f.has("points") else "point_marks")
    decay = f.raw("decay")
    if decay is not None and not (isinstance(decay, bool) or (is_num(decay) and decay > 0)):
        f.fail(f"decay must be null, true/false or a radius in metres, got {short(decay)}")
    def flag(key: str) -> bool | None:   # an optional true/false (null: not given)
        v = f.raw(key)
        if v is not None and not isinstance(v, bool):
            f.fail(f"{key} must be true or false, got {kind_of(v)}")
        return v

    robust, refine, stretch, silhouette = (flag(k) for k in ("robust", "refine_camera",
                                                             "stretch", "silhouette"))
    up = MarksUpdate(rigid, joints, points, chains_from_json(f, "chains"),
                     f.str_("camera_model", None, choices=CAMERA_MODELS),
                     f.num("scale", positive=True), decay, robust, f.size("image_size"),
                     refine, f.num("threshold", positive=True), view_from_json(f, "view"),
                     view_tolerance_from_json(f, "view_tolerance_deg")
                     if f.has("view_tolerance_deg") else None, stretch,
                     f.num("noise_px", positive=True), silhouette)
    if (up.count == 0 and up.chains is None and up.camera_model is None
            and up.silhouette is None):
        f.fail("the file holds no marks (rigid, joints or points)")
    return up


def _marks_csv(p: Path) -> MarksUpdate:
    rigid: dict[str, tuple[float, float]] = {}
    joints: dict[str, tuple[float, float]] = {}
    points: list[tuple[PointSpec, tuple[float, float]]] = []
    raw = read_regular(p, what=str(p), max_bytes=MAX_MARKS_BYTES, error=ProjectError)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ProjectError(f"{p}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                           f"{exc.start}); save it as UTF-8") from None
    first = True
    for n, line in enumerate(text.splitlines(), start=1):
        try:
            row = [c.strip() for c in next(csv.reader([_uncommented(line)]), [])]
        except csv.Error as exc:
            raise ProjectError(f"{p}: line {n}: cannot read it as CSV ({exc})") from None
        if not row or not any(row):
            continue
        if first and [c.lower() for c in row[:4]] == ["kind", "name", "x", "y"]:
            first = False
            continue
        first = False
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




def _uncommented(line: str) -> str:
    """``line`` up to its first ``#`` outside double quotes (a CSV comment)."""
    quoted = False
    for i, c in enumerate(line):
        if c == '"':
            quoted = not quoted
        elif c == "#" and not quoted:
            return line[:i]
    return line
