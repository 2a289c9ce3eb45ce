"""Exponential sharpening of view-sphere weights (Rademacher 1999; paper §5): the two rules
of :mod:`vdanim.viewsphere` — ``"angular"`` (default) and ``"power"`` — on weights ``(..., n)``
rows summing to 1."""

from __future__ import annotations

import numpy as np

from vdanim.errors import InputError, as_real

__all__ = ["SHARPENING", "sharpen", "sharpen_angular", "check_sharpness", "check_sharpening"]

#: the sharpening rules (see the module docstring)
SHARPENING = ("angular", "power")


def sharpen(w: np.ndarray, alpha: float) -> np.ndarray:
    """Rademacher's exponential sharpening, ``wᵢ^α / Σⱼ wⱼ^α`` along the last axis.

    w: (..., n) non-negative weights, each row summing to 1. alpha > 0 (1 leaves w as it is);
    ``np.inf`` gives the one-hot of the largest weight (the first on ties). Computed as
    (wᵢ / max w)^α, which stays finite for any α.
    """
    alpha = check_sharpness(alpha)
    w = np.asarray(w, dtype=np.float64)
    if alpha == 1.0:
        return w
    if np.isinf(alpha):
        out = np.zeros_like(w)
        np.put_along_axis(out, np.argmax(w, axis=-1)[..., None], 1.0, axis=-1)
        return out
    wmax = w.max(axis=-1, keepdims=True)
    r = np.power(w / wmax, alpha)
    return r / r.sum(axis=-1, keepdims=True)


def sharpen_angular(w: np.ndarray, theta: np.ndarray, alpha: float) -> np.ndarray:
    """Angular sharpening of barycentric weights: ``wᵢ θᵢ^(1−α) / Σⱼ wⱼ θⱼ^(1−α)``.

    w: (..., n) barycentric weights of a view in a triangle (or on an arc), ≥ 0, rows summing
    to 1. theta: (..., n) angles (radians) from the view to those corners. alpha > 0.

    - α = 1 returns w: the paper's blend.
    - Continuous wherever w and θ are: a corner whose weight goes to 0 takes its term with it
      (its θ stays away from 0), so neighbouring triangles agree along their shared edge; at a
      corner (θᵢ → 0, wᵢ → 1) the weights tend to its one-hot.
    - A row with one non-zero weight (a key viewpoint) is returned unchanged.
    - Near a corner and along an edge, where wᵢ/wⱼ ≈ θⱼ/θᵢ, this is ``wᵢ^α`` renormalised.
    - As α → ∞ the weight goes to the nearest corner (smallest θ) among those with wᵢ > 0;
      ``np.inf`` gives that one-hot (the first on ties). For α < 1 the weights flatten.

    Computed in log space relative to the nearest positive-weight corner, so any α is finite.
    """
    alpha = check_sharpness(alpha)
    w = np.asarray(w, dtype=np.float64)
    theta = np.asarray(theta, dtype=np.float64)
    if w.shape != theta.shape:
        raise InputError(f"w and theta must have one shape, got {w.shape} and {theta.shape}")
    if alpha == 1.0:
        return w
    pos = w > 0
    th = np.where(pos, theta, np.inf)
    near = np.argmin(th, axis=-1)[..., None]
    if np.isinf(alpha):
        out = np.zeros_like(w)
        np.put_along_axis(out, near, 1.0, axis=-1)
        return out
    logt = np.log(np.maximum(theta, np.finfo(np.float64).tiny))
    gap = logt - np.take_along_axis(logt, near, axis=-1)  # ≥ 0 on positive-weight corners
    gap[~pos] = 0.0  # (zero-weight corners get log 0 = −inf below, whatever their angle)
    with np.errstate(divide="ignore"):
        z = np.log(w) - (alpha - 1.0) * gap
    z -= z.max(axis=-1, keepdims=True)
    r = np.exp(z)
    return r / r.sum(axis=-1, keepdims=True)


def check_sharpness(alpha: object) -> float:
    a = as_real("sharpness", alpha, what="a positive number", finite=False)  # ∞ is allowed
    if not a > 0:
        raise InputError(
            f"sharpness must be > 0 (1 is the paper's blend, larger is sharper), got {alpha!r}"
        )
    return a


def check_sharpening(rule: object) -> str:
    if not isinstance(rule, str) or rule not in SHARPENING:
        raise InputError(f"unknown sharpening {rule!r}; use 'angular' (default: α → ∞ picks "
                         "the nearest key) or 'power' (Rademacher's wᵢ^α)")
    return rule
