"""From a camera matrix ``P`` (3×4, world → homogeneous pixels) to an OpenGL clip matrix (4×4).

This is the one place where the project's camera convention meets OpenGL's. The derivation is
written out in ``docs/rendering.md``; in short:

*Pixels.* ``P`` maps a world point ``X`` (homogeneous, (4,)) to pixels ``u = P₁X / P₃X``,
``v = P₂X / P₃X`` with the origin at the top-left **corner** of the image, x right, y down:
pixel ``img[r, c]`` covers ``[c, c + 1) × [r, r + 1)`` and its centre is ``(c + ½, r + ½)``.
An image of ``w × h`` pixels spans ``u ∈ [0, w]``, ``v ∈ [0, h]``, and its centre is
``(w/2, h/2)`` — where :meth:`vdanim.camera.Camera.look_at` puts the principal point, where a
browser's mouse coordinates put a click, and OpenGL's own window convention.

*Normalised device coordinates.* OpenGL keeps a fragment when ``−1 ≤ x_ndc, y_ndc, z_ndc ≤ 1``
(``x_ndc = x_clip / w_clip`` …). We map the image rectangle onto that square with

    x_ndc = 2u / w − 1,        y_ndc = 2v / h − 1,

i.e. *without* flipping y. The framebuffer then holds the image in numpy row order: GL's
window row 0 (which ``glReadPixels`` returns first) is image row 0 (the top of the picture),
and GL's window coordinates equal our pixel coordinates. Reading back needs no flip, and a
texture uploaded from a numpy image (row 0 first) lines up with the frame as it is. The price
is that the picture is mirrored in GL's own y, which flips the apparent winding of triangles;
the renderer never culls faces and lights both sides, so nothing depends on winding.

*Projective cameras* (``P₃`` not ~ (0, 0, 0, ·)). ``P`` is defined up to a scale, sign
included. Write ``P = [M | p₄]``; by Hartley & Zisserman (2nd ed., §6.2.3, eq. 6.15)
``depth(X) = sign(det M) · P₃X / ‖m³‖`` is the distance of ``X`` in front of the camera along
its principal axis (``m³`` = first three entries of ``P₃``). So we normalise once,

    P ← P · sign(det M) / ‖m³‖,

after which ``P₃X`` is that metric depth, positive in front of the camera. The clip matrix is

    C = N · [P₁; P₂; a·P₃ + b·e₄ᵀ; P₃],    e₄ = (0, 0, 0, 1),

with ``w_clip = P₃X = depth > 0`` in front, ``a = (f + n)/(f − n)``, ``b = −2fn/(f − n)``
(OpenGL's perspective depth: ``z_ndc = a + b/depth`` maps depth ``n → −1`` and ``f → +1``,
monotonic, so the depth test keeps the nearest surface) and ``N`` the pixel → NDC map above
applied to the x and y rows (``x_clip = (2/w)·P₁X − P₃X``, likewise for y).

*Affine cameras* (``P₃ = (0, 0, 0, p₃₄)``). We normalise ``P ← P / p₃₄``; then ``u = P₁X``,
``v = P₂X`` directly. The camera looks along ``φ = m¹ × m²`` (normalised; ``m¹, m²`` the rows
of the left 2×3 block; image x right and y down, so x × y is forward in a right-handed frame,
as ``shared/ALGORITHMS.md`` states). Depth is orthographic, ``d(X) = φ·X``, and

    C = N · [P₁; P₂; (2φᵀ, −(f + n)) / (f − n); e₄ᵀ],

so ``z_ndc = (2d − (f + n))/(f − n)`` (n → −1, f → +1) and ``w_clip = 1``.

*Depth range.* :func:`depth_range` picks ``near``/``far`` from the depths of the points to be
drawn (the mesh, plus skeleton and lattice), with a margin, so nothing the user asked to see is
clipped and the depth buffer's precision is spent where the geometry is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vdanim.errors import DegenerateInputError, as_points
from vdanim.tolerances import tol

__all__ = [
    "GLCamera",
    "camera_matrix",
    "is_affine",
    "normalize_camera",
    "camera_axes",
    "point_depths",
    "depth_range",
    "clip_from_camera",
    "gl_camera",
]

#: |P₃[:3]| below this fraction of |P[:2, :3]| makes a camera affine.
AFFINE_REL_TOL = 1e-9
#: depth margin on each side of the drawn geometry, as a fraction of its depth extent.
DEPTH_MARGIN = 0.05
#: for projective cameras, near is at least this fraction of far (depth-buffer precision).
MIN_NEAR_OVER_FAR = 1e-4


def camera_matrix(camera: object) -> np.ndarray:
    """Return the (3, 4) float64 camera matrix of ``camera``.

    ``camera``: an object with a ``.P`` attribute (a :class:`vdanim.camera.Camera`) or a raw
    (3, 4) array, homogeneous world (metres) → homogeneous pixels.
    """
    return as_points("camera P", getattr(camera, "P", camera), (3, 4))


def is_affine(P: np.ndarray) -> bool:
    """True when ``P`` (3, 4) is an affine camera: last row (0, 0, 0, p₃₄) up to round-off."""
    P = np.asarray(P, dtype=np.float64)
    scale = np.abs(P[:2, :3]).max()
    return bool(np.abs(P[2, :3]).max() <= AFFINE_REL_TOL * max(scale, tol.zero))


def normalize_camera(P: np.ndarray) -> np.ndarray:
    """Scale ``P`` (3, 4) so that ``P₃ X`` is the depth of X in front of the camera.

    Projective: ``P · sign(det M) / ‖m³‖`` (HZ §6.2.3), so ``P₃X`` is the metric depth along the
    principal axis, positive in front. Affine: ``P / p₃₄`` so the last row is (0, 0, 0, 1).
    The projection (pixels) is unchanged. Raises :class:`DegenerateInputError` for a camera
    that does not project to an image (rank < 3, or affine with p₃₄ = 0 or collinear rows).
    """
    P = np.asarray(P, dtype=np.float64)
    scale = np.abs(P).max()
    if not scale > tol.zero:
        raise DegenerateInputError("camera P is all zeros; it does not project anything")
    if is_affine(P):
        if abs(P[2, 3]) <= tol.zero * scale:
            raise DegenerateInputError(
                "camera P has last row (0, 0, 0, 0): it is neither projective nor affine"
            )
        Pn = P / P[2, 3]
        Pn[2, :3] = 0.0
        area = np.linalg.norm(np.cross(Pn[0, :3], Pn[1, :3]))
        if area <= tol.rank * np.abs(Pn[:2, :3]).max() ** 2:
            raise DegenerateInputError(
                "affine camera P has parallel (or zero) first two rows: it maps the world "
                "onto a line, so it has no viewing direction"
            )
        return Pn
    M = P[:, :3]
    s = np.linalg.svd(M, compute_uv=False)
    if s[2] <= tol.rank * s[0]:
        raise DegenerateInputError(
            "camera P has a singular left 3×3 block M (rank < 3) but is not affine "
            "(its last row is not (0, 0, 0, p34)); it has no finite centre to render from"
        )
    return P * (np.sign(np.linalg.det(M)) / np.linalg.norm(P[2, :3]))


def camera_axes(P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World directions (unit (3,) each) of the image's right (x), down (y) and forward axes.

    ``P`` (3, 4), as :func:`normalize_camera` returns it. Forward is the principal axis (into
    the scene); down is the part of P's second row orthogonal to it (for ``P = K[R|t]`` this
    is ``R``'s second row whatever the skew); right = down × forward, so the triple is
    right-handed (x right, y down, z forward, as the project's convention says).
    """
    m1, m2, m3 = P[0, :3], P[1, :3], P[2, :3]
    fwd = np.cross(m1, m2) if is_affine(P) else m3
    fwd = fwd / np.linalg.norm(fwd)
    down = m2 - (m2 @ fwd) * fwd
    down = down / np.linalg.norm(down)
    right = np.cross(down, fwd)
    return right, down, fwd


