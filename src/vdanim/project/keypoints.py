"""Marks from where they already are: the keypoint files that annotation tools and pose
estimators write — COCO keypoint JSON (17 body keypoints) and OpenPose JSON (BODY_25 or
COCO-18) — turned into marks through a keypoint → joint mapping.

The mapping is built in for the bundled mannequin (:data:`MANNEQUIN_MAP`); for any other
character it is a small JSON file::

    {"map":   {"left_shoulder": "arm_joint_L_1", "left_hip": "leg_joint_L_1", ...},
     "rigid": ["leg_joint_L_1", "leg_joint_R_1", ...]}      # optional: the camera marks

A keypoint the mapping does not name is never guessed: it is left out and listed
(:attr:`Keypoints.unmapped`). Which marks are *rigid* (the camera's, paper §4.2): the
mapping's ``rigid`` list, by default the torso — pelvis, hips, shoulders, neck — of the
drawing; the others are joint marks for posing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from vdanim.project.schema import ProjectError

__all__ = ["COCO_17", "OPENPOSE_BODY_25", "OPENPOSE_COCO_18", "MANNEQUIN_MAP",
           "MANNEQUIN_RIGID", "Keypoints", "KeypointMap", "detect", "read_keypoints",
           "read_mapping"]

#: COCO's 17 body keypoints, in the file's order
COCO_17 = ("nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder",
           "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
           "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle")
#: OpenPose BODY_25 (pose_keypoints_2d of 75 numbers)
OPENPOSE_BODY_25 = ("Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow",
                    "LWrist", "MidHip", "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle",
                    "REye", "LEye", "REar", "LEar", "LBigToe", "LSmallToe", "LHeel",
                    "RBigToe", "RSmallToe", "RHeel")
#: OpenPose COCO-18 (54 numbers)
OPENPOSE_COCO_18 = ("Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow",
                    "LWrist", "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye",
                    "LEye", "REar", "LEar")

#: the mannequin's joints for the keypoints that have one (left = the person's left, as the
#: mannequin's L_ is the character's own left); face keypoints have no joint and are listed
MANNEQUIN_MAP: Mapping[str, str] = {
    "left_shoulder": "L_Shoulder", "right_shoulder": "R_Shoulder",
    "left_elbow": "L_Elbow", "right_elbow": "R_Elbow",
    "left_wrist": "L_Wrist", "right_wrist": "R_Wrist",
    "left_hip": "L_Hip", "right_hip": "R_Hip", "left_knee": "L_Knee", "right_knee": "R_Knee",
    "left_ankle": "L_Ankle", "right_ankle": "R_Ankle",
    "Neck": "Neck", "MidHip": "Pelvis",
    "LShoulder": "L_Shoulder", "RShoulder": "R_Shoulder", "LElbow": "L_Elbow",
    "RElbow": "R_Elbow", "LWrist": "L_Wrist", "RWrist": "R_Wrist", "LHip": "L_Hip",
    "RHip": "R_Hip", "LKnee": "L_Knee", "RKnee": "R_Knee", "LAnkle": "L_Ankle",
    "RAnkle": "R_Ankle", "LBigToe": "L_Foot", "RBigToe": "R_Foot",
}
#: the mannequin's torso joints that are rigid marks by default
MANNEQUIN_RIGID = ("Pelvis", "L_Hip", "R_Hip", "Neck", "L_Shoulder", "R_Shoulder")


@dataclass(frozen=True)
class KeypointMap:
    """keypoint name → joint name, and which joints are rigid (camera) marks."""

    map: Mapping[str, str]
    rigid: tuple[str, ...]


@dataclass(frozen=True)
class Keypoints:
    """What a keypoint file gave: ``format`` ("coco", "openpose-body25", "openpose-coco18"),
    ``marks`` {joint: (x, y)} (pixels), ``rigid`` (the joints among them that are camera
    marks), ``unmapped`` (keypoints present in the file that the mapping does not name),
    ``image_size`` (from a COCO file's image entry, or None) and ``person`` (which
    annotation / person was read)."""

    format: str
    marks: dict[str, tuple[float, float]]
    rigid: tuple[str, ...]
    unmapped: tuple[str, ...] = ()
    image_size: tuple[int, int] | None = None
    person: int = 0
    people: int = 1
    skipped: tuple[str, ...] = field(default=())


def detect(data: Any) -> str | None:
    """The keypoint format of a parsed JSON document, or None (vdanim's own marks JSON)."""
    if isinstance(data, Mapping):
        if isinstance(data.get("people"), list):
            return "openpose"
        if isinstance(data.get("annotations"), list) or (
                isinstance(data.get("keypoints"), list) and "rigid" not in data):
            return "coco"
    return None


def read_mapping(data: Any, where: str) -> KeypointMap:
    """A mapping file's content (parsed JSON): ``{"map": {keypoint: joint}, "rigid": [...]}``."""
    if not isinstance(data, Mapping) or not isinstance(data.get("map"), Mapping):
        raise ProjectError(f"{where}: a keypoint mapping must be a JSON object with \"map\": "
                           "{keypoint name: joint name} (and optionally \"rigid\": [joints])")
    unknown = sorted(set(data) - {"map", "rigid"})
    if unknown:
        raise ProjectError(f"{where}: unknown field(s) {', '.join(unknown)}; use map and rigid")
    m = {}
    for k, v in data["map"].items():
        if not isinstance(v, str) or not v:
            raise ProjectError(f"{where}: map[{k!r}] must be a joint name, got {v!r}")
        m[str(k)] = v
    rigid = data.get("rigid", [])
    if not isinstance(rigid, list) or not all(isinstance(r, str) for r in rigid):
        raise ProjectError(f"{where}: rigid must be a list of joint names")
    return KeypointMap(m, tuple(rigid))


def read_keypoints(data: Any, where: str, mapping: KeypointMap, *, person: int | None = None
                   ) -> Keypoints:
    """The marks of a COCO or OpenPose document (parsed JSON) through ``mapping``.

    person: which annotation (COCO) or person (OpenPose) to read; None — the one with the
    most keypoints (the file may hold several; the result says how many)."""
    fmt = detect(data)
    if fmt == "coco":
        people, names, size = _coco(data, where)
        label = "coco"
    elif fmt == "openpose":
        people, names, label = _openpose(data, where)
        size = None
    else:
        raise ProjectError(f"{where}: not a COCO or OpenPose keypoint file")
    if not people:
        raise ProjectError(f"{where}: the file holds no person's keypoints")
    if person is None:
        k = max(range(len(people)), key=lambda i: len(people[i]))
    else:
        if not 0 <= person < len(people):
            raise ProjectError(f"{where}: there is no person {person}; the file holds "
                               f"{len(people)}")
        k = person
    found = people[k]
    marks: dict[str, tuple[float, float]] = {}
    unmapped, clash = [], []
    for name in names:
        if name not in found:
            continue
        joint = mapping.map.get(name)
        if joint is None:
            unmapped.append(name)
        elif joint in marks:
            clash.append(f"{name} → {joint}")
        else:
            marks[joint] = found[name]
    if clash:
        raise ProjectError(f"{where}: the mapping sends two keypoints to one joint "
                           f"({', '.join(clash[:5])}); map each joint once")
    if not marks:
        shown = ", ".join(unmapped[:8]) + (" …" if len(unmapped) > 8 else "")
        raise ProjectError(f"{where}: no keypoint of the file maps to a joint (keypoints: "
                           f"{shown}); give a mapping file with --mapping")
    rigid = tuple(j for j in mapping.rigid if j in marks)
    return Keypoints(label, marks, rigid, tuple(unmapped), size, k, len(people))


def _xy(v: Any, where: str) -> tuple[float, float]:
    x, y = float(v[0]), float(v[1])
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ProjectError(f"{where}: a keypoint is not a finite number")
    return x, y


def _triples(values: Any, n: int, where: str) -> list[tuple[float, float, float]]:
    if (not isinstance(values, list) or len(values) != 3 * n
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)):
        raise ProjectError(f"{where} must be {3 * n} numbers (x, y, visibility or confidence "
                           f"for each of {n} keypoints)")
    return [(float(values[3 * i]), float(values[3 * i + 1]), float(values[3 * i + 2]))
            for i in range(n)]


