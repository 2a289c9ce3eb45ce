"""``Pose``: the state of a skeleton — root position (3,), joint rotations (J, 3) as
exponential maps relative to the rest frames (Grassia 1998) and optional bone length scales
(J,) (squash and stretch) — with its conversions to quaternions (J, 4) and matrices
(J, 3, 3), and keyframe interpolation: quaternion slerp per joint (Shoemake 1985), linear
interpolation of the root and of the log-scales, or a weighted blend of 2–3 poses.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from vdanim.errors import InputError, as_number, as_points
from vdanim.rotations import (
    expmap_to_matrix,
    expmap_to_quat,
    matrix_to_expmap,
    quat_blend,
    quat_slerp,
    quat_to_expmap,
    reparametrize,
)
from vdanim.tolerances import tol as _tol

if TYPE_CHECKING:
    from vdanim.skeleton import Skeleton

__all__ = ["Pose", "check_pose", "check_scales", "interpolate_poses", "blend_poses"]


@dataclass
class Pose:
    """root: (3,) world position of the root joint, metres.
    rotations: (J, 3) exponential-map vectors, radians, local to each joint's rest frame.
    scales: (J,) float64 > 0 or None (= every scale 1, the default) — bone length scales:
        ``scales[j]`` multiplies joint j's rest offset from its parent
        (``rest_local[j][:3, 3]``), so a scale of 1.2 makes the bone ending at j 20 % longer
        (squash and stretch). ``scales[0]`` moves nothing (the root is at ``root``).
    """

    root: np.ndarray
    rotations: np.ndarray = field(repr=False)
    scales: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.root = as_points("Pose.root", self.root, (3,)).copy()
        self.rotations = as_points("Pose.rotations", self.rotations, (None, 3)).copy()
        if self.scales is not None:
            self.scales = check_scales("Pose.scales", self.scales, self.rotations.shape[0])

    @classmethod
    def _trusted(cls, root: np.ndarray, rotations: np.ndarray,
                 scales: np.ndarray | None = None) -> Pose:
        """A pose from arrays already checked (float64, finite, right shapes, scales > 0),
        not copied: the solvers' fast path, skipping the boundary checks."""
        pose = cls.__new__(cls)
        pose.root = root
        pose.rotations = rotations
        pose.scales = scales
        return pose

    @classmethod
    def rest(cls, skeleton: Skeleton) -> Pose:
        """The rest pose of ``skeleton``: root at its rest position, no rotation, no scale."""
        return cls(skeleton.rest_positions[0].copy(), np.zeros((skeleton.n_joints, 3)))

    @property
    def n_joints(self) -> int:
        return int(self.rotations.shape[0])

    @property
    def scale_factors(self) -> np.ndarray:
        """(J,) the bone scales, ones when ``scales`` is None (a new array)."""
        return np.ones(self.n_joints) if self.scales is None else self.scales.copy()

    @property
    def is_stretched(self) -> bool:
        """Whether any bone scale differs from 1."""
        return self.scales is not None and bool(np.any(self.scales != 1.0))

    def copy(self) -> Pose:
        return Pose(self.root.copy(), self.rotations.copy(),
                    None if self.scales is None else self.scales.copy())

    def normalized(self) -> Pose:
        """The same pose with every rotation vector reparametrised to |v| ≤ π (scales kept)."""
        return Pose(self.root.copy(), reparametrize(self.rotations),
                    None if self.scales is None else self.scales.copy())

    def with_scales(self, scales: np.ndarray | None) -> Pose:
        """A copy of this pose with bone ``scales`` (J,) > 0 (or None: every scale 1)."""
        return Pose(self.root.copy(), self.rotations.copy(), scales)

    # -- conversions ---------------------------------------------------------------------
    def quaternions(self) -> np.ndarray:
        """(J, 4) unit quaternions (w, x, y, z) of the joint rotations."""
        return expmap_to_quat(self.rotations)

    def matrices(self) -> np.ndarray:
        """(J, 3, 3) rotation matrices of the joint rotations (column vectors)."""
        return expmap_to_matrix(self.rotations)

    @classmethod
    def from_quaternions(cls, root: np.ndarray, quaternions: np.ndarray) -> Pose:
        """A pose from root (3,) and joint quaternions (J, 4) (w, x, y, z), normalised;
        |v| ≤ π. A zero quaternion is an :class:`InputError` naming its joint."""
        q = as_points("quaternions", quaternions, (None, 4))
        zero = np.flatnonzero(np.linalg.norm(q, axis=1) < _tol.zero)
        if zero.size:
            raise InputError(f"quaternions of joints {zero[:8].tolist()} have zero length; "
                             "they do not describe rotations")
        return cls(root, quat_to_expmap(q))

    @classmethod
    def from_matrices(cls, root: np.ndarray, matrices: np.ndarray) -> Pose:
        """A pose from root (3,) and joint rotation matrices (J, 3, 3); |v| ≤ π. Matrices
        that are not rotations (orthonormal, det +1, to 1e-6) are an :class:`InputError`
        naming the joints — orthonormalise scaled ones first."""
        R = as_points("matrices", matrices, (None, 3, 3))
        err = np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max(axis=(1, 2), initial=0.0)
        bad = np.flatnonzero((err > 1e-6) | (np.linalg.det(R) < 0)) if len(R) else []
        if len(bad):
            raise InputError(f"matrices of joints {list(bad[:8])} are not rotations "
                             "(orthonormal with det +1)")
        return cls(root, matrix_to_expmap(R))

    def interpolate(self, other: Pose, t: float) -> Pose:
        """The pose a fraction ``t`` of the way to ``other``: see :func:`interpolate_poses`."""
        return interpolate_poses(self, other, t)

    def check_matches(self, skeleton: Skeleton) -> None:
        """Raise :class:`InputError` unless this pose has one rotation (and one scale, if it
        has scales) per joint of ``skeleton``."""
        if self.n_joints != skeleton.n_joints:
            raise InputError(
                f"pose has {self.n_joints} joint rotations but the skeleton has "
                f"{skeleton.n_joints} joints; make the pose with Pose.rest(skeleton)"
            )
        if self.scales is not None and self.scales.shape != (skeleton.n_joints,):
            raise InputError(
                f"pose has {self.scales.shape[0]} bone scales but the skeleton has "
                f"{skeleton.n_joints} joints; give one scale per joint (or none)"
            )

    def to_dict(self) -> dict[str, Any]:
        """``{"root": (3,), "rotations": (J, 3)}`` and, when the pose has scales,
        ``"scales": (J,)`` (omitted otherwise, so unscaled poses read as before)."""
        out: dict[str, Any] = {"root": self.root.tolist(), "rotations": self.rotations.tolist()}
        if self.scales is not None:
            out["scales"] = self.scales.tolist()
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Pose:
        """The pose of :meth:`to_dict`: ``{"root": (3,), "rotations": (J, 3)}`` and an
        optional ``"scales": (J,)``."""
        if not isinstance(data, Mapping):
            raise InputError(f"a pose must be a JSON object with root and rotations, got "
                             f"{type(data).__name__}")
        for key in ("root", "rotations"):
            if key not in data:
                raise InputError(f"pose is missing the field {key!r}")
        rotations = as_points("pose.rotations", data["rotations"], (None, 3))
        scales = data.get("scales")
        return cls(as_points("pose.root", data["root"], (3,)), rotations,
                   None if scales is None else check_scales("pose.scales", scales,
                                                            rotations.shape[0]))


