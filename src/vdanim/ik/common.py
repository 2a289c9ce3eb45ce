"""What the IK modules share: the skeleton of a character, the keyword options of a solve and
their check, the chain spec type, the result of a solve."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from vdanim.errors import InputError
from vdanim.pose import Pose
from vdanim.skeleton import Skeleton

__all__ = ["skeleton_of", "check_ik_options", "SOLVE_OPTIONS", "ChainSpec", "IKResult"]

#: a chain: joint names or indices, chain root first
ChainSpec = Sequence[str | int]


def skeleton_of(obj: object) -> Skeleton:
    """The :class:`~vdanim.skeleton.Skeleton` of ``obj``: a character's ``.skeleton``, or
    ``obj`` itself when it is a Skeleton; anything else is an :class:`InputError`."""
    skel = getattr(obj, "skeleton", obj)
    if not isinstance(skel, Skeleton):
        raise InputError(
            f"expected a character (with .skeleton) or a Skeleton, got {type(obj).__name__}"
        )
    return skel


#: the keyword options of :meth:`ChainSet.solve`
SOLVE_OPTIONS = frozenset({"directions", "weights", "limits", "tol", "max_iter", "damping",
                           "max_step", "clamp"})


def check_ik_options(options: Mapping[str, Any], allowed: frozenset[str]) -> None:
    """Raise an :class:`InputError` listing ``allowed`` when ``options`` (a dict of keyword
    options) has a key outside it; e.g. ``check_ik_options(kw, SOLVE_OPTIONS)``."""
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise InputError(f"unknown IK option(s) {unknown}; the options are "
                         + ", ".join(sorted(allowed)))


@dataclass(frozen=True, eq=False)
class IKResult:
    """What an IK solve returns.

    pose: the solved :class:`~vdanim.pose.Pose` (only the chains' rotating joints changed).
    errors: (G,) metres, distance of each effector from its goal (from its line, for goals
        with a direction) at the end.
    effectors: (G,) int, the effector joint of each goal; positions: (G, 3) their final world
        positions, metres; targets: (G, 3) the goals.
    iterations: the number of solver iterations.
    converged: every error ≤ the tolerance.
    reachable: (G,) bool — whether each goal lies within its chain's reach, the spherical
        shell r_min ≤ ‖goal − chain root‖ ≤ Σ segment lengths that ball joints can reach
        (ignoring joint limits and the other chains). An unreachable goal is reached toward:
        its error is then the distance from the shell, e.g. distance − reach.
    reach: (G,) metres, each chain's reach Σ segment lengths.
    """

    pose: Pose
    errors: np.ndarray
    effectors: np.ndarray
    positions: np.ndarray
    targets: np.ndarray
    iterations: int
    converged: bool
    reachable: np.ndarray
    reach: np.ndarray

    @property
    def error(self) -> float:
        """The largest goal error, metres."""
        return float(self.errors.max(initial=0.0))
