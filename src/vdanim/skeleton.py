"""``Skeleton``: a rooted tree of joints in topological order with rest frames.

names: list of J unique joint names. parents: (J,) int, ``parents[i] < i``, root −1.
rest_local: (J, 4, 4) rigid rest transforms relative to the parent (the root's is relative to
the world). ``rest_positions`` (J, 3) are the joints' world positions at rest, metres.
A *bone* is identified with the joint whose frame it moves with (joint i carries the bone from
joint i to its children), which is also how skin weights index bones.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from vdanim.errors import AssetError, InputError
from vdanim.kinematics import forward_kinematics
from vdanim.pose import Pose

__all__ = ["Skeleton"]


@dataclass(eq=False)
class Skeleton:
    names: list[str]
    parents: np.ndarray
    rest_local: np.ndarray = field(repr=False)
    #: (J,) bool: True for *artificial joints* (points fixed on a bone, used as marks only)
    artificial: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.names = [str(n) for n in self.names]
        self.parents = np.asarray(self.parents, dtype=np.int64).reshape(-1)
        self.rest_local = np.asarray(self.rest_local, dtype=np.float64)
        J = len(self.names)
        if self.artificial is None:
            self.artificial = np.zeros(J, dtype=bool)
        self.artificial = np.asarray(self.artificial, dtype=bool).reshape(-1)
        validate_tree(self.names, self.parents, self.rest_local)
        if self.artificial.shape != (J,):
            raise AssetError(f"artificial flags must have one entry per joint ({J})")

    # -- derived -----------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return len(self.names)

    @cached_property
    def rest_world(self) -> np.ndarray:
        """(J, 4, 4) world transforms of the joints at rest."""
        return forward_kinematics(
            self.parents, self.rest_local, self.rest_local[0, :3, 3], np.zeros((self.n_joints, 3))
        )

    @property
    def rest_positions(self) -> np.ndarray:
        """(J, 3) world positions of the joints at rest, metres."""
        return self.rest_world[:, :3, 3]

    @cached_property
    def _index(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.names)}

    def index(self, name: str | int) -> int:
        """Joint number of ``name`` (an int passes through after a range check)."""
        if isinstance(name, int | np.integer):
            if not 0 <= int(name) < self.n_joints:
                raise InputError(f"joint index {name} out of range 0..{self.n_joints - 1}")
            return int(name)
        try:
            return self._index[name]
        except KeyError:
            close = [n for n in self.names if n.lower() == str(name).lower()]
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise InputError(
                f"no joint named {name!r} in the skeleton{hint}; it has: "
                + ", ".join(self.names[:12]) + (" …" if self.n_joints > 12 else "")
            ) from None

    def indices(self, names: Sequence[str | int]) -> np.ndarray:
        return np.array([self.index(n) for n in names], dtype=np.int64)

    def children(self, joint: str | int) -> list[int]:
        i = self.index(joint)
        return [int(c) for c in np.flatnonzero(self.parents == i)]

    # -- kinematics --------------------------------------------------------------------
    def world_transforms(self, pose: Pose) -> np.ndarray:
        """(J, 4, 4) world transforms of the joints in ``pose``."""
        pose.check_matches(self)
        return forward_kinematics(self.parents, self.rest_local, pose.root, pose.rotations)

    def joint_positions(self, pose: Pose) -> np.ndarray:
        """(J, 3) world positions of the joints in ``pose``, metres."""
        return self.world_transforms(pose)[:, :3, 3]

    def bone_transforms(self, pose: Pose) -> np.ndarray:
        """(J, 4, 4) rest → posed world motions ``W(pose) @ W(rest)⁻¹`` (what skinning uses)."""
        return self.world_transforms(pose) @ np.linalg.inv(self.rest_world)


def validate_tree(names: Sequence[str], parents: np.ndarray, rest_local: np.ndarray) -> None:
    """Raise :class:`AssetError` naming the joint when the tree or its rest frames are bad."""
    J = len(names)
    if J == 0:
        raise AssetError("a skeleton needs at least one joint")
    if parents.shape != (J,):
        raise AssetError(f"parents must have one entry per joint ({J}), got {parents.shape}")
    if rest_local.shape != (J, 4, 4):
        raise AssetError(f"rest_local must have shape ({J}, 4, 4), got {rest_local.shape}")
    seen: set[str] = set()
    for n in names:
        if n in seen:
            raise AssetError(f"joint name {n!r} appears twice; joint names must be unique")
        seen.add(n)
    if parents[0] != -1:
        raise AssetError(f"joint 0 ({names[0]!r}) must be the root (parent −1)")
    for i in range(1, J):
        p = int(parents[i])
        if p < 0:
            raise AssetError(
                f"joint {names[i]!r} has no parent but {names[0]!r} is already the root; "
                "a skeleton has exactly one root"
            )
        if p >= i:
            raise AssetError(
                f"joint {names[i]!r} comes before its parent (parents must precede children)"
            )
    if not np.all(np.isfinite(rest_local)):
        bad = int(np.argwhere(~np.isfinite(rest_local))[0, 0])
        raise AssetError(f"the rest transform of joint {names[bad]!r} contains NaN or inf")
    R = rest_local[:, :3, :3]
    err = np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max(axis=(1, 2))
    if np.any(err > 1e-5) or np.any(np.linalg.det(R) < 0):
        bad = int(np.argmax(err > 1e-5) if np.any(err > 1e-5) else np.argmax(np.linalg.det(R) < 0))
        raise AssetError(
            f"the rest rotation of joint {names[bad]!r} is not a proper rotation "
            "(scale or shear in the rest transform); bake scale into the mesh"
        )