def point_depths(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Depth (N,) of world points ``X`` (N, 3) along the viewing direction of normalised ``P``.

    Projective: ``P₃X`` (metric, positive in front). Affine: ``f·X`` with f the forward axis
    (an orthographic depth with an arbitrary origin; larger is farther).
    """
    if is_affine(P):
        _, _, fwd = camera_axes(P)
        return X @ fwd
    return X @ P[2, :3] + P[2, 3]


def depth_range(P: np.ndarray, X: np.ndarray) -> tuple[float, float]:
    """Near and far depths that enclose the points ``X`` (N, 3) seen by normalised ``P``.

    The depth interval of ``X`` is widened by :data:`DEPTH_MARGIN` of its length (at least a
    small absolute amount) on each side. For a projective camera ``near`` stays positive
    (points behind the camera are clipped anyway) and at least
    :data:`MIN_NEAR_OVER_FAR` · far. With nothing in front of a projective camera, returns a
    harmless (1, 2): the frame is then empty, as it should be.
    """
    if X.shape[0] == 0:
        return (1.0, 2.0) if not is_affine(P) else (-1.0, 1.0)
    d = point_depths(P, X)
    lo, hi = float(d.min()), float(d.max())
    pad = DEPTH_MARGIN * (hi - lo) + 1e-6 * max(abs(lo), abs(hi), 1.0)
    near, far = lo - pad, hi + pad
    if not is_affine(P):
        if far <= 0.0:
            return 1.0, 2.0
        near = max(near, MIN_NEAR_OVER_FAR * far)
    return near, far


def clip_from_camera(
    P: np.ndarray, image_size: tuple[int, int], near: float, far: float
) -> np.ndarray:
    """OpenGL clip matrix (4, 4) for normalised camera ``P`` (3, 4).

    ``image_size`` (w, h): the pixel frame that ``P`` projects into; the rendered frame shows
    exactly that rectangle. ``near < far``: depths (see :func:`point_depths`) mapped to
    z_ndc = −1 and +1. Clip coordinates are ``C @ (X, 1)`` for world points X; see the module
    docstring for the derivation.
    """
    w, h = float(image_size[0]), float(image_size[1])
    n, f = float(near), float(far)
    # pixel -> NDC, applied to homogeneous pixels (u·s, v·s, s): x_ndc = 2u/w − 1
    N = np.array([[2.0 / w, 0.0, -1.0], [0.0, 2.0 / h, -1.0], [0.0, 0.0, 1.0]])
    C = np.zeros((4, 4))
    e4 = np.array([0.0, 0.0, 0.0, 1.0])
    if is_affine(P):
        _, _, fwd = camera_axes(P)
        xyw = N @ P  # rows: x_clip, y_clip, w_clip = e4
        C[0], C[1], C[3] = xyw[0], xyw[1], e4
        C[2, :3] = 2.0 * fwd / (f - n)
        C[2, 3] = -(f + n) / (f - n)
    else:
        xyw = N @ P
        C[0], C[1], C[3] = xyw[0], xyw[1], P[2]
        C[2] = (f + n) / (f - n) * P[2] - 2.0 * f * n / (f - n) * e4
    return C


@dataclass(frozen=True)
class GLCamera:
    """Everything the renderer needs from a camera for one frame.

    ``clip``: (4, 4) world → clip matrix. ``eye``: (4,) homogeneous camera centre (C, 1) for a
    projective camera, (−forward, 0) for an affine one, so ``eye.xyz − eye.w·X`` points from X
    toward the camera. ``right, down, forward``: (3,) unit world axes of the image.
    ``near, far``: the depth range used. ``affine``: camera type.
    """

    P: np.ndarray
    clip: np.ndarray
    eye: np.ndarray
    right: np.ndarray
    down: np.ndarray
    forward: np.ndarray
    near: float
    far: float
    affine: bool


def gl_camera(
    camera: object,
    image_size: tuple[int, int],
    points: np.ndarray,
    near: float | None = None,
    far: float | None = None,
) -> GLCamera:
    """Build the :class:`GLCamera` for ``camera`` (object with ``.P`` or (3, 4) array).

    ``image_size`` (w, h) in pixels of the frame P projects into. ``points`` (N, 3): what will
    be drawn, for the automatic depth range; ``near``/``far`` override it.
    """
    P = normalize_camera(camera_matrix(camera))
    affine = is_affine(P)
    right, down, fwd = camera_axes(P)
    if near is None or far is None:
        n0, f0 = depth_range(P, np.asarray(points, dtype=np.float64).reshape(-1, 3))
        near = n0 if near is None else near
        far = f0 if far is None else far
    if not far > near:
        raise DegenerateInputError(f"depth range must have near < far, got near={near}, far={far}")
    if affine:
        eye = np.append(-fwd, 0.0)
    else:
        centre = -np.linalg.solve(P[:, :3], P[:, 3])
        eye = np.append(centre, 1.0)
    clip = clip_from_camera(P, image_size, near, far)
    return GLCamera(P, clip, eye, right, down, fwd, float(near), float(far), affine)
