"""Squash and stretch (issue 10 item 4): ``fit_camera_and_pose(stretch=True)`` against the
plain fit, on sketches with known truth.

The generator: the mannequin's skeleton with other proportions — "exaggerated": wide
shoulders and hips (collar and shoulder bones ×1.3–1.35, hip bones ×1.3), short legs (thigh
and shin ×0.8); "random": symmetric bone scales e^N(0, 0.15) on the torso and limb bones;
"exact": the mannequin's own — its limbs turned mostly in the picture plane (a front drawing's
gestures: about the view axis σ 0.5 rad, out of it σ 0.12 rad; the torso at rest), seen from
azimuth U(−20°, 20°) and elevation U(−10°, 10°) through a weak-perspective or a perspective
camera (f = 1600 px at 4 m), 21 joint marks with 0.3 px noise. Both routes get the plain
mannequin, the torso marks as rigid, and (unless said) ``view="front"``.

Rows per case: viewpoint error median and p90 (°), the share over 30°, limb direction error
(median over the sketches of each sketch's median over the 8 limb bones, °), 2D residual RMS
(px), bone scale error (the worst |log| ratio over the marked bones, up to the common factor
of the body's size: relative to the neck), and time per sketch (ms, median) — each stretch
value beside the plain fit's as its baseline.
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np

from _common import row
from vdanim.camera import Camera, recover
from vdanim.io import load_character
from vdanim.pose import Pose
from vdanim.posing import fit_camera_and_pose, pose_to_sketch
from vdanim.stages import STRETCH_CAMERA_MODELS

MARKS = ["Pelvis", "L_Hip", "R_Hip", "Spine1", "Spine3", "Neck", "Head", "L_Collar",
         "R_Collar", "L_Shoulder", "R_Shoulder", "L_Elbow", "R_Elbow", "L_Wrist", "R_Wrist",
         "L_Knee", "R_Knee", "L_Ankle", "R_Ankle", "L_Foot", "R_Foot"]
RIGID = ["Pelvis", "L_Hip", "R_Hip", "Spine1", "Spine3", "Neck", "Head", "L_Collar", "R_Collar",
         "L_Shoulder", "R_Shoulder"]
POSED = ["L_Hip", "R_Hip", "L_Knee", "R_Knee", "L_Ankle", "R_Ankle", "L_Shoulder", "R_Shoulder",
         "L_Elbow", "R_Elbow"]
LIMBS = [("L_Hip", "L_Knee"), ("R_Hip", "R_Knee"), ("L_Knee", "L_Ankle"), ("R_Knee", "R_Ankle"),
         ("L_Shoulder", "L_Elbow"), ("R_Shoulder", "R_Elbow"), ("L_Elbow", "L_Wrist"),
         ("R_Elbow", "R_Wrist")]
EXAGGERATED = {"L_Shoulder": 1.35, "R_Shoulder": 1.35, "L_Collar": 1.3, "R_Collar": 1.3,
               "L_Hip": 1.3, "R_Hip": 1.3, "L_Knee": 0.8, "R_Knee": 0.8, "L_Ankle": 0.8,
               "R_Ankle": 0.8}
RANDOM_BONES = ["Spine1", "Neck", "Head", "Collar", "Shoulder", "Elbow", "Wrist", "Hip", "Knee",
                "Ankle"]
N_SKETCHES = 16


def _scales(sk, style: str, rng: np.random.Generator) -> np.ndarray:
    s = np.ones(sk.n_joints)
    if style == "exaggerated":
        for n, v in EXAGGERATED.items():
            s[sk.index(n)] = v
    elif style == "random":
        for b in RANDOM_BONES:
            v = float(np.exp(rng.normal(scale=0.15)))
            for n in ((b,) if b in sk.names else ("L_" + b, "R_" + b)):
                s[sk.index(n)] = v
    return s


def sketch(sk, seed: int, style: str, model: str):
    """(truth pose, viewpoint (3,), marks) of one generated sketch."""
    rng = np.random.default_rng(seed)
    truth = Pose.rest(sk)
    truth.rotations[sk.indices(POSED)] = rng.normal(scale=[0.12, 0.12, 0.5],
                                                    size=(len(POSED), 3))
    truth = truth.with_scales(_scales(sk, style, rng))
    az, el = np.radians(rng.uniform(-20, 20)), np.radians(rng.uniform(-10, 10))
    d = np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
    target = sk.rest_positions[0]
    if model == "perspective":
        cam = Camera.look_at(eye=target + 4.0 * d, target=target, focal_px=1600,
                             image_size=(1000, 1000))
    else:
        cam = Camera.affine_look_at(d, target, scale=400, model=model)
    x = np.asarray(cam.project(sk.joint_positions(truth)[sk.indices(MARKS)]))
    x = x + rng.normal(scale=0.3, size=x.shape)
    return truth, d, dict(zip(MARKS, x, strict=True))


def _measure(ch, res, truth, d) -> tuple[float, float, float, float]:
    """(viewpoint error °, median limb error °, residual RMS px, scale error)."""
    sk = ch.skeleton
    v = res.camera.viewpoint(sk.rest_positions[0])
    view = float(np.degrees(np.arccos(np.clip(v @ d, -1.0, 1.0))))
    Xt, Xf = sk.joint_positions(truth), sk.joint_positions(res.pose)
    limb = []
    for a, b in LIMBS:
        u = Xt[sk.index(b)] - Xt[sk.index(a)]
        w = Xf[sk.index(b)] - Xf[sk.index(a)]
        limb.append(np.degrees(np.arccos(np.clip(
            u @ w / np.linalg.norm(u) / np.linalg.norm(w), -1.0, 1.0))))
    seen = sk.indices(MARKS[1:])
    ref = sk.index("Neck")
    got = np.log(res.bone_scales[seen] / res.bone_scales[ref])
    want = np.log(truth.scale_factors[seen] / truth.scale_factors[ref])
    return view, float(np.median(limb)), res.rms, float(np.abs(got - want).max())


def _plain(ch, marks: dict, model: str, view):
    """The plain pipeline (the paper's): the camera from the rigid marks alone
    (``recover``, with the view hint), then Algorithm 1 through it."""
    sk = ch.skeleton
    root = sk.rest_positions[0]
    kw = {} if view is None else {"view": view, "view_origin": root}
    kw.update(_camera_options(model))
    cam = recover(np.array([marks[n] for n in RIGID]), sk.rest_positions[sk.indices(RIGID)],
                  model, **kw)
    joints = {n: marks[n] for n in MARKS if n not in RIGID}
    res = pose_to_sketch(ch, cam, joints, rigid=RIGID)
    r = np.asarray(cam.project(sk.joint_positions(res.pose)[sk.indices(MARKS)]))
    rms = float(np.sqrt(np.mean(np.sum((r - np.array([marks[n] for n in MARKS])) ** 2, axis=1))))
    return SimpleNamespace(camera=cam, pose=res.pose, rms=rms, bone_scales=np.ones(sk.n_joints))


def _camera_options(model: str) -> dict:
    """As the project's camera stage asks it: "auto" among the rotation models (a stretch
    sketch's), the other models as they are."""
    return {"candidates": STRETCH_CAMERA_MODELS} if model == "auto" else {}


def _fit(ch, marks: dict, model: str, view, stretch: bool):
    """``fit_camera_and_pose``; for "auto" the project's route: the camera stage's
    ``recover`` on the rigid marks (the rotation models), then the fit from that camera."""
    if model != "auto":
        return fit_camera_and_pose(ch, marks, model, RIGID, stretch=stretch, view=view)
    sk = ch.skeleton
    kw = {} if view is None else {"view": view, "view_origin": sk.rest_positions[0]}
    cam = recover(np.array([marks[n] for n in RIGID]), sk.rest_positions[sk.indices(RIGID)],
                  model, **kw, **_camera_options(model))
    return fit_camera_and_pose(ch, marks, None, RIGID, camera=cam, stretch=stretch, view=view)


def _case(ch, style: str, model: str, view, fit: str | None = None) -> list[dict]:
    """One case's rows: sketches drawn through ``model``'s camera, fitted as ``fit`` (default
    ``model``; "auto" is the project's default, choosing among the rotation models)."""
    sk = ch.skeleton
    drawn, model = model, fit or model
    out = {False: [], True: [], "plain": []}
    times = {False: [], True: [], "plain": []}
    # one untimed fit of each route first: the times are the steady per-sketch cost, not
    # the process's first calls (imports, the chain solvers' cache, numpy's first dispatch)
    _, _, marks = sketch(sk, 999, style, drawn)
    for st in (False, True, "plain"):
        (_plain(ch, marks, model, view) if st == "plain" else
         _fit(ch, marks, model, view, st))
    for seed in range(N_SKETCHES):
        truth, d, marks = sketch(sk, 1000 + seed, style, drawn)
        for st in (False, True, "plain"):
            t0 = time.perf_counter()
            res = (_plain(ch, marks, model, view) if st == "plain" else
                   _fit(ch, marks, model, view, st))
            times[st].append(time.perf_counter() - t0)
            out[st].append(_measure(ch, res, truth, d))
    a0, a1, ap = np.array(out[False]), np.array(out[True]), np.array(out["plain"])
    label = (f"stretch: {style}, {model}" + (f" (drawn {drawn})" if drawn != model else "")
             + f", view={view or 'none'}")
    note = f"{N_SKETCHES} sketches; baseline: the plain fit (stretch=False)"
    return [
        row(f"{label}, viewpoint median", np.median(a1[:, 0]), "deg", np.median(a0[:, 0]), note),
        row(f"{label}, viewpoint p90", np.percentile(a1[:, 0], 90), "deg",
            np.percentile(a0[:, 0], 90), note),
        row(f"{label}, share over 30°", np.mean(a1[:, 0] > 30) * 100, "%",
            np.mean(a0[:, 0] > 30) * 100, note),
        row(f"{label}, limb direction median", np.median(a1[:, 1]), "deg", np.median(a0[:, 1]),
            note),
        row(f"{label}, residual RMS median", np.median(a1[:, 2]), "px", np.median(a0[:, 2]),
            note),
        row(f"{label}, scale error median", np.median(a1[:, 3]), "log", np.median(a0[:, 3]),
            note + "; |log| of the fitted/true bone scale ratios to the neck's, worst bone"),
        row(f"{label}, time per sketch", np.median(times[True]) * 1e3, "ms",
            np.median(times[False]) * 1e3, note + "; median wall time (goal ≤ 50 ms)"),
        # the paper's pipeline (camera from the rigid marks, then Algorithm 1) beside the
        # joint fit, as the route a drawing took before
        row(f"{label}, plain pipeline: viewpoint median", np.median(ap[:, 0]), "deg",
            np.median(a0[:, 0]), "baseline: the joint fit (stretch=False)"),
        row(f"{label}, plain pipeline: share over 30°", np.mean(ap[:, 0] > 30) * 100, "%",
            np.mean(a0[:, 0] > 30) * 100, "baseline: the joint fit"),
        row(f"{label}, plain pipeline: limb direction median", np.median(ap[:, 1]), "deg",
            np.median(a0[:, 1]), "baseline: the joint fit"),
        row(f"{label}, plain pipeline: residual RMS median", np.median(ap[:, 2]), "px",
            np.median(a0[:, 2]), "baseline: the joint fit"),
    ]


def run() -> list[dict]:
    ch = load_character("mannequin")
    rows = []
    for style, model, view, fit in (("exaggerated", "weak_perspective", "front", None),
                                    ("exaggerated", "weak_perspective", "front", "auto"),
                                    ("exaggerated", "perspective", "front", None),
                                    ("random", "weak_perspective", "front", None),
                                    ("exact", "weak_perspective", "front", None),
                                    ("exaggerated", "weak_perspective", None, None)):
        rows += _case(ch, style, model, view, fit)
    return rows
