"""Seeded sketch scenes shared by tests. Not a conftest: import what you need."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from _common import RIGID_TORSO
from vdanim.camera import Camera
from vdanim.pose import Pose
from vdanim.skeleton import Skeleton

#: the torso marks a camera is recovered from, and the limb marks posing moves
CLOSE_RIGID = RIGID_TORSO
CLOSE_LIMBS = ["L_Wrist", "R_Wrist", "L_Elbow", "R_Elbow", "L_Ankle", "R_Ankle", "L_Knee",
               "R_Knee"]


@dataclass(frozen=True)
class CloseScene:
    truth: Pose             #: the drawn pose
    camera: Camera          #: the camera that drew it
    names: list[str]        #: CLOSE_RIGID + CLOSE_LIMBS, the order of ``x``
    x: np.ndarray           #: (N, 2) noisy marks, pixels
    sigma: float

    @property
    def marks(self) -> dict[str, np.ndarray]:
        return dict(zip(self.names, self.x, strict=True))

    @property
    def rigid_marks(self) -> dict[str, np.ndarray]:
        return {n: self.marks[n] for n in CLOSE_RIGID}

    @property
    def limb_marks(self) -> dict[str, np.ndarray]:
        return {n: self.marks[n] for n in CLOSE_LIMBS}


def close_projective_scene(skeleton: Skeleton, seed: int, sigma: float = 0.3) -> CloseScene:
    """A mannequin-shaped skeleton with arms and one leg turned at random (σ = 0.35 rad per
    axis), drawn by a close projective camera (1.9 m, f = 900 px, 800 × 800), its joints
    marked with Gaussian noise σ px: the case where a camera fitted to the torso alone trades
    focal length against distance."""
    rng = np.random.default_rng(seed)
    truth = Pose.rest(skeleton)
    for name in ("L_Shoulder", "R_Shoulder", "L_Elbow", "R_Elbow", "L_Hip", "R_Knee"):
        truth.rotations[skeleton.index(name)] = rng.normal(scale=0.35, size=3)
    root = skeleton.rest_positions[0]
    cam = Camera.look_at(root + np.array([0.6, 0.3, 1.8]), root, focal_px=900,
                         image_size=(800, 800))
    names = CLOSE_RIGID + CLOSE_LIMBS
    x = cam.project(skeleton.joint_positions(truth)[skeleton.indices(names)])
    x = x + rng.normal(scale=sigma, size=x.shape)
    return CloseScene(truth, cam, names, x, sigma)
