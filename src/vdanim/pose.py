"""``Pose``: the state of a skeleton — root position (3,) and joint rotations (J, 3) as
exponential maps relative to the rest frames (Grassia 1998)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from vdanim.errors import InputError, as_points
from vdanim.rotations import reparametrize

if TYPE_CHECKING:
    from vdanim.skeleton import Skeleton

__all__ = ["Pose"]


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
