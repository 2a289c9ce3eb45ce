"""Test skeletons built from arrays: a small humanoid shaped like the mannequin (same joint
names for the body), and straight chains. Not a conftest: import what you need."""

from __future__ import annotations

import numpy as np

from vdanim.rotations import expmap_to_matrix
from vdanim.skeleton import Skeleton

# name, parent, offset from the parent at rest (world axes, metres): +Y up, facing +Z, T-pose
_HUMANOID = [
    ("Pelvis", None, (0.0, 1.0, 0.0)),
    ("L_Hip", "Pelvis", (0.09, -0.09, 0.0)),
    ("R_Hip", "Pelvis", (-0.09, -0.09, 0.0)),
    ("Spine1", "Pelvis", (0.0, 0.11, -0.01)),
    ("L_Knee", "L_Hip", (0.01, -0.40, 0.01)),
    ("R_Knee", "R_Hip", (-0.01, -0.40, 0.01)),
    ("Spine2", "Spine1", (0.0, 0.13, 0.0)),
    ("L_Ankle", "L_Knee", (0.0, -0.40, -0.03)),
    ("R_Ankle", "R_Knee", (0.0, -0.40, -0.03)),
    ("Spine3", "Spine2", (0.0, 0.06, 0.02)),
    ("L_Foot", "L_Ankle", (0.01, -0.06, 0.12)),
    ("R_Foot", "R_Ankle", (-0.01, -0.06, 0.12)),
    ("Neck", "Spine3", (0.0, 0.20, -0.02)),
    ("L_Collar", "Spine3", (0.05, 0.12, 0.0)),
    ("R_Collar", "Spine3", (-0.05, 0.12, 0.0)),
    ("Head", "Neck", (0.0, 0.15, 0.03)),
    ("L_Shoulder", "L_Collar", (0.12, 0.05, -0.01)),
    ("R_Shoulder", "R_Collar", (-0.12, 0.05, -0.01)),
    ("L_Elbow", "L_Shoulder", (0.26, -0.01, -0.02)),
    ("R_Elbow", "R_Shoulder", (-0.26, -0.01, -0.02)),
    ("L_Wrist", "L_Elbow", (0.25, 0.01, 0.0)),
    ("R_Wrist", "R_Elbow", (-0.25, 0.01, 0.0)),
    ("L_Hand", "L_Wrist", (0.09, 0.0, 0.01)),
    ("R_Hand", "R_Wrist", (-0.09, 0.0, 0.01)),
]


def skeleton_from_world(names, parents, positions, frames=None) -> Skeleton:
    """A Skeleton whose rest joints sit at ``positions`` (J, 3) with world rest rotations
    ``frames`` (J, 3, 3) (identity if None)."""
    J = len(names)
    W = np.tile(np.eye(4), (J, 1, 1))
    W[:, :3, 3] = positions
    if frames is not None:
        W[:, :3, :3] = frames
    local = W.copy()
    for i in range(1, J):
        local[i] = np.linalg.inv(W[parents[i]]) @ W[i]
    return Skeleton(list(names), np.asarray(parents), local)


def humanoid(random_frames: bool = False, seed: int = 0) -> Skeleton:
    """A 24-joint humanoid (mannequin names). With ``random_frames`` every joint's rest frame
    is turned at random (same joint positions), to test code against non-identity rests."""
    names = [n for n, _, _ in _HUMANOID]
    index = {n: i for i, n in enumerate(names)}
    parents = np.array([-1 if p is None else index[p] for _, p, _ in _HUMANOID])
    pos = np.zeros((len(names), 3))
    for i, (_, p, off) in enumerate(_HUMANOID):
        pos[i] = (0.0 if p is None else pos[index[p]]) + np.asarray(off)
    frames = None
    if random_frames:
        rng = np.random.default_rng(seed)
        frames = expmap_to_matrix(rng.normal(size=(len(names), 3)))
    return skeleton_from_world(names, parents, pos, frames)


def straight_chain(n_segments: int = 3, length: float = 1.0, random_frames: bool = False,
                   seed: int = 0) -> Skeleton:
    """Joints j0 … jn on the +X axis, segments of ``length`` metres (a straight arm)."""
    names = [f"j{i}" for i in range(n_segments + 1)]
    parents = np.arange(-1, n_segments)
    pos = np.zeros((n_segments + 1, 3))
    pos[:, 0] = length * np.arange(n_segments + 1)
    frames = None
    if random_frames:
        frames = expmap_to_matrix(np.random.default_rng(seed).normal(size=(n_segments + 1, 3)))
    return skeleton_from_world(names, parents, pos, frames)
