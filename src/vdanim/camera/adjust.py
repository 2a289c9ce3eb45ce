"""Correcting a recovered camera by hand (paper §4.2: "the recovered view can be corrected
by the animator"): orbit it about a target point, dolly it toward the target, zoom it.

Every correction keeps the *target's* pixel where it was, so the character stays put on the
sketch while the view turns around it. Works for every model of :mod:`vdanim.camera.model`:

- projective ``P = K [R | t]`` (decomposed by :meth:`Camera.decompose`, rebuilt with
  :meth:`Camera.from_KRt`): orbit turns the centre C about the target T and the rotation
  with it (``C' = T + Q (C − T)``, ``R' = R Qᵀ``); dolly scales ``C − T``; zoom scales the
  focal lengths (K's first two rows, skew included) about the principal point.
- affine ``P = [M | p; 0 0 0 1]``: orbit turns M (``M' = M Qᵀ``), dolly and zoom both scale
  it (an affine camera has no distance), and ``p`` is set so that T projects where it did.

``Q`` turns by ``yaw`` about the image's up axis and then by ``pitch`` about its right axis
(both through T, in degrees; positive yaw brings the camera round to its right, positive
pitch raises it). The camera returned has no fit (it is hand-set); its model and image size
are kept.
"""

from __future__ import annotations

import numpy as np

from vdanim.camera.model import Camera
from vdanim.errors import InputError, as_number, as_points

__all__ = ["adjust_camera"]


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` radians about the unit ``axis`` (Rodrigues)."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def _image_axes(camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """(right, down) unit world axes of the image."""
    if camera.is_affine:
        M = camera.P[:2, :3]
        right = M[0] / np.linalg.norm(M[0])
        down = M[1] - (M[1] @ right) * right
        return right, down / np.linalg.norm(down)
    _, R, _ = camera.decompose()
    return R[0], R[1]


def adjust_camera(camera: Camera, target: object, *, yaw: float = 0.0, pitch: float = 0.0,
                  dolly: float = 1.0, zoom: float = 1.0) -> Camera:
    """``camera`` corrected by hand: orbited by ``yaw`` and ``pitch`` degrees about
    ``target`` (3,) metres (e.g. the root), its distance to the target multiplied by
    ``dolly`` (> 0; < 1 moves closer) and its focal length by ``zoom`` (> 0; > 1 narrows the
    field of view). ``target`` keeps its pixel. See the module docstring."""
    if not isinstance(camera, Camera):
        raise InputError(f"adjust_camera needs a Camera, got {type(camera).__name__}")
    T = as_points("target", target, (3,))
    yaw = np.radians(as_number("yaw (degrees)", yaw))
    pitch = np.radians(as_number("pitch (degrees)", pitch))
    dolly = as_number("dolly", dolly, positive=True)
    zoom = as_number("zoom", zoom, positive=True)
    right, down = _image_axes(camera)
    Q = _axis_rotation(right, -pitch) @ _axis_rotation(-down, yaw)
    x_t = camera.project(T)
    if camera.is_affine:
        M = camera.P[:2, :3] @ Q.T * (zoom / dolly)
        P = np.zeros((3, 4))
        P[:2, :3] = M
        P[:2, 3] = x_t - M @ T
        P[2, 3] = 1.0
        return Camera(P, camera.model, camera.image_size)
    K, R, t = camera.decompose()
    C = -R.T @ t
    C2 = T + dolly * (Q @ (C - T))
    R2 = R @ Q.T
    K2 = K.copy()
    K2[:2, :2] *= zoom
    # keep the target's pixel: move the principal point by the shift the zoom gives it
    out = Camera.from_KRt(K2, R2, -R2 @ C2, camera.image_size)
    shift = x_t - out.project(T)
    K2[:2, 2] += shift
    return Camera.from_KRt(K2, R2, -R2 @ C2, camera.image_size)
