"""The damped least-squares step of the IK solver (Buss 2004; Maciejewski & Klein 1988's
numerical filtering; Baerlocher 2001's clamping at joint limits), on a stacked Jacobian."""

from __future__ import annotations

import numpy as np

from vdanim.ik.limits import JointLimits

__all__ = ["dls_free", "dls_step"]


def dls_free(A: np.ndarray, b: np.ndarray, lam_max: float, mu2: float) -> np.ndarray:
    """Δθ = Σ σᵢ/(σᵢ² + λ²) vᵢ uᵢᵀ b through the SVD A = U Σ Vᵀ (Buss 2004, Eq. 11), with
    λ² = μ² + λ_max² (1 − (σ_min/λ_max)²) when σ_min < λ_max (numerical filtering,
    Maciejewski & Klein 1988)."""
    U, S, Vt = np.linalg.svd(A, full_matrices=False)
    smin = S[-1] if S.size else 0.0
    lam2 = mu2
    if lam_max > 0 and smin < lam_max:
        lam2 += lam_max ** 2 * (1.0 - (smin / lam_max) ** 2)
    denom = S * S + lam2
    f = np.where(denom > 1e-300, S / np.where(denom > 1e-300, denom, 1.0), 0.0)
    return Vt.T @ (f * (U.T @ b))


def dls_step(
    A: np.ndarray,
    b: np.ndarray,
    lam_max: float,
    mu2: float,
    vd: np.ndarray,
    dofs: np.ndarray,
    limits: JointLimits | None,
) -> np.ndarray:
    """Damped least-squares step (D, 3) for A Δθ ≈ b. With box limits, the axes a step would
    take out of the box are moved to their bound, frozen, and the step recomputed for the
    others, so that the free joints make up for them (Baerlocher 2001's clamping loop)."""
    D = len(dofs)
    step = dls_free(A, b, lam_max, mu2).reshape(D, 3)
    if limits is None:
        return step
    lo, hi = limits.lower[dofs], limits.upper[dofs]
    free = np.ones((D, 3), dtype=bool)
    fixed = np.zeros((D, 3))
    for _ in range(4):
        cand = vd + step
        out = free & ((cand < lo) | (cand > hi))
        if not out.any():
            break
        fixed[out] = np.clip(cand, lo, hi)[out] - vd[out]
        free &= ~out
        mask = free.ravel().astype(np.float64)
        rest = dls_free(A * mask, b - A @ fixed.ravel(), lam_max, mu2).reshape(D, 3)
        step = np.where(free, rest, fixed)
    return step
