"""A small synthetic project on the mannequin, with known cameras and poses: the ground truth
of the project and CLI tests."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np

from _common import RIGID_TORSO, load_mannequin
from vdanim.camera import Camera
from vdanim.cli import main
from vdanim.pose import Pose

RIGID = RIGID_TORSO
SIZE = (400, 300)
#: sketch name → camera eye offset from the root (metres)
EYES = {"front": (0.8, 0.4, 3.0), "left": (3.0, 0.5, -0.5), "top": (0.3, 3.0, 0.4),
        "back": (0.5, -0.3, -3.0)}
POINT_VERTEX = 200
POINT_SHIFT = (3.0, -2.0)   # pixels the point mark is off the posed mesh: a deformation

def mannequin():
    """The bundled mannequin, loaded once per process."""
    return load_mannequin()


def write_png(path: Path, size=SIZE) -> Path:
    """A blank PNG (written with the standard library only)."""
    import struct
    import zlib

    w, h = size
    raw = b"".join(b"\x00" + b"\xff" * (3 * w) for _ in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
    path.write_bytes(png)
    return path


def truth(name: str):
    """(camera, pose) of a synthetic sketch."""
    ch = mannequin()
    sk = ch.skeleton
    root = sk.rest_positions[0]
    cam = Camera.look_at(root + np.asarray(EYES[name]), root, focal_px=500, image_size=SIZE)
    pose = Pose.rest(sk)
    k = list(EYES).index(name)
    pose.rotations[sk.index("L_Elbow")] = [0.0, 0.0, 0.3 + 0.3 * k]
    return cam, pose


def marks_for(name: str, noise: float = 0.0, seed: int = 0) -> dict:
    """The marks file (JSON-ready dict) of a synthetic sketch."""
    ch = mannequin()
    cam, pose = truth(name)
    rng = np.random.default_rng(seed)
    x = cam.project(ch.marker_positions(RIGID)) + rng.normal(0, noise, (len(RIGID), 2))
    wrist = cam.project(ch.marker_positions(["L_Wrist"], pose))[0]
    posed = ch.posed_vertices(pose)
    pt = cam.project(posed[[POINT_VERTEX]])[0] + np.asarray(POINT_SHIFT)
    return {"image_size": list(SIZE),
            "rigid": {n: [float(a), float(b)] for n, (a, b) in zip(RIGID, x, strict=True)},
            "joints": {"L_Wrist": [float(wrist[0]), float(wrist[1])]},
            "points": [{"point": POINT_VERTEX, "xy": [float(pt[0]), float(pt[1])]}]}


def write_marks(folder: Path, name: str, **kw) -> Path:
    p = folder / f"{name}_marks.json"
    p.write_text(json.dumps(marks_for(name, **kw)))
    return p


# -- the tutorial's scene: the Khronos RiggedFigure, two drawings of it ----------------------
TUTORIAL_RIGID = ["torso_joint_1", "torso_joint_2", "torso_joint_3", "neck_joint_1",
                  "neck_joint_2", "arm_joint_L_1", "arm_joint_R_1", "leg_joint_L_1",
                  "leg_joint_R_1", "leg_joint_L_3", "leg_joint_R_3"]
TUTORIAL_VIEWS = {
    # sketch: (viewpoint, {joint: rotation vector about the rest pose's world axes}, chains)
    "wave": ((0.3, 0.15, 1.0),
             {"arm_joint_R_1": [0.0, 0.0, -1.5], "arm_joint_R_2": [0.0, 0.0, -0.6]},
             [["arm_joint_R_1", "arm_joint_R_2"], ["arm_joint_R_2", "arm_joint_R_3"]]),
    "side": ((1.0, 0.2, -0.25),
             {"leg_joint_L_1": [-0.6, 0.0, 0.0], "leg_joint_L_2": [0.7, 0.0, 0.0]},
             [["leg_joint_L_1", "leg_joint_L_2"], ["leg_joint_L_2", "leg_joint_L_3"]]),
}
TUTORIAL_SIZE = (480, 480)


def tutorial_scene(ch, name):
    """(camera, pose, marks dict) of one of the tutorial's drawings of ``ch``."""
    vp, rot, chains = TUTORIAL_VIEWS[name]
    sk = ch.skeleton
    root = sk.rest_positions[0]
    d = np.asarray(vp, float) / np.linalg.norm(vp)
    cam = Camera.affine_look_at(d, root, (0, 1, 0), 250.0, TUTORIAL_SIZE, "affine")
    pose = Pose.rest(sk)
    for j, w in rot.items():   # local exponential map of a rotation about world axes
        i = sk.index(j)
        pose.rotations[i] = sk.rest_world[i, :3, :3].T @ np.asarray(w, float)
    moved = list(dict.fromkeys(j for c in chains for j in c))
    rigid = [n for n in TUTORIAL_RIGID
             if np.linalg.norm(ch.marker_positions([n], pose) - ch.marker_positions([n])) < 1e-9]

    def px(names, p):
        return {n: [round(float(a), 1), round(float(b), 1)]
                for n, (a, b) in zip(names, cam.project(ch.marker_positions(names, p)),
                                     strict=True)}

    return cam, pose, {"rigid": px(rigid, pose), "joints": px(moved, pose), "chains": chains}


def run(*argv):
    """(exit code, stdout, stderr) of ``vdanim argv``, in this process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def run_json(*argv):
    """(exit code, parsed stdout, stderr) of ``vdanim argv --json``."""
    code, out, err = run(*argv, "--json")
    return code, json.loads(out), err


def one_line(err: str) -> str:
    """The one line a failing command printed on stderr (no traceback)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def one_sketch_project(base: Path) -> Path:
    """``base/proj``: a project made with the CLI, one sketch ("front") with exact marks."""
    root = base / "proj"
    assert run("new", root)[0] == 0
    assert run("add-sketch", root, write_png(base / "blank.png"), "--name", "front")[0] == 0
    assert run("mark", root, "front", write_marks(base, "front"))[0] == 0
    return root