def check_scales(name: str, scales: object, n_joints: int) -> np.ndarray:
    """``scales`` as a fresh (n_joints,) float64 array of finite numbers > 0, or an
    :class:`InputError` naming ``name`` and the bad joints."""
    s = as_points(name, scales, (n_joints,)).copy()
    bad = np.flatnonzero(~(s > 0))
    if bad.size:
        raise InputError(f"{name} must be > 0 (a factor on each bone's length); joints "
                         f"{bad[:8].tolist()} have {s[bad[:8]].tolist()}")
    return s


def check_pose(pose: object, skeleton: Skeleton) -> Pose:
    """``pose`` if it is a :class:`Pose` with one rotation per joint of ``skeleton``; else
    :class:`InputError` saying how to make one."""
    if not isinstance(pose, Pose):
        raise InputError(f"pose must be a vdanim.pose.Pose (e.g. Pose.rest(skeleton)), got "
                         f"{type(pose).__name__}")
    pose.check_matches(skeleton)
    return pose


def _check_same_size(poses: list[Pose]) -> None:
    for p in poses:
        if not isinstance(p, Pose):
            raise InputError(f"expected vdanim.pose.Pose objects, got {type(p).__name__}")
    sizes = {p.n_joints for p in poses}
    if len(sizes) != 1:
        raise InputError(
            f"poses have different numbers of joints {sorted(sizes)}; they must belong to the "
            "same skeleton"
        )


def interpolate_poses(p0: Pose, p1: Pose, t: float) -> Pose:
    """Keyframe interpolation: each joint by quaternion slerp the short way round
    (Shoemake 1985), the root position linearly, the bone scales linearly in log space
    (geometrically: a pose without scales counts as ones; None when neither has scales).
    t = 0 gives ``p0``, t = 1 gives ``p1`` (up to the reparametrisation |v| ≤ π); t outside
    [0, 1] extrapolates along the same arcs.
    """
    _check_same_size([p0, p1])
    t = as_number("t", t)
    q = quat_slerp(p0.quaternions(), p1.quaternions(), t)
    scales = _blend_scales([p0, p1], np.array([1.0 - t, t]))
    return Pose((1.0 - t) * p0.root + t * p1.root, quat_to_expmap(q), scales)


def _blend_scales(poses: list[Pose], w: np.ndarray) -> np.ndarray | None:
    """exp(Σ wₖ log sₖ) (J,) over ``poses`` (a pose without scales: ones), or None when no
    pose has scales. ``w`` (K,) the weights (summing to 1)."""
    if all(p.scales is None for p in poses):
        return None
    logs = np.stack([np.zeros(p.n_joints) if p.scales is None else np.log(p.scales)
                     for p in poses])
    return np.exp(np.einsum("k,kj->j", w, logs))


def blend_poses(poses: list[Pose], weights: np.ndarray, *, method: str = "hemisphere") -> Pose:
    """Weighted blend of a few poses (2–3, e.g. with view-sphere weights).

    weights: (K,) non-negative, not all zero; normalised to sum 1. Each joint's rotation is the
    quaternion blend of :func:`vdanim.rotations.quat_blend` (``method`` "hemisphere" or
    "eigen"), the root the weighted mean, the bone scales the weighted geometric mean
    (exp Σ wₖ log sₖ; a pose without scales counts as ones; None when none has scales).
    Exact at the vertices (a weight of 1 gives that pose).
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
    return Pose(root, quat_to_expmap(q), _blend_scales(poses, w))
