"""Projective resection: the normalised DLT and the Gold Standard (Hartley & Zisserman,
Alg. 7.1), from marks ``x`` (N, 2) pixels and world points ``X`` (N, 3), N ≥ 6, not coplanar.

The Gold Standard minimises the reprojection error Σ‖xᵢ − π(P Xᵢ)‖² over the 12 entries of
P (the scale is a gauge, fixed by keeping ‖P̃‖ = 1) with Levenberg–Marquardt and the analytic
Jacobian, in normalised coordinates (same minimiser as in pixels: HZ §4.4.4).
"""

from __future__ import annotations

import numpy as np

from vdanim.camera.fit import SolverResult
from vdanim.camera.lm import levenberg_marquardt
from vdanim.camera.normalize import denormalize_camera, normalize_points
from vdanim.errors import DegenerateInputError
from vdanim.tolerances import tol

__all__ = ["dlt", "gold_standard", "resect_projective"]


def dlt(xn: np.ndarray, Xn: np.ndarray) -> np.ndarray:
    """Camera (3, 4), unit Frobenius norm, from normalised marks ``xn`` (N, 2) and points
    ``Xn`` (N, 3) by the DLT (HZ §7.1, eq. 7.2): two rows of A p = 0 per correspondence,
    ``[0ᵀ, −Xᵢᵀ, yᵢXᵢᵀ]`` and ``[Xᵢᵀ, 0ᵀ, −xᵢXᵢᵀ]``; p is A's last right singular vector.

    Raises :class:`DegenerateInputError` when the null space is not one-dimensional (coplanar
    points, or a critical configuration such as points on a twisted cubic through the centre).
    """
    n = len(xn)
    Xh = np.empty((n, 4))
    Xh[:, :3] = Xn
    Xh[:, 3] = 1.0
    A = np.zeros((2 * n, 12))
    A[:n, 4:8] = -Xh
    A[:n, 8:] = xn[:, 1:2] * Xh
    A[n:, :4] = Xh
    A[n:, 8:] = -xn[:, 0:1] * Xh
    _, s, Vt = np.linalg.svd(A, full_matrices=False)
    if s[-2] <= tol.rank * s[0]:
        raise DegenerateInputError(
            "these marks do not determine a unique projective camera (the 3D points are "
            "coplanar or in a critical configuration); add marks off that plane or use "
            "model='weak_perspective'"
        )
    return Vt[-1].reshape(3, 4)


def _residuals_and_jacobian(
    p: np.ndarray, Xh: np.ndarray, xn: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Residuals (2N,) = π(P Xᵢ) − xᵢ (all x, then all y) and their Jacobian (2N, 12) with
    respect to p = vec(P) row-major: ∂x̂/∂p₁ = X/w, ∂x̂/∂p₃ = −x̂ X/w, likewise for ŷ."""
    n = len(xn)
    h = Xh @ p.reshape(3, 4).T
    w = h[:, 2]
    if np.abs(w).min() <= tol.zero * np.abs(w).max():
        return np.full(2 * n, np.inf), np.zeros((2 * n, 12))  # a point on the principal plane
    Y = Xh / w[:, None]
    u = h[:, 0] / w
    v = h[:, 1] / w
    r = np.concatenate([u - xn[:, 0], v - xn[:, 1]])
    J = np.zeros((2 * n, 12))
    J[:n, :4] = Y
    J[:n, 8:] = -u[:, None] * Y
    J[n:, 4:8] = Y
    J[n:, 8:] = -v[:, None] * Y
    return r, J


def _unit_step(p: np.ndarray, h: np.ndarray) -> np.ndarray:
    q = p + h
    return q / np.sqrt(q @ q)


def gold_standard(
    xn: np.ndarray, Xn: np.ndarray, P0: np.ndarray, max_iterations: int = 100
) -> tuple[np.ndarray, int, bool]:
    """Refine the normalised camera ``P0`` (3, 4) by LM on the reprojection error of
    normalised marks ``xn`` (N, 2) and points ``Xn`` (N, 3) (HZ Alg. 7.1 step iii).
    Returns ``(P (3, 4), iterations, converged)``."""
    Xh = np.empty((len(Xn), 4))
    Xh[:, :3] = Xn
    Xh[:, 3] = 1.0
    res = levenberg_marquardt(
        lambda p: _residuals_and_jacobian(p, Xh, xn),
        P0.ravel() / np.linalg.norm(P0),
        _unit_step,
        max_iterations=max_iterations,
    )
    return res.state.reshape(3, 4), res.iterations, res.converged


def _canonical(P: np.ndarray) -> np.ndarray:
    """Scale ``P`` so that det M > 0 and ‖m₃‖ = 1: then P₃·(X, 1) is the depth in world units."""
    P = P / np.abs(P).max()  # first to O(1), so that det M cannot overflow or underflow
    return P * (np.sign(np.linalg.det(P[:, :3])) / np.linalg.norm(P[2, :3]))


def resect_projective(
    x: np.ndarray, X: np.ndarray, refine: bool = True, max_iterations: int = 100
) -> SolverResult:
    """Projective camera from marks ``x`` (N, 2) pixels and points ``X`` (N, 3), N ≥ 6:
    the normalised DLT, then (``refine``) the Gold Standard (HZ Alg. 7.1)."""
    T, xn = normalize_points(x, "marks")
    U, Xn = normalize_points(X, "3D points")
    P0 = dlt(xn, Xn)
    if refine:
        Pn, iterations, converged = gold_standard(xn, Xn, P0, max_iterations)
    else:
        Pn, iterations, converged = P0, 0, True
    P_init = _canonical(denormalize_camera(P0, T, U))
    P = _canonical(denormalize_camera(Pn, T, U))
    return SolverResult(P, P_init, iterations, converged)
