"""Errors raised at the public boundary, and the one helper that checks array arguments.

Every error a user can provoke with bad input is a :class:`ValueError` subclass whose message
says what was wrong and what to do about it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "VdanimError",
    "InputError",
    "DegenerateInputError",
    "AssetError",
    "MissingDependencyError",
    "as_points",
    "as_int",
    "as_flag",
    "as_number",
    "as_real",
    "add_context",
    "check_options",
]


class VdanimError(ValueError):
    """Base class of every error vdanim raises for bad input."""


class InputError(VdanimError):
    """An argument has the wrong shape, type or value (NaN, inf, unknown option)."""


class DegenerateInputError(VdanimError):
    """The input is well-formed but geometrically degenerate (too few, coplanar, collinear …)."""


class MissingDependencyError(VdanimError):
    """A package or system library a feature needs is missing (the CLI's exit code 4)."""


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
        complex_input = np.iscomplexobj(value)
    except (TypeError, ValueError):
        complex_input = False  # not array-like: the conversion below says so
    if complex_input:
        raise InputError(
            f"{name} must be real numbers of shape {_shape_str(shape)}; it is complex"
        )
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
        if arr.ndim == 0:
            raise InputError(f"{name} is {arr.item()}; it must be finite")
        bad = np.unique(np.argwhere(~np.isfinite(arr))[:, 0])
        shown = ", ".join(str(i) for i in bad[:8]) + (" …" if bad.size > 8 else "")
        raise InputError(
            f"{name} contains NaN or inf (rows {shown}); every entry must be finite"
        )
    return arr


def as_int(name: str, value: object, minimum: int | None = None) -> int:
    """``value`` as an int (an integral number, not a bool) ≥ ``minimum``, or raise
    :class:`InputError` naming the argument."""
    ok = isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)
    if not ok and isinstance(value, float | np.floating) and float(value).is_integer():
        ok = True
    if not ok:
        raise InputError(f"{name} must be an integer, got {value!r}")
    out = int(value)  # type: ignore[arg-type]
    if minimum is not None and out < minimum:
        raise InputError(f"{name} must be ≥ {minimum}, got {out}")
    return out


def as_flag(name: str, value: object) -> bool:
    """``value`` as a bool (True/False, numpy bools too), or raise :class:`InputError`: a
    string such as ``"no"`` is truthy and would silently mean the opposite."""
    if not isinstance(value, bool | np.bool_):
        raise InputError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def as_number(
    name: str, value: object, *, positive: bool = False, nonnegative: bool = False
) -> float:
    """``value`` as a finite float (optionally > 0 or ≥ 0), or raise :class:`InputError`."""
    if isinstance(value, bool | np.bool_ | complex | np.complexfloating):
        raise InputError(f"{name} must be a real number, got {value!r}")
    try:
        out = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(out):
        raise InputError(f"{name} must be finite, got {out}")
    if positive and not out > 0:
        raise InputError(f"{name} must be positive, got {out}")
    if nonnegative and not out >= 0:
        raise InputError(f"{name} must be ≥ 0, got {out}")
    return out


def as_real(name: str, value: object, *, what: str = "a number", finite: bool = True) -> float:
    """``value`` as a float, given as a number (not a bool, str or bytes, which ``float`` would
    read), finite unless ``finite=False``; else :class:`InputError` "``name`` must be ``what``".

    Unlike :func:`as_number` a numeric string is refused and ``what`` words the message (e.g.
    "a number of seconds").
    """
    if isinstance(value, bool | np.bool_ | str | bytes):
        raise InputError(f"{name} must be {what}, got {value!r}")
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{name} must be {what}, got {value!r}") from None
    if finite and not np.isfinite(x):
        raise InputError(f"{name} must be finite, got {value!r}")
    return x


def add_context(exc: VdanimError, prefix: str, suffix: str = "") -> VdanimError:
    """``exc`` with ``prefix`` put before its message (e.g. ``"sketch 'front', camera: "``)
    and ``suffix`` after it,
    for re-raising where the caller knows more about where it happened.

    The exception itself is changed and returned — not rebuilt from its class, whose
    constructor may take other arguments (:class:`vdanim.lattice.binding.OutsideLatticeError`
    takes the points), so its type and attributes are kept."""
    exc.args = (f"{prefix}{exc}{suffix}",)
    return exc


def check_options(name: str, options: object, allowed: Iterable[str], where: str
                  ) -> dict[str, Any]:
    """``options`` (a mapping of keyword arguments, or None) as a dict, or
    :class:`InputError` naming the unknown options and listing ``allowed``; ``where`` names
    what takes them (e.g. ``"vdanim.camera.recover"``)."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise InputError(f"{name} must map option names to values, got "
                         f"{type(options).__name__}")
    allowed = tuple(allowed)
    unknown = [k for k in options if k not in allowed]
    if unknown:
        more = f" (and {len(unknown) - 1} more)" if len(unknown) > 1 else ""
        raise InputError(f"{name}: unknown option {unknown[0]!r}{more} for {where}; the "
                         f"options are {', '.join(allowed) or 'none'}")
    return dict(options)
