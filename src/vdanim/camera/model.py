"""The :class:`Camera`: a (3, 4) matrix ``P`` with its model name, image size and fit quality.

The class is thin: the maths lives in :mod:`vdanim.camera.geometry` (projection, centre,
viewpoint, back-projection, Eq. 4) and :mod:`vdanim.camera.decompose` (K, R, t).

Camera models (paper §4.2; Hartley & Zisserman ch. 6):

======================  =====================================  =====  ===  ==============
model                   form of P                              marks  dof  3D points
======================  =====================================  =====  ===  ==============
``projective``          K [R | t], general 3×4, finite centre  ≥ 6    11   not coplanar
``perspective``         K [R | t], K = [[f, 0, cx], [0, f, cy]  ≥ 4    7    not collinear
``affine``              [M₂ₓ₃ | t; 0 0 0 1]                    ≥ 4    8    not coplanar
``weak_perspective``    [s·R₂ | t; 0 0 0 1], R₂ orthonormal    ≥ 3    6    not collinear
``orthographic``        [s·R₂ | t; 0 0 0 1], s given           ≥ 3    5    not collinear
======================  =====================================  =====  ===  ==============

(perspective: (cx, cy) known; with f given 3 marks and 6 dof, upright one dof fewer.)

A perspective camera *is* a projective matrix with priors (square pixels, zero skew, a known
principal point): its :attr:`Camera.model` is ``"projective"`` and its ``fit.model`` says
``"perspective"``. ``"auto"`` is not a model a camera has but a choice ``recover`` makes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from vdanim.camera.decompose import decompose_affine, decompose_projective
from vdanim.camera.fit import CameraFit
from vdanim.camera.geometry import center as _center
from vdanim.camera.geometry import closest_on_ray as _closest_on_ray
from vdanim.camera.geometry import forward as _forward
from vdanim.camera.geometry import in_front as _in_front
from vdanim.camera.geometry import project as _project
from vdanim.camera.geometry import rays as _rays
from vdanim.camera.geometry import viewpoint as _viewpoint
from vdanim.camera.views import describe_viewpoint
from vdanim.errors import DegenerateInputError, InputError, as_number, as_points
from vdanim.rotations import cross3
from vdanim.tolerances import tol

__all__ = [
    "Camera", "MODELS", "CAMERA_MODELS", "FIT_MODELS", "AFFINE_MODELS", "MIN_POINTS", "DOF",
    "check_model", "check_recover_model", "check_image_size",
]

#: the structure of a camera's P: what :attr:`Camera.model` can be
CAMERA_MODELS: tuple[str, ...] = ("projective", "affine", "weak_perspective", "orthographic")
#: what a fit can be (:attr:`CameraFit.model`): the camera models and the pinhole with priors
FIT_MODELS: tuple[str, ...] = (*CAMERA_MODELS, "perspective")
#: what ``recover(model=...)`` accepts: every fit model, and ``"auto"`` (choose among them)
MODELS: tuple[str, ...] = (*FIT_MODELS, "auto")
AFFINE_MODELS: frozenset[str] = frozenset({"affine", "weak_perspective", "orthographic"})
#: the fewest marks each model can be recovered from (perspective with a given focal length
#: needs 3; ``auto`` as many as its simplest candidate)
MIN_POINTS: Mapping[str, int] = {
    "projective": 6, "affine": 4, "weak_perspective": 3, "orthographic": 3, "perspective": 4,
    "auto": 3,
}
#: degrees of freedom d of each model (the d of Hartley & Zisserman's Result 5.2); a
#: perspective fit with a given focal length has 6, and upright one fewer (``fit.dof``)
DOF: Mapping[str, int] = {
    "projective": 11, "affine": 8, "weak_perspective": 6, "orthographic": 5, "perspective": 7,
}

_FORMAT = "vdanim.camera"
_VERSION = 1


def check_model(model: object) -> str:
    """Return ``model`` if it is one of :data:`CAMERA_MODELS` (the structure of a camera's
    P), else raise :class:`InputError`."""
    if not isinstance(model, str) or model not in CAMERA_MODELS:
        hint = ("; a perspective camera is a 'projective' camera (its fit.model says "
                "'perspective')" if model in ("perspective", "auto") else "")
        raise InputError(
            f"unknown camera model {model!r}; choose one of "
            + ", ".join(map(repr, CAMERA_MODELS)) + hint
        )
    return model


def check_recover_model(model: object) -> str:
    """Return ``model`` if it is one of :data:`MODELS` (what ``recover`` fits), else raise
    :class:`InputError`."""
    if not isinstance(model, str) or model not in MODELS:
        raise InputError(
            f"unknown camera model {model!r}; choose one of " + ", ".join(map(repr, MODELS))
        )
    return model


def check_image_size(image_size: object) -> tuple[int, int] | None:
    """``image_size`` as (width, height) whole positive pixels, or None; else InputError."""
    if image_size is None:
        return None
    try:
        values = [float(v) for v in image_size]  # type: ignore[union-attr]
        if len(values) != 2 or not all(np.isfinite(v) and v.is_integer() for v in values):
            raise ValueError
        w, h = (int(v) for v in values)
    except (TypeError, ValueError):
        raise InputError(
            f"image_size must be (width, height), whole numbers of pixels, got {image_size!r}"
        ) from None
    if w <= 0 or h <= 0:
        raise InputError(f"image_size must be positive (width, height), got {(w, h)}")
    return (w, h)


def _check_P(P: np.ndarray, model: str) -> np.ndarray:
    """Validate the structure ``model`` imposes on ``P`` (3, 4); return a read-only copy."""
    P = np.array(P, dtype=np.float64)
    norm = np.abs(P).max()
    if not norm > 0:
        raise InputError("P is all zeros, which is not a camera")
    Pu = P / norm  # the structural checks below run at unit scale (no overflow)
    if model in AFFINE_MODELS:
        if np.abs(Pu[2, :3]).max() > tol.rank or abs(Pu[2, 3]) <= tol.zero:
            raise InputError(
                f"an {model} camera's last row must be (0, 0, 0, 1), got {P[2].tolist()}"
            )
        P /= P[2, 3]
        P[2, :3] = 0.0
        m1, m2 = P[0, :3], P[1, :3]
        if np.linalg.norm(cross3(m1, m2)) <= tol.rank * max(m1 @ m1, m2 @ m2, tol.zero):
            raise DegenerateInputError(
                f"the first two rows of this {model} camera are parallel: it sees a line"
            )
        if model != "affine":
            n1, n2 = np.linalg.norm(m1), np.linalg.norm(m2)
            if abs(n1 - n2) > 1e-6 * n1 or abs(m1 @ m2) > 1e-6 * n1 * n2:
                raise InputError(
                    f"a {model} camera is [s·R₂ | t]: its first two rows must be orthogonal "
                    "and of equal length; use model='affine' for a general affine camera"
                )
    else:
        M = Pu[:, :3]  # compare det M with its Hadamard bound, the product of the row norms
        if abs(np.linalg.det(M)) <= tol.rank * np.prod(np.linalg.norm(M, axis=1)):
            raise DegenerateInputError(
                "this projective camera has its centre at infinity (det M = 0); "
                "use an affine model for it"
            )
    P.setflags(write=False)
    return P


@dataclass(frozen=True, eq=False)
class Camera:
    """A camera ``P`` (3, 4): homogeneous world points → homogeneous pixels (x right, y down).

    Attributes
    ----------
    P : (3, 4) float, read-only. Affine models have last row (0, 0, 0, 1); a projective P is
        only defined up to scale (sign included) and every method is invariant to it.
    model : one of :data:`CAMERA_MODELS` (a perspective fit is a ``"projective"`` camera).
    image_size : (width, height) in pixels, or None when unknown.
    fit : how well the camera fits the marks it was recovered from (None if built by hand).
    """

    P: np.ndarray
    model: str = "projective"
    image_size: tuple[int, int] | None = None
    fit: CameraFit | None = None

    def __post_init__(self) -> None:
        model = check_model(self.model)
        P = _check_P(as_points("P", self.P, (3, 4)), model)
        object.__setattr__(self, "P", P)
        object.__setattr__(self, "image_size", check_image_size(self.image_size))

    # -- properties -------------------------------------------------------------------------
    @property
    def is_affine(self) -> bool:
        """True for the affine, weak perspective and orthographic models (centre at infinity)."""
        return self.model in AFFINE_MODELS

    # -- geometry (delegates to vdanim.camera.geometry) -------------------------------------
    def project(self, points3d: object) -> np.ndarray:
        """Pixels (N, 2) of world points ``points3d`` (N, 3) (or (2,) for one (3,) point).

        A point on or behind a projective camera (depth ≤ 0, see :meth:`in_front`) is not
        seen: its pixel is (NaN, NaN) — the formula π(P X) would give it the pixel of its
        mirror image in front, which no drawing of it can show. Affine cameras see every
        point."""
        X = np.asarray(points3d, dtype=np.float64)
        one = X.ndim == 1
        X = as_points("points3d", X, (3,))[None] if one else as_points("points3d", X, (None, 3))
        x = _project(self.P, X)
        if not self.is_affine:
            x[~_in_front(self.P, X, False)] = np.nan
        return x[0] if one else x

    def in_front(self, points3d: object) -> np.ndarray:
        """(N,) bool: which world points ``points3d`` (N, 3) are in front of the camera
        (depth > 0; always True for the affine models, which have no centre)."""
        return _in_front(self.P, as_points("points3d", points3d, (None, 3)), self.is_affine)

    def center(self) -> np.ndarray:
        """Homogeneous camera centre (4,): (C, 1) for a projective camera; for affine cameras
        the point at infinity (v, 0) with v the unit direction toward the camera."""
        return _center(self.P, self.is_affine)

    def viewpoint(self, target: object = (0.0, 0.0, 0.0)) -> np.ndarray:
        """Unit vector (3,) from ``target`` (3,) (e.g. the skeleton root) toward the camera."""
        return _viewpoint(self.P, as_points("target", target, (3,)), self.is_affine)

    def describe(self, target: object = (0.0, 0.0, 0.0)) -> str:
        """The viewpoint from ``target`` (3,) in words, e.g. "front, 12° from below, 5° to
        the character's left" (:func:`vdanim.camera.views.describe_viewpoint`)."""
        return describe_viewpoint(self.viewpoint(target))

    def forward(self) -> np.ndarray:
        """Unit viewing direction (3,): the camera's +z axis in world coordinates."""
        return _forward(self.P, self.is_affine)

    def ray(self, points2d: object) -> tuple[np.ndarray, np.ndarray]:
        """Back-projected rays (paper Eq. 3) of pixels ``points2d`` (N, 2).

        Returns ``(origins, directions)``, both (N, 3): unit directions point away from the
        camera into the scene. A projective camera's origins are its centre; an affine
        camera's rays are parallel and their origins are the points of the rays nearest the
        world origin.
        """
        return _rays(self.P, as_points("points2d", points2d, (None, 2)), self.is_affine)

    def closest_on_ray(self, pixel: object, point: object) -> np.ndarray:
        """Paper Eq. 4: the point that ``P`` projects onto ``pixel`` nearest to ``point``.

        ``pixel`` (2,) with ``point`` (3,) gives (3,); (N, 2) with (N, 3) gives (N, 3)
        (either side may also be a single row, which is broadcast).
        """
        x = np.asarray(pixel, dtype=np.float64)
        E = np.asarray(point, dtype=np.float64)
        single = x.ndim == 1 and E.ndim == 1
        x = as_points("pixel", x, (2,))[None] if x.ndim == 1 else as_points("pixel", x, (None, 2))
        E = as_points("point", E, (3,))[None] if E.ndim == 1 else as_points("point", E, (None, 3))
        if len(x) != len(E) and 1 not in (len(x), len(E)):
            raise InputError(
                f"pixel and point must have the same number of rows, got {len(x)} and {len(E)}"
            )
        out = _closest_on_ray(self.P, x, E)
        return out[0] if single else out

    def decompose(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``K, R, t`` — see :func:`vdanim.camera.decompose.decompose_projective` and, for the
        affine models, :func:`vdanim.camera.decompose.decompose_affine`."""
        if self.is_affine:
            return decompose_affine(self.P)
        return decompose_projective(self.P)

    # -- constructors -----------------------------------------------------------------------
    @classmethod
    def from_KRt(
        cls,
        K: object,
        R: object,
        t: object,
        image_size: Sequence[int] | None = None,
    ) -> Camera:
        """Projective camera ``P = K [R | t]``: ``K`` (3, 3) upper triangular with positive
        diagonal (pixels), ``R`` (3, 3) world→camera rotation, ``t`` (3,) world units."""
        K = as_points("K", K, (3, 3))
        R = as_points("R", R, (3, 3))
        t = as_points("t", t, (3,))
        if np.abs(np.tril(K, -1)).max() > 0 or np.any(np.diag(K) <= 0):
            raise InputError("K must be upper triangular with a positive diagonal")
        _check_rotation(R)
        return cls(K @ np.column_stack([R, t]), "projective", image_size)

    @classmethod
    def look_at(
        cls,
        eye: object,
        target: object = (0.0, 0.0, 0.0),
        up: object = (0.0, 1.0, 0.0),
        focal_px: float = 1000.0,
        image_size: Sequence[int] = (1024, 1024),
    ) -> Camera:
        """Projective camera at ``eye`` (3,) looking at ``target`` (3,), world units.

        Image up is as close to ``up`` (3,) as possible; focal length ``focal_px`` in pixels;
        the principal point is the centre of ``image_size`` (width, height) pixels.
        """
        eye = as_points("eye", eye, (3,))
        R = _look_rotation(as_points("target", target, (3,)) - eye, as_points("up", up, (3,)))
        size = check_image_size(image_size)
        focal_px = as_number("focal_px", focal_px, positive=True)
        K = np.array([[focal_px, 0, size[0] / 2], [0, focal_px, size[1] / 2], [0, 0, 1.0]])
        return cls.from_KRt(K, R, -R @ eye, size)

    @classmethod
    def affine_look_at(
        cls,
        direction: object,
        target: object = (0.0, 0.0, 0.0),
        up: object = (0.0, 1.0, 0.0),
        scale: float = 100.0,
        image_size: Sequence[int] = (1024, 1024),
        model: str = "orthographic",
    ) -> Camera:
        """Scaled orthographic camera ``[scale·R₂ | t]`` seen from ``direction`` (3,).

        ``direction`` is the viewpoint: from ``target`` toward the camera (it is normalised).
        ``target`` projects onto the centre of ``image_size``; ``scale`` is pixels per world
        unit. ``model`` is 'orthographic', 'weak_perspective' or 'affine' (the same matrix,
        labelled for the model that will use it).
        """
        check_model(model)
        if model not in AFFINE_MODELS:
            raise InputError(f"affine_look_at makes affine cameras, not {model!r}")
        target = as_points("target", target, (3,))
        R = _look_rotation(-as_points("direction", direction, (3,)), as_points("up", up, (3,)))
        size = check_image_size(image_size)
        scale = as_number("scale", scale, positive=True)  # pixels per world unit
        P = np.zeros((3, 4))
        P[:2, :3] = scale * R[:2]
        P[:2, 3] = np.array(size, dtype=np.float64) / 2 - scale * R[:2] @ target
        P[2, 3] = 1.0
        return cls(P, model, size)

    # -- serialisation ----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe dict (lists and floats) that :meth:`from_dict` turns back into this."""
        return {
            "format": _FORMAT,
            "version": _VERSION,
            "model": self.model,
            "P": self.P.tolist(),
            "image_size": None if self.image_size is None else list(self.image_size),
            "fit": None if self.fit is None else self.fit.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Camera:
        """Rebuild a camera from :meth:`to_dict`; errors name the field that is wrong."""
        if not isinstance(data, Mapping):
            raise InputError(f"a camera must be a JSON object, got {type(data).__name__}")
        if data.get("format", _FORMAT) != _FORMAT:
            raise InputError(f"camera.format must be {_FORMAT!r}, got {data.get('format')!r}")
        if data.get("version", _VERSION) != _VERSION:
            raise InputError(
                f"camera.version {data.get('version')!r} is not supported (expected {_VERSION})"
            )
        for key in ("model", "P"):
            if key not in data:
                raise InputError(f"camera.{key} is missing")
        fit = data.get("fit")
        return cls(
            as_points("camera.P", data["P"], (3, 4)),
            data["model"],
            data.get("image_size"),
            None if fit is None else CameraFit.from_dict(fit, cls.from_dict),
        )


def _look_rotation(forward: np.ndarray, up: np.ndarray) -> np.ndarray:
    """World→camera rotation (3, 3) whose rows are the camera's x (right), y (down) and
    z (forward, along ``forward``) axes in world coordinates, image up nearest ``up``."""
    f_norm = np.linalg.norm(forward)
    if not f_norm > tol.zero:
        raise DegenerateInputError(
            "the viewing direction is zero (eye == target, or direction (0, 0, 0))"
        )
    f = forward / f_norm
    right = cross3(f, up)
    r_norm = np.linalg.norm(right)
    if not r_norm > tol.rank * max(np.linalg.norm(up), tol.zero):
        raise DegenerateInputError(
            "up is parallel to the viewing direction; pick another up vector"
        )
    right /= r_norm
    down = cross3(f, right)
    return np.stack([right, down, f])


def _check_rotation(R: np.ndarray) -> None:
    if np.abs(R @ R.T - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
        raise InputError("R must be a rotation matrix (orthonormal, det R = +1)")
