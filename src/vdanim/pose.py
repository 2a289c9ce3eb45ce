"""``Pose``: the state of a skeleton — root position (3,) and joint rotations (J, 3) as
exponential maps relative to the rest frames (Grassia 1998) — with its conversions to
quaternions (J, 4) and matrices (J, 3, 3), and keyframe interpolation: quaternion slerp per joint
(Shoemake 1985) and linear interpolation of the root, or a weighted blend of 2–3 poses.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from vdanim.errors import InputError, as_points
from vdanim.rotations import (
    expmap_to_matrix,
    expmap_to_quat,
    matrix_to_expmap,
    quat_blend,
    quat_slerp,
    quat_to_expmap,
    reparametrize,
)

if TYPE_CHECKING:
    from vdanim.skeleton import Skeleton

__all__ = ["Pose", "interpolate_poses", "blend_poses"]


@dataclass
class Pose:
    """root: (3,) world position of the root joint, metres.
    rotations: (J, 3) exponential-map vectors, radians, local to each joint's rest frame.
    """

    root: np.ndarray
    rotations: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        self.root = as_points("Pose.root", self.root, (3,)).copy()
        self.rotations = as_points("Pose.rotations", self.rotations, (None, 3)).copy()

    @classmethod
    def _trusted(cls, root: np.ndarray, rotations: np.ndarray) -> Pose:
        """A pose from arrays already checked (float64, finite, right shapes), not copied:
        the solvers' fast path, skipping the boundary checks."""
        pose = cls.__new__(cls)
        pose.root = root
        pose.rotations = rotations
        return pose

    @classmethod
    def rest(cls, skeleton: Skeleton) -> Pose:
        """The rest pose of ``skeleton``: root at its rest position, no rotation."""
        return cls(skeleton.rest_positions[0].copy(), np.zeros((skeleton.n_joints, 3)))

    @property
    def n_joints(self) -> int:
        return int(self.rotations.shape[0])

    def copy(self) -> Pose:
        return Pose(self.root.copy(), self.rotations.copy())

    def normalized(self) -> Pose:
        """The same pose with every rotation vector reparametrised to |v| ≤ π."""
        return Pose(self.root.copy(), reparametrize(self.rotations))

    # -- conversions ---------------------------------------------------------------------
    def quaternions(self) -> np.ndarray:
        """(J, 4) unit quaternions (w, x, y, z) of the joint rotations."""
        return expmap_to_quat(self.rotations)

    def matrices(self) -> np.ndarray:
        """(J, 3, 3) rotation matrices of the joint rotations (column vectors)."""
        return expmap_to_matrix(self.rotations)

    @classmethod
    def from_quaternions(cls, root: np.ndarray, quaternions: np.ndarray) -> Pose:
        """A pose from root (3,) and joint quaternions (J, 4) (w, x, y, z); |v| ≤ π."""
        q = as_points("quaternions", quaternions, (None, 4))
        return cls(root, quat_to_expmap(q))

    @classmethod
    def from_matrices(cls, root: np.ndarray, matrices: np.ndarray) -> Pose:
        """A pose from root (3,) and joint rotation matrices (J, 3, 3); |v| ≤ π."""
        R = as_points("matrices", matrices, (None, 3, 3))
        return cls(root, matrix_to_expmap(R))

    def interpolate(self, other: Pose, t: float) -> Pose:
        """The pose a fraction ``t`` of the way to ``other``: see :func:`interpolate_poses`."""
        return interpolate_poses(self, other, t)

    def check_matches(self, skeleton: Skeleton) -> None:
        if self.n_joints != skeleton.n_joints:
            raise InputError(
                f"pose has {self.n_joints} joint rotations but the skeleton has "
                f"{skeleton.n_joints} joints; make the pose with Pose.rest(skeleton)"
            )

    def to_dict(self) -> dict[str, Any]:
        return {"root": self.root.tolist(), "rotations": self.rotations.tolist()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Pose:
        try:
            return cls(np.asarray(data["root"]), np.asarray(data["rotations"]).reshape(-1, 3))
        except KeyError as exc:
            raise InputError(f"pose is missing the field {exc.args[0]!r}") from None


def _check_same_size(poses: list[Pose]) -> None:
    sizes = {p.n_joints for p in poses}
    if len(sizes) != 1:
        raise InputError(
            f"poses have different numbers of joints {sorted(sizes)}; they must belong to the "
            "same skeleton"
        )


def interpolate_poses(p0: Pose, p1: Pose, t: float) -> Pose:
    """Keyframe interpolation: each joint by quaternion slerp the short way round
    (Shoemake 1985), the root position linearly. t = 0 gives ``p0``, t = 1 gives ``p1`` (up to
    the reparametrisation |v| ≤ π); t outside [0, 1] extrapolates along the same arcs.
    """
    _check_same_size([p0, p1])
    t = float(t)
    q = quat_slerp(p0.quaternions(), p1.quaternions(), t)
    return Pose((1.0 - t) * p0.root + t * p1.root, quat_to_expmap(q))


def blend_poses(poses: list[Pose], weights: np.ndarray, *, method: str = "hemisphere") -> Pose:
    """Weighted blend of a few poses (2–3, e.g. with view-sphere weights).

    weights: (K,) non-negative, not all zero; normalised to sum 1. Each joint's rotation is the
    quaternion blend of :func:`vdanim.rotations.quat_blend` (``method`` "hemisphere" or
    "eigen"), the root the weighted mean. Exact at the vertices (a weight of 1 gives that pose).
    """
    poses = list(poses)
    if not poses:
        raise InputError("blend_poses needs at least one pose")
    _check_same_size(poses)
    w = as_points("weights", weights, (len(poses),))
    if np.any(w < 0) or w.sum() <= 0:
        raise InputError("blend weights must be non-negative and not all zero")
    w = w / w.sum()
    q = quat_blend(np.stack([p.quaternions() for p in poses]), w, method=method)
    root = np.einsum("k,ki->i", w, np.stack([p.root for p in poses]))
    return Pose(root, quat_to_expmap(q))
