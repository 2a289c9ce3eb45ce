"""Joint limits of the IK: per-joint bounds on the exponential-map components (radians)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from vdanim.errors import InputError, as_number, as_points
from vdanim.skeleton import Skeleton

__all__ = ["JointLimits"]


@dataclass(frozen=True, eq=False)
class JointLimits:
    """Optional limits on the exponential maps ``v`` (J, 3), relative to the rest frames.

    max_angle: (J,) radians, the largest rotation angle |vᵢ| from rest (a cone-and-twist
        bound, a ball in exp-map space); ``inf`` = free.
    lower, upper: (J, 3) radians, a box on the exp-map components in the joint's rest frame,
        ``lower ≤ vᵢ ≤ upper`` (``∓inf`` = free). Near rest the components are rotations
        about the joint's own x, y, z axes, so a hinge-like knee is e.g.
        lower = (0, −0.05, −0.05), upper = (2.6, 0.05, 0.05).

    The rest pose (v = 0) must satisfy every limit. The solvers keep every iterate inside:
    box axes that a step would leave are frozen at their bound and the step recomputed for
    the remaining ones (Baerlocher 2001's clamping loop); the angle bound is kept by scaling
    vᵢ back onto the ball.
    """

    max_angle: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self) -> None:
        a = as_points("JointLimits.max_angle", self.max_angle, (None,), finite=False)
        J = a.shape[0]
        lo = as_points("JointLimits.lower", self.lower, (J, 3), finite=False)
        hi = as_points("JointLimits.upper", self.upper, (J, 3), finite=False)
        if np.any(np.isnan(a)) or np.any(a < 0):
            raise InputError("JointLimits.max_angle must be ≥ 0 (inf for a free joint)")
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > 0) or np.any(hi < 0):
            bad = int(np.argwhere((lo > 0) | (hi < 0) | np.isnan(lo) | np.isnan(hi))[0, 0])
            raise InputError(
                f"JointLimits: joint {bad} has a box that excludes its rest pose (lower must "
                "be ≤ 0 ≤ upper on every axis)"
            )
        for name, val in (("max_angle", a), ("lower", lo), ("upper", hi)):
            val.setflags(write=False)
            object.__setattr__(self, name, val)

    @property
    def n_joints(self) -> int:
        return int(self.max_angle.shape[0])

    @classmethod
    def free(cls, n_joints: int) -> JointLimits:
        """No limit on any of ``n_joints`` joints."""
        return cls(np.full(n_joints, np.inf), np.full((n_joints, 3), -np.inf),
                   np.full((n_joints, 3), np.inf))

    @classmethod
    def from_dict(cls, skeleton: Skeleton, spec: Mapping[str | int, Mapping[str, Any]]) -> (
            JointLimits):
        """Limits from ``{joint: {"max_angle": rad, "lower": (3,), "upper": (3,)}}``; joints
        not named are free, and each key of a joint's entry is optional."""
        lim = cls.free(skeleton.n_joints)
        a, lo, hi = lim.max_angle.copy(), lim.lower.copy(), lim.upper.copy()
        if not isinstance(spec, Mapping):
            raise InputError(f"joint limits must be a dict {{joint: {{max_angle, lower, "
                             f"upper}}}}, got {type(spec).__name__}")
        for joint, entry in spec.items():
            i = skeleton.index(joint)
            if not isinstance(entry, Mapping):
                raise InputError(f"the limits of {skeleton.names[i]!r} must be a dict with "
                                 f"max_angle, lower and/or upper, got {entry!r}")
            unknown = set(entry) - {"max_angle", "lower", "upper"}
            if unknown:
                raise InputError(
                    f"unknown joint-limit key(s) {sorted(unknown)} for {skeleton.names[i]!r}; "
                    "use max_angle, lower, upper"
                )
            if "max_angle" in entry:
                amax = entry["max_angle"]
                a[i] = np.inf if amax == np.inf else as_number(
                    f"limits[{skeleton.names[i]!r}].max_angle", amax, nonnegative=True)
            if "lower" in entry:
                lo[i] = as_points(f"limits[{skeleton.names[i]!r}].lower", entry["lower"], (3,),
                                  finite=False)
            if "upper" in entry:
                hi[i] = as_points(f"limits[{skeleton.names[i]!r}].upper", entry["upper"], (3,),
                                  finite=False)
        return cls(a, lo, hi)

    def violation(self, rotations: np.ndarray) -> float:
        """Largest amount (radians) by which ``rotations`` (J, 3) exceed the limits (0 if none)."""
        v = np.asarray(rotations, dtype=np.float64)
        over_box = np.maximum(self.lower - v, v - self.upper).max(initial=0.0)
        over_ang = (np.linalg.norm(v, axis=1) - self.max_angle).max(initial=0.0)
        return float(max(over_box, over_ang, 0.0))

    def project(self, joints: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``v`` (D, 3) of ``joints`` (D,) moved into the limits: clipped to the box, then
        scaled onto the angle ball (which stays inside the box, since the box holds 0)."""
        v = np.clip(v, self.lower[joints], self.upper[joints])
        n = np.linalg.norm(v, axis=1)
        amax = self.max_angle[joints]
        over = n > amax
        if np.any(over):
            v[over] *= (amax[over] / n[over])[:, None]
        return v


# -- results -------------------------------------------------------------------------------
