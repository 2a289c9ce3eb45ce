"""What the IK modules share: the skeleton of a character, the keyword options of a solve and
their check, the chain spec type."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from vdanim.errors import InputError
from vdanim.skeleton import Skeleton

__all__ = ["skeleton_of", "check_ik_options", "SOLVE_OPTIONS", "ChainSpec"]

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
