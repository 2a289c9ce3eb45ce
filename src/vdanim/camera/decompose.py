"""Decomposition of a camera matrix ``P`` (3, 4) into intrinsics ``K`` (3, 3), a world→camera
rotation ``R`` (3, 3) and a translation ``t`` (3,).

Projective cameras follow Hartley & Zisserman §6.2.4 (RQ decomposition of M); affine cameras
follow their affine analogue, HZ §6.3.4 (eq. 6.27): M₂ₓ₃ = K₂ R₂ with K₂ upper triangular.
"""

from __future__ import annotations

import numpy as np

from vdanim.rotations import cross3

__all__ = ["rq", "decompose_projective", "decompose_affine", "compose_affine"]

_FLIP = np.eye(3)[::-1]


def rq(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """RQ decomposition ``M = K Q`` of a (3, 3) matrix: ``K`` upper triangular with a
    non-negative diagonal, ``Q`` orthogonal. Computed from the QR decomposition of the
    row-reversed transpose."""
    Q, R = np.linalg.qr((_FLIP @ M).T)
    K = _FLIP @ R.T @ _FLIP
    Q = _FLIP @ Q.T
    D = np.where(np.diag(K) < 0, -1.0, 1.0)
    return K * D, D[:, None] * Q  # K D and D Q, with D² = I


def decompose_projective(P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``K, R, t`` with ``P ≃ K [R | t]`` (equal up to a positive scale).

    ``K`` (3, 3): upper triangular, positive diagonal (focal lengths in pixels), K[2, 2] = 1,
    K[0, 1] the skew, K[:2, 2] the principal point. ``R`` (3, 3): world→camera rotation,
    det R = +1, rows = camera x (right), y (down), z (forward) axes in world coordinates.
    ``t`` (3,): world origin in camera coordinates, world units. ``P`` must have det M ≠ 0.
    """
    P = P * np.sign(np.linalg.det(P[:, :3]))  # det M > 0, so det R = +1 once diag(K) > 0
    K, R = rq(P[:, :3])
    lam = K[2, 2]
    t = np.linalg.solve(K, P[:, 3])
    return K / lam, R, t


def decompose_affine(P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The affine analogue: ``K, R, t`` with ``P = compose_affine(K, R, t)``, i.e.
    ``P = K · [R[0] t[0]; R[1] t[1]; 0 0 0 1]``.

    ``K`` = [[αx, s, 0], [0, αy, 0], [0, 0, 1]], αx, αy > 0 pixels per world unit, s the
    skew (αx = αy, s = 0 for weak perspective and orthographic cameras). ``R`` (3, 3): rotation
    with det +1 whose first two rows are the image x and y axes in world coordinates and whose
    third row is the viewing direction r₁ × r₂. ``t`` = (tx, ty, 0): the world origin in
    camera coordinates, world units; depth is not observable, so tz is 0.
    """
    m1, m2 = P[0, :3], P[1, :3]
    ay = np.linalg.norm(m2)
    r2 = m2 / ay
    skew = m1 @ r2
    r1 = m1 - skew * r2
    ax = np.linalg.norm(r1)
    r1 = r1 / ax
    K = np.array([[ax, skew, 0.0], [0.0, ay, 0.0], [0.0, 0.0, 1.0]])
    R = np.stack([r1, r2, cross3(r1, r2)])
    t = np.zeros(3)
    t[:2] = np.linalg.solve(K[:2, :2], P[:2, 3])
    return K, R, t


def compose_affine(K: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The affine camera ``P`` (3, 4) = K · [R[:2] | t[:2]; 0 0 0 1] (inverse of
    :func:`decompose_affine`)."""
    A = np.zeros((3, 4))
    A[:2, :3] = R[:2]
    A[:2, 3] = t[:2]
    A[2, 3] = 1.0
    return K @ A
