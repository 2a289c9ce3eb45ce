"""Checks of ``recover``'s inputs at the public boundary: the marks' geometry (duplicated,
collinear, coplanar points) and the options (scale, threshold, principal point, focal length,
noise). Each raises :class:`~vdanim.errors.InputError` or
:class:`~vdanim.errors.DegenerateInputError` with what was wrong and what to do.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vdanim.errors import DegenerateInputError, InputError, as_number
from vdanim.tolerances import tol

__all__ = [
    "check_scale", "check_threshold", "check_duplicates", "check_spread", "thinness",
    "check_principal_point", "check_focal", "check_noise",
]


def check_scale(model: str, scale: object) -> float | None:
    """Orthographic's known scale (pixels per world unit): required for 'orthographic',
    optional for 'auto' (it makes orthographic a candidate), refused for the others."""
    if model == "auto" and scale is None:
        return None
    if model not in ("orthographic", "auto"):
        if scale is not None:
            raise InputError(
                f"scale= is only for model='orthographic' (a known pixels-per-unit scale); "
                f"model {model!r} estimates its own scale"
            )
        return None
    if scale is None:
        raise InputError(
            "model='orthographic' needs scale= (pixels per world unit, e.g. from a model "
            "sheet drawn at a known scale); use model='weak_perspective' to estimate it"
        )
    try:
        s = float(scale)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(
            f"scale must be a number of pixels per world unit, got {scale!r}"
        ) from None
    if not (np.isfinite(s) and s > 0):
        raise InputError(f"scale must be positive and finite (pixels per world unit), got {s}")
    return s


def check_threshold(threshold: object) -> float:
    """The robust inlier threshold, a positive number of pixels."""
    try:
        th = float(threshold)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        th = float("nan")
    if not (np.isfinite(th) and th > 0):
        raise InputError(f"threshold must be a positive number of pixels, got {threshold!r}")
    return th


def check_duplicates(X: np.ndarray) -> None:
    """Raise if two 3D points coincide (to tol.merge relative to the scene's size)."""
    n = len(X)
    size = float(np.abs(X - X.mean(axis=0)).max())
    r = tol.merge * max(size, tol.zero)
    if n <= 256:
        d = X[:, None, :] - X[None, :, :]
        d2 = np.einsum("ijk,ijk->ij", d, d)
        d2.flat[:: n + 1] = np.inf  # a point is not its own duplicate
        pairs = np.argwhere(np.triu(d2 <= r * r)) if d2.min() <= r * r else ()
    else:
        from scipy.spatial import cKDTree  # lazy: scipy.spatial is heavy and rarely needed

        pairs = cKDTree(X).query_pairs(r, output_type="ndarray")
    if len(pairs):
        i, j = sorted(pairs[0])
        raise DegenerateInputError(
            f"points3d rows {i} and {j} are the same point ({len(pairs)} duplicate pair(s)); "
            "each mark must be of a different 3D point — remove the repeated mark"
        )


def check_spread(X: np.ndarray, model: str) -> None:
    """Raise for collinear points (any model) and coplanar points (projective, affine)."""
    sv = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    if len(sv) < 2 or sv[1] <= tol.rank * sv[0]:
        raise DegenerateInputError(
            "the 3D points are collinear: no camera model can be recovered from them; "
            "mark points off that line"
        )
    if model in ("projective", "affine") and thinness(X) <= tol.rank:
        raise DegenerateInputError(
            f"the 3D points are coplanar, and model {model!r} needs points off a plane "
            "(coplanar points fit a family of cameras); mark a point off that plane, or use "
            "model='weak_perspective' / 'orthographic', which accept coplanar points"
        )


def thinness(X: np.ndarray) -> float:
    """How far points ``X`` (N, 3) are from a plane: σ₃/σ₁ of the centred points (0 for
    coplanar points, ≈ depth/height for a body's torso). Cameras with a free depth column
    (projective, affine) take that column from the points' spread off their best plane."""
    sv = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    if len(sv) < 3 or not sv[0] > 0:
        return 0.0
    return float(sv[2] / sv[0])


def check_principal_point(principal_point: object,
                          image_size: Sequence[int] | None) -> np.ndarray | None:
    """The principal point (2,) pixels: as given, else the centre of ``image_size``, else
    None (unknown). Raises :class:`InputError` unless it is 2 finite numbers."""
    if principal_point is None:
        if image_size is None:
            return None
        return np.array([image_size[0] / 2.0, image_size[1] / 2.0])
    try:
        values = np.asarray(principal_point, dtype=np.float64)
    except (TypeError, ValueError):
        values = np.empty(0)
    if (isinstance(principal_point, str | bytes) or values.shape != (2,)
            or not np.all(np.isfinite(values))):
        raise InputError(
            f"principal_point must be (cx, cy), 2 finite numbers of pixels (x right, y down "
            f"from the top-left), got {principal_point!r}"
        )
    return values


def check_focal(focal_px: object) -> float | None:
    """``focal_px`` (None, or a positive finite number of pixels) or :class:`InputError`."""
    if focal_px is None:
        return None
    try:
        f = as_number("focal_px", focal_px)
    except InputError:
        raise InputError(f"focal_px must be a focal length in pixels (a positive number), got "
                         f"{focal_px!r}") from None
    if not f > 0:
        raise InputError(f"focal_px must be a positive focal length in pixels, got {f:g}")
    return f


def check_noise(noise_px: object) -> float | None:
    """``noise_px`` (None, or the marks' noise σ in pixels per coordinate, > 0)."""
    if noise_px is None:
        return None
    try:
        s = as_number("noise_px", noise_px)
    except InputError:
        s = float("nan")
    if not (np.isfinite(s) and s > 0):
        raise InputError(f"noise_px must be the marks' noise σ, a positive number of pixels "
                         f"per coordinate, got {noise_px!r}")
    return s
