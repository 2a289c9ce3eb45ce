"""Normalising similarity transforms for points: 2D marks ``(N, 2)`` and 3D points ``(N, 3)``.

Hartley & Zisserman, *Multiple View Geometry* (2nd ed.), §4.4.4 and Alg. 7.1: translate the
centroid to the origin and scale isotropically so that the mean distance from it is √2 (2D)
or √3 (3D). Resection solved in these coordinates is far better conditioned, and because the
transforms are similarities the Gold Standard cost in normalised image coordinates is the
pixel cost times a constant, so its minimiser is the same camera.
"""

from __future__ import annotations

import numpy as np

from vdanim.errors import DegenerateInputError
from vdanim.tolerances import tol

__all__ = ["normalize_points", "denormalize_camera"]


def normalize_points(points: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Normalise ``points`` (N, k), k = 2 or 3, for resection (finite, and far below the
    float limit: :func:`vdanim.camera.recover` bounds the coordinates).

    Returns ``(T, normalized)``: ``T`` is the (k+1, k+1) homogeneous similarity that maps the
    points to ``normalized`` (N, k), centroid 0 and mean distance √k. ``what`` names the
    points in the error raised when they all coincide.
    """
    k = points.shape[1]
    centroid = points.mean(axis=0)
    centred = points - centroid
    mean_dist = np.sqrt((centred * centred).sum(axis=1)).mean()
    if not mean_dist > tol.zero * (1.0 + np.abs(centroid).max()):
        raise DegenerateInputError(
            f"all {what} are at the same place; they must be spread out to fix a camera"
        )
    s = np.sqrt(k) / mean_dist
    T = np.eye(k + 1)
    T[:k, :k] *= s
    T[:k, k] = -s * centroid
    return T, centred * s


def denormalize_camera(P_norm: np.ndarray, T: np.ndarray, U: np.ndarray) -> np.ndarray:
    """The pixel/world camera ``P = T⁻¹ P̃ U`` (3, 4) of a camera ``P_norm`` (3, 4) that maps
    normalised world points (``U``, 4×4) to normalised image points (``T``, 3×3).
    ``T`` is a similarity, so its inverse is written in closed form."""
    s = T[0, 0]
    T_inv = np.eye(3)
    T_inv[:2, :2] /= s
    T_inv[:2, 2] = -T[:2, 2] / s
    return T_inv @ P_norm @ U
