"""Rotations: exponential maps ``(..., 3)``, unit quaternions ``(..., 4)`` in (w, x, y, z)
order, and rotation matrices ``(..., 3, 3)`` acting on column vectors.

All functions are vectorised over leading axes. Exponential maps follow Grassia, *Practical
parameterization of rotations using the exponential map* (JGT 1998): Taylor series near 0,
reparametrisation near |v| = π.
"""

from __future__ import annotations

import numpy as np

from vdanim.tolerances import tol

__all__ = [
    "skew",
    "expmap_to_quat",
    "expmap_to_matrix",
    "quat_to_matrix",
    "matrix_to_quat",
    "quat_to_expmap",
    "matrix_to_expmap",
    "reparametrize",
]


def skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrix ``[v]×`` (..., 3, 3) of vectors ``v`` (..., 3)."""
    v = np.asarray(v, dtype=np.float64)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def _half_angle_terms(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos(θ/2) and sin(θ/2)/θ, the latter by Taylor series near 0 (Grassia 1998, §3)."""
    small = theta < tol.small_angle ** 0.5
    safe = np.where(small, 1.0, theta)
    sinc_half = np.where(small, 0.5 - theta**2 / 48.0, np.sin(safe / 2.0) / safe)
    return np.cos(theta / 2.0), sinc_half


def expmap_to_quat(v: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) (w, x, y, z) of exponential maps ``v`` (..., 3), radians."""
    v = np.asarray(v, dtype=np.float64)
    theta = np.linalg.norm(v, axis=-1)
    c, s = _half_angle_terms(theta)
    return np.concatenate([c[..., None], s[..., None] * v], axis=-1)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions ``q`` (..., 4) (w, x, y, z); normalises."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def expmap_to_matrix(v: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of exponential maps ``v`` (..., 3).

    Computed through the quaternion, which is exact to rounding at every angle.
    """
    return quat_to_matrix(expmap_to_quat(v))


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4), w ≥ 0, of rotation matrices ``R`` (..., 3, 3).

    Shepperd's method: of the four candidate formulas, each dividing by one component found
    from the diagonal, use the one whose divisor is largest (numerically safest).
    """
    R = np.asarray(R, dtype=np.float64)
    r = lambda i, j: R[..., i, j]  # noqa: E731
    d = np.stack([r(0, 0) + r(1, 1) + r(2, 2), r(0, 0), r(1, 1), r(2, 2)], axis=-1)
    tr = d[..., 0]
    # 4·q_k² for each choice k (w, x, y, z)
    four_sq = np.stack([1 + tr, 1 + 2 * d[..., 1] - tr, 1 + 2 * d[..., 2] - tr,
                        1 + 2 * d[..., 3] - tr], axis=-1)
    a = r(2, 1) - r(1, 2)
    b = r(0, 2) - r(2, 0)
    c = r(1, 0) - r(0, 1)
    xy = r(0, 1) + r(1, 0)
    xz = r(0, 2) + r(2, 0)
    yz = r(1, 2) + r(2, 1)
    # 4·q_k·q (unnormalised) for each choice k
    cands = np.stack([
        np.stack([four_sq[..., 0], a, b, c], -1),
        np.stack([a, four_sq[..., 1], xy, xz], -1),
        np.stack([b, xy, four_sq[..., 2], yz], -1),
        np.stack([c, xz, yz, four_sq[..., 3]], -1),
    ], axis=-2)
    k = np.argmax(four_sq, axis=-1)
    q = np.take_along_axis(cands, k[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def quat_to_expmap(q: np.ndarray) -> np.ndarray:
    """Exponential maps (..., 3), |v| ≤ π, of quaternions ``q`` (..., 4) (w, x, y, z)."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    q = np.where(q[..., :1] < 0, -q, q)  # the short way round: θ ∈ [0, π]
    s = np.linalg.norm(q[..., 1:], axis=-1)
    theta = 2.0 * np.arctan2(s, q[..., 0])
    small = s < tol.small_angle
    # θ / sin(θ/2) → 2 + θ²/12 as θ → 0
    factor = np.where(small, 2.0 + theta**2 / 12.0, theta / np.where(small, 1.0, s))
    return factor[..., None] * q[..., 1:]


def matrix_to_expmap(R: np.ndarray) -> np.ndarray:
    """Exponential maps (..., 3), |v| ≤ π, of rotation matrices ``R`` (..., 3, 3)."""
    return quat_to_expmap(matrix_to_quat(R))


def reparametrize(v: np.ndarray) -> np.ndarray:
    """The same rotations with |v| ≤ π: v ← (1 − 2π/θ) v where θ = |v| > π (Grassia 1998)."""
    v = np.asarray(v, dtype=np.float64)
    theta = np.linalg.norm(v, axis=-1, keepdims=True)
    # reduce θ modulo 2π first so that vectors several turns long come back too
    turns = np.floor((theta + np.pi) / (2 * np.pi))
    scale = np.where(theta > np.pi, 1.0 - 2 * np.pi * turns / np.where(theta == 0, 1, theta), 1.0)
    return v * scale