def _coco(data: Mapping[str, Any], where: str
          ) -> tuple[list[dict[str, tuple[float, float]]], Sequence[str], tuple[int, int] | None]:
    names: Sequence[str] = COCO_17
    cats = data.get("categories")
    if isinstance(cats, list) and cats and isinstance(cats[0], Mapping) and isinstance(
            cats[0].get("keypoints"), list):
        names = [str(n) for n in cats[0]["keypoints"]]
    anns = data.get("annotations")
    if anns is None:                      # a single annotation object
        anns = [data]
    people = []
    for i, a in enumerate(anns):
        if not isinstance(a, Mapping) or "keypoints" not in a:
            raise ProjectError(f"{where}: annotations[{i}] has no keypoints")
        tri = _triples(a["keypoints"], len(names), f"{where}: annotations[{i}].keypoints")
        # COCO visibility: 0 not labelled (x = y = 0), 1 labelled but hidden, 2 visible
        people.append({n: _xy(t, where) for n, t in zip(names, tri, strict=True) if t[2] > 0})
    size = None
    imgs = data.get("images")
    if isinstance(imgs, list) and imgs and isinstance(imgs[0], Mapping):
        w, h = imgs[0].get("width"), imgs[0].get("height")
        if isinstance(w, int) and isinstance(h, int) and w > 0 and h > 0:
            size = (w, h)
    return people, names, size


def _openpose(data: Mapping[str, Any], where: str
              ) -> tuple[list[dict[str, tuple[float, float]]], Sequence[str], str]:
    people, names, label = [], OPENPOSE_BODY_25, "openpose-body25"
    for i, p in enumerate(data["people"]):
        values = p.get("pose_keypoints_2d") if isinstance(p, Mapping) else None
        if not isinstance(values, list):
            raise ProjectError(f"{where}: people[{i}] has no pose_keypoints_2d")
        if len(values) == 3 * len(OPENPOSE_COCO_18):
            names, label = OPENPOSE_COCO_18, "openpose-coco18"
        elif len(values) != 3 * len(OPENPOSE_BODY_25):
            raise ProjectError(f"{where}: people[{i}].pose_keypoints_2d has {len(values)} "
                               "numbers; BODY_25 has 75 and COCO-18 54")
        tri = _triples(values, len(names), f"{where}: people[{i}].pose_keypoints_2d")
        # OpenPose: confidence 0 where a keypoint was not found
        people.append({n: _xy(t, where) for n, t in zip(names, tri, strict=True) if t[2] > 0})
    return people, names, label
