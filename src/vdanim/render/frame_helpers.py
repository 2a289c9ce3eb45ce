"""The renderer's helpers: its inputs checked and converted (colours, background images,
skeleton and lattice overlays as line lists), GL buffer writes and uniforms, and the small
geometry of a frame (bounding box corners, depth slope, the key light). Array forms as in
:mod:`vdanim.render.renderer`."""

from __future__ import annotations

from typing import Any

import numpy as np

from vdanim.errors import InputError, as_points
from vdanim.render.camera_gl import GLCamera

__all__ = ["rgb", "background_image", "skeleton_arrays", "lattice_arrays", "write",
           "box_corners", "set_uniform", "depth_slope_coefficients", "key_light"]


def rgb(name: str, value: object, n: int | None = None) -> np.ndarray:
    """A colour (3,) or per-vertex colours (n, 3), floats in [0, 1] (uint8 is scaled by 1/255)."""
    arr = np.asarray(value)
    scale = 1.0 / 255.0 if arr.dtype == np.uint8 else 1.0
    if arr.ndim == 1:
        out = as_points(name, arr, (3,)) * scale
    else:
        out = as_points(name, arr, (n, 3)) * scale
    if out.min() < 0.0 or out.max() > 1.0:
        raise InputError(f"{name} must be RGB in [0, 1] (or uint8 0–255); got values outside")
    return out


def background_image(value: np.ndarray) -> np.ndarray:
    """An (H, W, 3) uint8 contiguous image from (H, W), (H, W, 3) or (H, W, 4) uint8/float."""
    img = np.asarray(value)
    if img.ndim == 2:
        img = img[:, :, None].repeat(3, axis=2)
    if img.ndim != 3 or img.shape[2] not in (3, 4) or min(img.shape[:2]) < 1:
        raise InputError(
            "background must be an RGB colour (3,) or an image (H, W), (H, W, 3) or (H, W, 4); "
            f"got shape {img.shape}"
        )
    if img.dtype != np.uint8:
        f = np.asarray(img, dtype=np.float64)
        if not np.all(np.isfinite(f)) or f.min() < 0.0 or f.max() > 1.0:
            raise InputError("a float background image must hold values in [0, 1]")
        img = np.round(f * 255.0).astype(np.uint8)
    if img.shape[2] == 4:  # over white paper
        a = img[:, :, 3:4].astype(np.float32) / 255.0
        img = np.round(img[:, :, :3] * a + 255.0 * (1.0 - a)).astype(np.uint8)
    return np.ascontiguousarray(img)


def skeleton_arrays(skeleton: object) -> tuple[np.ndarray, np.ndarray]:
    try:
        positions, parents = skeleton  # type: ignore[misc]
    except (TypeError, ValueError):
        raise InputError("skeleton must be a pair (positions (J, 3), parents (J,))") from None
    X = as_points("skeleton positions", positions, (None, 3))
    par = np.asarray(parents)
    if par.shape != (X.shape[0],) or par.dtype.kind not in "iu":
        raise InputError(
            f"skeleton parents must be ints of shape ({X.shape[0]},), got {par.dtype} {par.shape}"
        )
    if par.size and (par.min() < -1 or par.max() >= X.shape[0]):
        raise InputError("skeleton parents must be −1 (root) or a joint index")
    child = np.nonzero(par >= 0)[0]
    return X, np.stack([par[child], child], axis=1).astype(np.int64)


def lattice_arrays(lattice: object) -> tuple[np.ndarray, np.ndarray]:
    try:
        points, edges = lattice  # type: ignore[misc]
    except (TypeError, ValueError):
        raise InputError("lattice must be a pair (points (L, 3), edges (E, 2))") from None
    X = as_points("lattice points", points, (None, 3))
    E = np.asarray(edges)
    if E.ndim != 2 or E.shape[1] != 2 or (E.size and E.dtype.kind not in "iu"):
        raise InputError(f"lattice edges must be ints of shape (E, 2), got {E.dtype} {E.shape}")
    if E.size and (E.min() < 0 or E.max() >= X.shape[0]):
        raise InputError(f"lattice edges must index the {X.shape[0]} lattice points")
    return X, E.astype(np.int64).reshape(-1, 2)


def write(buffer: Any, array: np.ndarray) -> None:
    """Write ``array`` into ``buffer``, growing it (same GL name) when it is too small."""
    data = np.ascontiguousarray(array)   # written from its memory, no bytes copy
    if data.nbytes > buffer.size:
        buffer.orphan(max(data.nbytes, 2 * buffer.size))
    buffer.write(data)


def box_corners(V: np.ndarray) -> np.ndarray:
    """The 8 corners (8, 3) of the axis-aligned bounding box of ``V`` (V, 3); corner 0 is the
    minimum, corner 7 the maximum."""
    # per column: numpy's reduction over axis 0 of an (N, 3) array is ~10× slower
    lo = np.array([V[:, k].min() for k in range(3)])
    hi = np.array([V[:, k].max() for k in range(3)])
    bits = (np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1
    return np.where(bits == 1, hi, lo)


def set_uniform(prog: Any, name: str, value: Any) -> None:
    """Set a uniform if the program uses it (the GLSL compiler drops unused ones)."""
    if name in prog:
        prog[name].value = value


def depth_slope_coefficients(cam: GLCamera) -> np.ndarray:
    """(κ, α, β) with dz/dd = κ (α z + β)² at window depth z ∈ [0, 1], d the camera depth.

    From the depth row of :func:`~vdanim.render.camera_gl.clip_from_camera`. Projective:
    ``2z − 1 = A + B/d`` (A = (f + n)/(f − n), B = −2fn/(f − n)), so ``1/d = (2z − 1 − A)/B``
    and ``dz/dd = −B/(2d²) = −(2z − 1 − A)²/(2B)``. Affine: ``z = (d − n)/(f − n)``.
    """
    n, f = cam.near, cam.far
    if cam.affine:
        return np.array([1.0 / (f - n), 0.0, 1.0])
    A = (f + n) / (f - n)
    B = -2.0 * f * n / (f - n)
    return np.array([-1.0 / (2.0 * B), 2.0, -(1.0 + A)])


def key_light(cam: GLCamera) -> np.ndarray:
    """Unit vector toward the key light: above-left of the camera, toward the viewer."""
    d = -0.45 * cam.right - 0.6 * cam.down - 0.66 * cam.forward
    return d / np.linalg.norm(d)
