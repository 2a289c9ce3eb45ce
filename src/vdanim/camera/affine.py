"""Affine resection: the affine Gold Standard (Hartley & Zisserman, Alg. 7.2), from marks
``x`` (N, 2) pixels and world points ``X`` (N, 3), N ≥ 4, not coplanar.

After normalising both point sets their centroids are at the origin, so the translation of
the normalised camera vanishes and each row m_k of M̃ (2×3) is the least-squares solution of
X̃ m_k = x̃_k. With isotropic Gaussian noise in the image this linear solution *is* the
maximum-likelihood affine camera, so there is nothing left to refine.
"""

from __future__ import annotations

import numpy as np

from vdanim.camera.fit import SolverResult
from vdanim.camera.normalize import denormalize_camera, normalize_points
from vdanim.errors import DegenerateInputError
from vdanim.tolerances import tol

__all__ = ["affine_rows", "resect_affine", "mirror_depth"]


def affine_rows(xn: np.ndarray, Xn: np.ndarray) -> np.ndarray:
    """M̃ (2, 3) = least-squares solution of X̃ M̃ᵀ = x̃ for centred, normalised marks ``xn``
    (N, 2) and points ``Xn`` (N, 3). Raises :class:`DegenerateInputError` if the points are
    coplanar (M̃ is then not determined)."""
    m, _, rank, sv = np.linalg.lstsq(Xn, xn, rcond=None)
    if rank < 3 or sv[-1] <= tol.rank * sv[0]:
        raise DegenerateInputError(
            "the 3D points are coplanar, so they do not determine an affine camera; add a mark "
            "off that plane or use model='weak_perspective'"
        )
    return m.T


def resect_affine(x: np.ndarray, X: np.ndarray) -> SolverResult:
    """Affine camera (3, 4), last row (0, 0, 0, 1), from ``x`` (N, 2) and ``X`` (N, 3)."""
    T, xn = normalize_points(x, "marks")
    U, Xn = normalize_points(X, "3D points")
    Pn = np.zeros((3, 4))
    Pn[:2, :3] = affine_rows(xn, Xn)
    Pn[2, 3] = 1.0
    P = denormalize_camera(Pn, T, U)
    return SolverResult(P, P, 0, True, others=(mirror_depth(P, X),))


def mirror_depth(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """The affine camera (3, 4) that sees the points ``X`` (N, 3) through their best plane
    reflected — M' = M·H, H = I − 2nnᵀ with n the plane's normal, t' keeping the centroid's
    pixel: the Necker reversal. Points on the plane project exactly as with ``P``; a point
    off it moves by twice its distance times the depth column M n, so for nearly planar
    points the mirror fits almost as well. Its viewpoint is the original's turned 180° about
    n (M' has the opposite handedness, and the affine viewpoint follows m₁ × m₂)."""
    c = X.mean(axis=0)
    normal = np.linalg.svd(X - c, full_matrices=False)[2][-1]
    H = np.eye(3) - 2.0 * np.outer(normal, normal)
    out = P.copy()
    out[:2, :3] = P[:2, :3] @ H
    out[:2, 3] = P[:2, 3] + P[:2, :3] @ c - out[:2, :3] @ c
    return out
