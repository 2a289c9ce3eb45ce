"""Normal (non-view-dependent) animation: IK keyframes of a :class:`~vdanim.pose.Pose`
interpolated in time (paper §5).

Each joint's rotation is interpolated by quaternion slerp the short way round (Shoemake 1985,
through :func:`vdanim.pose.interpolate_poses`), the root position linearly. A track holds its
first pose before the first key and its last pose after the last one.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from vdanim.errors import InputError, as_real
from vdanim.pose import Pose, interpolate_poses

__all__ = ["PoseKey", "PoseTrack"]


@dataclass(frozen=True)
class PoseKey:
    """A keyframe: ``pose`` at ``time`` (seconds)."""

    time: float
    pose: Pose

    def __post_init__(self) -> None:
        try:
            t = _seconds(self.time)
        except InputError:
            raise InputError(f"a PoseKey time must be a finite number, got {self.time!r}"
                             ) from None
        if not isinstance(self.pose, Pose):
            raise InputError(f"a PoseKey needs a Pose, got {type(self.pose).__name__}")
        object.__setattr__(self, "time", t)


class PoseTrack:
    """Keyframed poses (≥ 1 key, distinct times, one skeleton).

    ``pose(t)`` slerps each joint between the two keys around t and interpolates the root
    linearly; ``keys`` are kept sorted by time.
    """

    def __init__(self, keys: Sequence[PoseKey]) -> None:
        if isinstance(keys, str | bytes) or not isinstance(keys, Iterable):
            raise InputError(f"a PoseTrack needs a list of PoseKey, got {type(keys).__name__}")
        keys = list(keys)
        for k in keys:
            if not isinstance(k, PoseKey):
                raise InputError(f"PoseTrack keys must be PoseKey, got {type(k).__name__}")
        keys = sorted(keys, key=lambda k: k.time)
        if not keys:
            raise InputError("a PoseTrack needs at least one PoseKey")
        times = np.array([k.time for k in keys])
        if np.any(np.diff(times) <= 0):
            dup = float(times[1:][np.diff(times) <= 0][0])
            raise InputError(f"two pose keys at t={dup}; key times must be distinct")
        sizes = {k.pose.n_joints for k in keys}
        if len(sizes) != 1:
            raise InputError(
                f"pose keys have different numbers of joints {sorted(sizes)}; they must all "
                "belong to one skeleton"
            )
        self.keys = list(keys)
        self.times = times
        self._quats = np.stack([k.pose.quaternions() for k in keys])  # (n, J, 4)

    @classmethod
    def from_poses(cls, times: Sequence[float], poses: Sequence[Pose]) -> PoseTrack:
        """A track keying ``poses`` at ``times`` (seconds), one time per pose."""
        if not all(isinstance(v, Sequence | np.ndarray) and not isinstance(v, str)
                   for v in (times, poses)):
            raise InputError("from_poses needs a sequence of times and a sequence of poses")
        if len(times) != len(poses):
            raise InputError(f"{len(times)} times but {len(poses)} poses")
        return cls([PoseKey(t, p) for t, p in zip(times, poses, strict=True)])

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def end(self) -> float:
        return float(self.times[-1])

    @property
    def n_joints(self) -> int:
        return self.keys[0].pose.n_joints

    def segment(self, t: float) -> tuple[int, float]:
        """The key interval holding t: (i, s) with t between keys i and i + 1 at fraction s
        (s clamped to [0, 1]; i = 0, s = 0 for a single key)."""
        t = _seconds(t)
        if len(self.times) == 1:
            return 0, 0.0
        i = int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0,
                        len(self.times) - 2))
        s = (float(t) - self.times[i]) / (self.times[i + 1] - self.times[i])
        return i, float(np.clip(s, 0.0, 1.0))

    def pose(self, t: float) -> Pose:
        """The interpolated pose at time t (seconds; held before the first key and after the
        last)."""
        i, s = self.segment(_seconds(t))
        if len(self.keys) == 1 or s == 0.0:
            return self.keys[i].pose.copy()
        if s == 1.0:
            return self.keys[i + 1].pose.copy()
        return interpolate_poses(self.keys[i].pose, self.keys[i + 1].pose, s)

    def with_key(self, key: PoseKey) -> PoseTrack:
        """A new track with ``key`` added (replacing a key at the same time)."""
        if not isinstance(key, PoseKey):
            raise InputError(f"with_key needs a PoseKey, got {type(key).__name__}")
        return PoseTrack([k for k in self.keys if k.time != key.time] + [key])


def _seconds(t: object) -> float:
    return as_real("a time", t, what="a number of seconds")
