"""Camera recovery engine (paper §4.2): cameras from 2D–3D correspondences.

Marks are pixels ``x`` (N, 2), x right, y down, origin top-left; the points they mark are
world points ``X`` (N, 3) (+Y up, metres). A camera is a (3, 4) matrix ``P``.

>>> from vdanim.camera import recover, Camera
>>> cam = recover(points2d, points3d, model="projective")  # doctest: +SKIP
>>> cam.viewpoint(root), cam.fit.rms                       # doctest: +SKIP

Modules, one concept each: :mod:`.model` (the Camera class and the four models),
:mod:`.resection` (``recover``), :mod:`.projective` (DLT, Gold Standard), :mod:`.affine`
(affine Gold Standard), :mod:`.scaled_orthographic` (weak perspective, orthographic),
:mod:`.robust` (RANSAC), :mod:`.normalize` (HZ normalisation), :mod:`.lm`
(Levenberg–Marquardt), :mod:`.geometry` (projection, viewpoint, rays, Eq. 4),
:mod:`.decompose` (K, R, t), :mod:`.fit` (fit quality), :mod:`.synthetic` (test scenes).
"""

from vdanim.camera.fit import CameraFit, Candidate, ModelSelection, ViewCheck, ml_residual
from vdanim.camera.model import (
    AFFINE_MODELS,
    CAMERA_MODELS,
    DOF,
    FIT_MODELS,
    MIN_POINTS,
    MODELS,
    Camera,
)
from vdanim.camera.resection import recover
from vdanim.camera.views import VIEWS, azimuth_elevation, describe_viewpoint, view_direction

__all__ = [
    "recover",
    "Camera",
    "CameraFit",
    "ModelSelection",
    "Candidate",
    "ViewCheck",
    "describe_viewpoint",
    "azimuth_elevation",
    "view_direction",
    "VIEWS",
    "ml_residual",
    "MODELS",
    "CAMERA_MODELS",
    "FIT_MODELS",
    "AFFINE_MODELS",
    "MIN_POINTS",
    "DOF",
]
