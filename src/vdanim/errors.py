"""Errors raised at the public boundary, and the one helper that checks array arguments.

Every error a user can provoke with bad input is a :class:`ValueError` subclass whose message
says what was wrong and what to do about it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "VdanimError",
    "InputError",
    "DegenerateInputError",
    "AssetError",
    "as_points",
]


class VdanimError(ValueError):
    """Base class of every error vdanim raises for bad input."""


class InputError(VdanimError):
    """An argument has the wrong shape, type or value (NaN, inf, unknown option)."""


class DegenerateInputError(VdanimError):
    """The input is well-formed but geometrically degenerate (too few, coplanar, collinear …)."""


class AssetError(VdanimError):
    """A character, skeleton or lattice file is malformed; the message names the joint or node."""


def _shape_str(shape: Sequence[int | None]) -> str:
    parts = ["N" if s is None else str(s) for s in shape]
    return "(" + ", ".join(parts) + ("," if len(parts) == 1 else "") + ")"


def as_points(
    name: str,
    value: object,
    shape: Sequence[int | None],
    *,
    dtype: type = np.float64,
    finite: bool = True,
) -> np.ndarray:
    """Convert ``value`` to a float array of ``shape`` (``None`` = any length) or raise.

    ``name`` is the argument's name as the user knows it; the message shows the expected and
    the actual shape, and where NaN/inf entries are.
    """
    try:
        arr = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise InputError(
            f"{name} must be a numeric array of shape {_shape_str(shape)}; "
            f"could not convert it ({exc})"
        ) from None
    if arr.ndim != len(shape) or any(
        s is not None and a != s for a, s in zip(arr.shape, shape, strict=False)
    ):
        raise InputError(
            f"{name} must have shape {_shape_str(shape)}, got {tuple(arr.shape)}"
        )
    if finite and arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        bad = np.unique(np.argwhere(~np.isfinite(arr))[:, 0])
        shown = ", ".join(str(i) for i in bad[:8]) + (" …" if bad.size > 8 else "")
        raise InputError(
            f"{name} contains NaN or inf (rows {shown}); every entry must be finite"
        )
    return arr
