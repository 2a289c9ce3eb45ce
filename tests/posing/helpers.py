"""Seeded ground truth shared by the posing tests: the mannequin's marks, cameras of the four
models, a seeded pose and its noisy marks, and the error measures. Not a conftest: import what
you need (``from .helpers import ...``)."""

from __future__ import annotations

import numpy as np

from vdanim.camera import Camera
from vdanim.pose import Pose

MARKS = ["Pelvis", "L_Hip", "R_Hip", "Spine1", "Spine3", "Neck", "Head", "L_Collar",
         "R_Collar", "L_Shoulder", "R_Shoulder", "L_Elbow", "R_Elbow", "L_Wrist", "R_Wrist",
         "L_Knee", "R_Knee", "L_Ankle", "R_Ankle", "L_Foot", "R_Foot"]
# the torso is left at rest in the ground truth, so these marks are rigid
RIGID = ["Pelvis", "L_Hip", "R_Hip", "Spine1", "Spine3", "Neck", "Head", "L_Collar", "R_Collar",
         "L_Shoulder", "R_Shoulder"]
POSED = ["L_Hip", "R_Hip", "L_Knee", "R_Knee", "L_Ankle", "R_Ankle", "L_Shoulder", "R_Shoulder",
         "L_Elbow", "R_Elbow"]
SIGMA = 0.3  # pixel noise per coordinate
POSED_MARKS = [n for n in MARKS if n not in RIGID]  # the limb marks


def cameras():
    target = (0.0, 1.0, 0.0)
    return {
        "projective": Camera.look_at(eye=(1.5, 1.6, 3.0), target=target, focal_px=1200),
        "affine": Camera.affine_look_at((0.4, 0.3, 1.0), target, scale=400, model="affine"),
        "weak_perspective": Camera.affine_look_at((-0.6, 0.2, 1.0), target, scale=400,
                                                  model="weak_perspective"),
        "orthographic": Camera.affine_look_at((0.3, -0.1, 1.0), target, scale=400,
                                              model="orthographic"),
    }


def start_cameras():
    """Cameras a little off cameras(): a few pixels at the marks."""
    return {
        "projective": Camera.look_at(eye=(1.45, 1.65, 3.1), target=(0.02, 1.0, 0.0),
                                     focal_px=1150),
        "affine": Camera.affine_look_at((0.42, 0.28, 1.0), (0.0, 1.01, 0.0), scale=390,
                                        model="affine"),
        "weak_perspective": Camera.affine_look_at((-0.58, 0.22, 1.0), (0.0, 1.01, 0.0),
                                                  scale=390, model="weak_perspective"),
        "orthographic": Camera.affine_look_at((0.32, -0.08, 1.0), (0.01, 1.0, 0.0), scale=400,
                                              model="orthographic"),
    }


def mesh_points(ch) -> dict[str, np.ndarray]:
    """Rigid mesh points off the joints' near-plane: the front and back of the chest, the face."""
    V = ch.vertices
    torso = np.flatnonzero((V[:, 1] > 1.0) & (V[:, 1] < 1.45) & (np.abs(V[:, 0]) < 0.12))
    head = np.flatnonzero(V[:, 1] > 1.5)
    return {"chest": V[torso[np.argmax(V[torso, 2])]], "back": V[torso[np.argmin(V[torso, 2])]],
            "face": V[head[np.argmax(V[head, 2])]]}


def ground_truth(sk, posed, scale, seed):
    rng = np.random.default_rng(seed)
    truth = Pose.rest(sk)
    truth.rotations[sk.indices(posed)] = rng.normal(scale=scale, size=(len(posed), 3))
    return truth, rng


# Every seed of SEEDS is used; none is picked. A bone seen side-on (nearly in the image plane)
# projects the same whether it leans toward or away from the camera: the depth of its far end
# is genuinely ambiguous, and posing from the rest pose (a T-pose) finds the branch on the rest
# pose's side. depth_margin says, per marked joint, how far every posed bone above it is from
# that ambiguity; the full-3D checks apply to the joints where it is at least MARGIN_DEG. (At
# 10° a 0.27 m upper arm projects 4 mm shorter than its length, a few σ of pixel noise; at 5°
# only 1 mm, and noise can then make its ray unreachable and flip it.)
SEEDS = range(16)
MARGIN_DEG = 10.0
MODELS = ["projective", "affine", "weak_perspective", "orthographic"]


def depth_margin(sk, X_true, cam, joints, posed) -> np.ndarray:
    """(len(joints),) degrees: for each joint, the smallest over the posed bones between it
    and the rigid torso of the angle by which the bone leans out of the image plane (the plane
    across the line of sight at the bone's far end) — the smaller of that angle in the true
    pose and in the rest pose, negative when the two lean opposite ways (one toward the
    camera, one away). 90 for a joint no posed bone moves."""
    posed = set(sk.indices(posed).tolist())
    R = sk.rest_positions
    out = np.full(len(joints), 90.0)
    for k, name in enumerate(joints):
        j = sk.index(name)
        while sk.parents[j] >= 0:
            a = int(sk.parents[j])
            if a in posed:
                _, f = cam.ray(cam.project(X_true[j])[None])
                bt = (X_true[j] - X_true[a]) / np.linalg.norm(X_true[j] - X_true[a])
                br = (R[j] - R[a]) / np.linalg.norm(R[j] - R[a])
                st, sr = float(bt @ f[0]), float(br @ f[0])
                m = np.degrees(np.arcsin(min(abs(st), abs(sr))))
                out[k] = min(out[k], m if st * sr > 0 else -m)
            j = a
    return out


def seeded_sketch(ch, cam, posed, pose_scale, seed, points=None):
    """A seeded ground truth: the pose (posed joints ~ N(0, pose_scale) rad per axis), its
    joints (J, 3), and marks of MARKS (and of ``points``) by ``cam`` with σ = SIGMA px noise."""
    sk = ch.skeleton
    truth, rng = ground_truth(sk, posed, pose_scale, seed)
    X = sk.joint_positions(truth)
    marks = {n: cam.project(X[sk.index(n)]) + rng.normal(scale=SIGMA, size=2) for n in MARKS}
    marks.update({k: cam.project(p) + rng.normal(scale=SIGMA, size=2)
                  for k, p in (points or {}).items()})
    return truth, X, marks


def pose_errors(sk, cam_true, X_true, pose):
    """(3D error, error across the true line of sight) (len(MARKS),) metres, per mark."""
    idx = sk.indices(MARKS)
    Xr = sk.joint_positions(pose)[idx]
    _, f = cam_true.ray(cam_true.project(X_true[idx]))
    d = Xr - X_true[idx]
    across = np.linalg.norm(d - np.sum(d * f, axis=1, keepdims=True) * f, axis=1)
    return np.linalg.norm(d, axis=1), across
