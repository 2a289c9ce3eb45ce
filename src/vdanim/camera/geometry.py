"""Camera geometry on a matrix ``P`` (3, 4): projection, centre, viewing direction, viewpoint,
back-projected rays (paper Eq. 3) and the closest point on a ray (paper Eq. 4).

Array forms: world points ``X`` (N, 3), pixels ``x`` (N, 2) (x right, y down). Every function
is invariant to the overall scale of ``P``, sign included (Hartley & Zisserman §6.2.3: the sign
of det M tells which way a projective camera looks). ``affine`` says whether ``P`` has last row
(0, 0, 0, 1) — the centre is then a point at infinity.
"""

from __future__ import annotations

import numpy as np

from vdanim.errors import DegenerateInputError
from vdanim.rotations import cross3
from vdanim.tolerances import tol

__all__ = ["project", "depths", "in_front", "center", "forward", "viewpoint", "rays",
           "closest_on_ray"]


def project(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Pixels (N, 2) of world points ``X`` (N, 3): x = π(P (X, 1)). Points on the camera's
    principal plane (depth 0) project to ±inf."""
    h = X @ P[:, :3].T + P[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        return h[:, :2] / h[:, 2:3]


def depths(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Signed depths (N,) of world points ``X`` (N, 3) in front of a projective camera ``P``:
    sign(det M)·(P₃·(X, 1))/‖m₃‖ (HZ §6.2.3, eq. 6.15), world units, > 0 in front of it and
    < 0 behind it (the centre's side away from the principal axis). Invariant to the scale
    and sign of ``P``. Not meaningful for an affine camera (no centre, no behind)."""
    m3 = P[2, :3]
    return np.sign(np.linalg.det(P[:, :3])) * (X @ m3 + P[2, 3]) / np.linalg.norm(m3)


def in_front(P: np.ndarray, X: np.ndarray, affine: bool) -> np.ndarray:
    """(N,) bool: which points ``X`` (N, 3) a camera sees in front of it (cheirality, HZ
    §21.1): depth > 0 for a projective camera; every point for an affine one."""
    if affine:
        return np.ones(len(X), dtype=bool)
    return depths(P, X) > 0.0


def forward(P: np.ndarray, affine: bool) -> np.ndarray:
    """Unit viewing direction (3,) in world coordinates: the camera's +z axis.

    Projective: sign(det M)·m₃ (HZ §6.2.3, the principal axis vector). Affine: m₁ × m₂, which
    with image x right and y down is the direction the camera looks (ALGORITHMS.md).
    """
    if affine:
        f = cross3(P[0, :3], P[1, :3])
    else:
        f = np.sign(np.linalg.det(P[:, :3])) * P[2, :3]
    return f / np.linalg.norm(f)


def center(P: np.ndarray, affine: bool) -> np.ndarray:
    """Homogeneous centre (4,), the right null vector of ``P`` (paper Eq. 2).

    Projective: (C, 1) with C = −M⁻¹ p₄ (HZ §6.2.4). Affine: (v, 0) with v the unit direction
    toward the camera, so that the sign is meaningful.
    """
    if affine:
        return np.append(-forward(P, True), 0.0)
    return np.append(_finite_center(P), 1.0)


def viewpoint(P: np.ndarray, target: np.ndarray, affine: bool) -> np.ndarray:
    """Unit vector (3,) from ``target`` (3,) toward the camera centre (for affine cameras
    toward the centre at infinity, −forward, whatever the target)."""
    if affine:
        return -forward(P, True)
    d = _finite_center(P) - target
    n = np.linalg.norm(d)
    if not n > tol.zero * (1.0 + np.abs(target).max()):
        raise DegenerateInputError("the target is at the camera centre; the viewpoint is undefined")
    return d / n


def rays(P: np.ndarray, x: np.ndarray, affine: bool) -> tuple[np.ndarray, np.ndarray]:
    """Back-projected rays (paper Eq. 3) of pixels ``x`` (N, 2): ``(origins, directions)``,
    both (N, 3), directions unit and pointing away from the camera into the scene.

    Projective: origin C, direction sign(det M)·M⁻¹ (x, y, 1) (ALGORITHMS.md). Affine: all rays
    are parallel to the forward direction; the origin is the minimum-norm solution of
    M₂ₓ₃ X = x − t, i.e. the point of the ray nearest the world origin.
    """
    n = len(x)
    if affine:
        M2, t2 = P[:2, :3], P[:2, 3]
        pinv = M2.T @ np.linalg.inv(M2 @ M2.T)  # (3, 2); M2 has rank 2 (checked by Camera)
        origins = (x - t2) @ pinv.T
        return origins, np.tile(forward(P, True), (n, 1))
    M = P[:, :3]
    xh = np.column_stack([x, np.ones(n)])
    d = np.linalg.solve(M, xh.T).T * np.sign(np.linalg.det(M))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.tile(_finite_center(P), (n, 1)), d


def closest_on_ray(P: np.ndarray, x: np.ndarray, E: np.ndarray) -> np.ndarray:
    """Paper Eq. 4 in closed form: for pixels ``x`` (N, 2) and points ``E`` (N, 3) (either may
    have one row, broadcast), the points X (N, 3) nearest E with P X ≃ x.

    The constraints are A X = b with rows (P₁ − x P₃)[:3], (P₂ − y P₃)[:3] and
    b = (x P₃₄ − P₁₄, y P₃₄ − P₂₄); the nearest point is X = E − Aᵀ (A Aᵀ)⁻¹ (A E − b).
    A's rows are independent for any valid camera (M, or M₂ₓ₃ for affine, has full rank).
    """
    xs, ys = x[:, 0:1], x[:, 1:2]
    a1 = P[0, :3] - xs * P[2, :3]
    a2 = P[1, :3] - ys * P[2, :3]
    r1 = (a1 * E).sum(axis=1) - (xs[:, 0] * P[2, 3] - P[0, 3])
    r2 = (a2 * E).sum(axis=1) - (ys[:, 0] * P[2, 3] - P[1, 3])
    g11 = (a1 * a1).sum(axis=1)
    g12 = (a1 * a2).sum(axis=1)
    g22 = (a2 * a2).sum(axis=1)
    det = g11 * g22 - g12 * g12
    l1 = (g22 * r1 - g12 * r2) / det
    l2 = (g11 * r2 - g12 * r1) / det
    return E - l1[:, None] * a1 - l2[:, None] * a2


def _finite_center(P: np.ndarray) -> np.ndarray:
    """C (3,) = −M⁻¹ p₄ for a camera with det M ≠ 0 (checked by Camera)."""
    return np.linalg.solve(P[:, :3], -P[:, 3])
