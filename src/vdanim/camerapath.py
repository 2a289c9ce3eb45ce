"""Camera paths: a camera for every time t, moving smoothly over the view sphere.

A camera state is an eye position, a target it looks at, an up vector and either a vertical
field of view (projective cameras) or a scale in pixels per world unit (affine cameras). Its
*viewpoint* is the unit vector from the target toward the eye, the quantity the view sphere
blends on (DESIGN.md).

:class:`KeyframedPath` interpolates :class:`CameraKey` s on the view sphere: the direction
from target to eye by spherical interpolation (slerp, Shoemake 1985, or a C¹ spherical
Catmull–Rom spline built from slerps, Shoemake's de Casteljau construction), the distance,
field of view and scale in log space (so they stay positive), the target linearly or by a
Catmull–Rom spline. Presets are exact curves: :func:`orbit`, :func:`freeze_frame` (the
*Matrix* bullet-time circle) and :func:`crane` (top to bottom along a meridian).

Azimuth is measured from +Z (the character's front) toward +X; elevation from the horizontal
plane toward +Y (up).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from vdanim.camera import Camera
from vdanim.camera.model import check_model
from vdanim.errors import DegenerateInputError, InputError, as_points, as_real

__all__ = [
    "CameraState",
    "CameraKey",
    "CameraPath",
    "KeyframedPath",
    "OrbitPath",
    "orbit",
    "freeze_frame",
    "crane",
    "slerp_directions",
    "sphere_log",
    "sphere_exp",
    "smoothstep",
]

_Y = np.array([0.0, 1.0, 0.0])


# -- math on the unit sphere ---------------------------------------------------------------
def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _directions(name: str, v: object) -> np.ndarray:
    """v (..., 3) as finite non-zero vectors scaled to unit length, or an InputError."""
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a numeric array of shape (..., 3)") from None
    if a.ndim == 0 or a.shape[-1] != 3:
        raise InputError(f"{name} must have shape (..., 3), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains NaN or inf; every entry must be finite")
    big = np.abs(a).max(axis=-1, keepdims=True)
    if np.any(big == 0):
        raise InputError(f"{name} holds a zero vector; a direction needs a length")
    n = np.linalg.norm(a / big, axis=-1, keepdims=True) * big
    if np.all(np.abs(n - 1.0) < 1e-12):  # unit already: left bit for bit as given
        return a
    return (a / big) / (n / big)


def _image_size(size: object) -> tuple[int, int]:
    try:
        w, h = (float(v) for v in size)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise InputError(f"image_size must be (width, height) pixels, got {size!r}") from None
    if not (w == int(w) and h == int(h) and w > 0 and h > 0):
        raise InputError(f"image_size must be positive whole pixels, got {size!r}")
    return int(w), int(h)


def _check_camera(model: object, fov_deg: object, scale: object) -> None:
    """The camera model and exactly one of fov_deg (projective) / scale (affine models)."""
    check_model(model)
    if (fov_deg is None) == (scale is None):
        raise InputError("give exactly one of fov_deg (projective) or scale (affine)")
    if model == "projective":
        if fov_deg is None:
            raise InputError("a projective camera needs fov_deg (vertical field of view, "
                             "degrees), not scale; use an affine model for scale")
        f = as_real("fov_deg", fov_deg)
        if not 0 < f < 180:
            raise InputError(f"fov_deg must be in (0, 180) degrees, got {fov_deg}")
    else:
        if scale is None:
            raise InputError(f"camera model {model!r} needs scale (pixels per world unit), not "
                             "fov_deg")
        if not as_real("scale", scale) > 0:
            raise InputError(f"scale must be positive (pixels per world unit), got {scale}")


def slerp_directions(a: np.ndarray, b: np.ndarray, t: float | np.ndarray) -> np.ndarray:
    """Spherical linear interpolation of unit vectors a, b (..., 3) at t (Shoemake 1985):
    ``sin((1−t)Ω)/sin Ω · a + sin(tΩ)/sin Ω · b`` with Ω the angle between them; constant
    angular speed along the shorter great-circle arc. Antipodal a, b have no unique arc and
    raise :class:`DegenerateInputError`."""
    a = _directions("a", a)
    b = _directions("b", b)
    try:
        t = np.asarray(t, dtype=np.float64)[..., None]
    except (TypeError, ValueError):
        raise InputError(f"t must be a number or an array of numbers, got {t!r}") from None
    if not np.all(np.isfinite(t)):
        raise InputError("t must be finite")
    omega = np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))[..., None]
    if np.any(np.pi - omega < 1e-9):
        raise DegenerateInputError(
            "two consecutive camera directions are opposite; the arc between them is not "
            "unique: add a key in between"
        )
    small = omega < 1e-9
    so = np.sin(np.where(small, 1.0, omega))
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * omega) / so)
    wb = np.where(small, t, np.sin(t * omega) / so)
    return _unit(wa * a + wb * b)


def sphere_log(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Log map at unit u (3,) of unit v (3,): the tangent vector at u, length the angle, pointing
    along the great circle toward v (both normalised here)."""
    u = _directions("u", as_points("u", u, (3,)))
    v = _directions("v", as_points("v", v, (3,)))
    c = float(np.dot(u, v))
    perp = v - c * u
    s = float(np.linalg.norm(perp))
    if s < 1e-15:
        if c > 0:
            return np.zeros(3)
        raise DegenerateInputError("the log map of the antipode is not unique")
    return np.arctan2(s, c) * perp / s


def sphere_exp(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Exp map at unit u (3,) of a tangent vector w (3,) (w ⟂ u): the point |w| along w."""
    u = _directions("u", as_points("u", u, (3,)))
    w = as_points("w", w, (3,))
    n = float(np.linalg.norm(w))
    if n < 1e-15:
        return np.array(u, dtype=np.float64)
    return np.cos(n) * u + np.sin(n) * w / n


def smoothstep(u: np.ndarray | float) -> np.ndarray:
    """Ease in and out: 3u² − 2u³ on [0, 1] (clamped), zero slope at both ends."""
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


# -- the camera state ----------------------------------------------------------------------
@dataclass(frozen=True)
class CameraState:
    """eye, target, up: (3,) world, metres. fov_deg: vertical field of view in DEGREES for a
    projective camera; scale: pixels per world unit for an affine one (exactly one is set).
    image_size: (width, height) pixels. model: the Camera model (projective or an affine one).
    """

    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray = field(default_factory=lambda: _Y.copy())
    fov_deg: float | None = 40.0
    scale: float | None = None
    image_size: tuple[int, int] = (1024, 1024)
    model: str = "projective"

    def __post_init__(self) -> None:
        _check_camera(self.model, self.fov_deg, self.scale)

    @property
    def viewpoint(self) -> np.ndarray:
        """Unit vector (3,) from the target toward the eye."""
        return _unit(np.asarray(self.eye, float) - np.asarray(self.target, float))

    @property
    def distance(self) -> float:
        return float(np.linalg.norm(np.asarray(self.eye, float) - np.asarray(self.target, float)))

    def camera(self) -> Camera:
        """The :class:`~vdanim.camera.Camera` of this state."""
        if self.model == "projective":
            f = self.image_size[1] / 2.0 / np.tan(np.radians(self.fov_deg) / 2.0)
            return Camera.look_at(self.eye, self.target, self.up, f, self.image_size)
        return Camera.affine_look_at(
            self.viewpoint, self.target, self.up, self.scale, self.image_size, self.model
        )


@dataclass(frozen=True)
class CameraKey:
    """A camera keyframe. time: seconds. eye, target: (3,) world. fov_deg (projective) or
    scale (affine, pixels per world unit): give exactly one. up: (3,) world."""

    time: float
    eye: np.ndarray
    target: np.ndarray = field(default_factory=lambda: np.zeros(3))
    fov_deg: float | None = None
    scale: float | None = None
    up: np.ndarray = field(default_factory=lambda: _Y.copy())

    def __post_init__(self) -> None:
        object.__setattr__(self, "time", as_real("CameraKey.time", self.time))
        object.__setattr__(self, "eye", as_points("CameraKey.eye", self.eye, (3,)).copy())
        object.__setattr__(self, "target", as_points("CameraKey.target", self.target, (3,)).copy())
        object.__setattr__(self, "up", as_points("CameraKey.up", self.up, (3,)).copy())
        if not np.any(self.up):
            raise InputError(f"camera key at t={self.time}: up is the zero vector")
        if (self.fov_deg is None) == (self.scale is None):
            raise InputError(
                "a CameraKey needs exactly one of fov_deg (projective) or scale (affine)"
            )
        if self.fov_deg is not None and not 0 < self.fov_deg < 180:
            raise InputError(f"fov_deg must be in (0, 180) degrees, got {self.fov_deg}")
        if self.scale is not None and not self.scale > 0:
            raise InputError(f"scale must be positive (pixels per world unit), got {self.scale}")
        view = self.eye - self.target
        if not np.linalg.norm(view) > 1e-9:
            raise DegenerateInputError(f"camera key at t={self.time}: eye equals target")
        u, f = _unit(self.up), _unit(view)
        if np.linalg.norm(np.cross(u, f)) < 1e-9:
            raise DegenerateInputError(f"camera key at t={self.time}: up is parallel to the "
                                       "viewing direction; pick another up vector")

    @classmethod
    def from_camera(cls, time: float, camera: Camera, target: object = (0.0, 0.0, 0.0),
                    distance: float | None = None) -> CameraKey:
        """The key of a (recovered) camera looking at ``target`` (3,): its viewpoint exactly,
        its up vector (image −y) and its focal length (fy) or scale. An affine camera has no
        eye; it is placed ``distance`` (default 10) from the target along its viewpoint."""
        target = as_points("target", target, (3,))
        K, R, _ = camera.decompose()
        vp = camera.viewpoint(target)
        up = -R[1]
        if camera.is_affine:
            d = 10.0 if distance is None else float(distance)
            return cls(time, target + d * vp, target, scale=float(np.sqrt(K[0, 0] * K[1, 1])),
                       up=up)
        eye = camera.center()[:3]
        h = camera.image_size[1] if camera.image_size else 2.0 * K[1, 2]
        fov = float(np.degrees(2.0 * np.arctan(h / 2.0 / K[1, 1])))
        return cls(time, eye, target, fov_deg=fov, up=up)


# -- paths -----------------------------------------------------------------------------------
class CameraPath(ABC):
    """A camera for every time in [start, end] (held constant outside)."""

    start: float
    end: float
    image_size: tuple[int, int]
    model: str

    @abstractmethod
    def state(self, t: float) -> CameraState:
        """The camera state at time t (seconds)."""

    def camera(self, t: float) -> Camera:
        return self.state(t).camera()

    def viewpoint(self, t: float) -> np.ndarray:
        """Unit vector (3,) from the target toward the eye at time t."""
        return self.state(t).viewpoint

    def viewpoints(self, times: Sequence[float] | np.ndarray) -> np.ndarray:
        """(N, 3) viewpoints at N times."""
        return np.array([self.viewpoint(float(t)) for t in np.asarray(times).reshape(-1)])


def _hermite(p0, p1, m0, m1, s, dt):  # noqa: ANN001, ANN202 -- scalar or vector cubic
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * dt * m0
            + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * dt * m1)


class KeyframedPath(CameraPath):
    """Interpolated camera keys (≥ 1, strictly increasing times).

    interpolation: "slerp" — directions by slerp, everything else linearly (continuous, with
    kinks at keys); "smooth" — C¹ everywhere: directions along a spherical Catmull–Rom
    spline (cubic Bézier on the sphere evaluated by de Casteljau with slerps, Shoemake 1985;
    control points from central-difference velocities in the tangent plane, one-sided at the
    ends), the target by a Catmull–Rom spline, distance/fov/scale by cubic Hermite splines in
    log space. Both pass exactly through every key.
    model: "projective" for fov keys; for scale keys "orthographic" (default), "weak_perspective"
    or "affine".
    """

    def __init__(
        self,
        keys: Sequence[CameraKey],
        *,
        interpolation: str = "smooth",
        image_size: Sequence[int] = (1024, 1024),
        model: str | None = None,
    ) -> None:
        if isinstance(keys, str | bytes) or not isinstance(keys, Iterable):
            raise InputError(f"keys must be a list of CameraKey, got {type(keys).__name__}")
        keys = list(keys)
        for k in keys:
            if not isinstance(k, CameraKey):
                raise InputError(f"camera path keys must be CameraKey, got {type(k).__name__}")
        keys = sorted(keys, key=lambda k: k.time)
        if not keys:
            raise InputError("a KeyframedPath needs at least one CameraKey")
        if not isinstance(interpolation, str) or interpolation not in ("slerp", "smooth"):
            raise InputError(
                f"unknown interpolation {interpolation!r}; use 'slerp' or 'smooth'"
            )
        times = np.array([k.time for k in keys])
        if np.any(np.diff(times) <= 0):
            raise InputError("camera keys must have distinct times")
        affine = {k.scale is not None for k in keys}
        if len(affine) != 1:
            raise InputError("camera keys mix fov_deg and scale; use one camera kind per path")
        self.affine = affine.pop()
        if model is None:
            model = "orthographic" if self.affine else "projective"
        check_model(model)
        if (model == "projective") == self.affine:
            raise InputError(f"model {model!r} does not match keys with "
                             + ("scale" if self.affine else "fov_deg"))
        self.model = model
        self.keys = list(keys)
        self.interpolation = interpolation
        self.image_size = _image_size(image_size)
        self.times = times
        self.start, self.end = float(times[0]), float(times[-1])
        off = np.array([k.eye - k.target for k in keys])
        self._dist = np.linalg.norm(off, axis=1)
        self._dirs = off / self._dist[:, None]
        self._targets = np.array([k.target for k in keys])
        self._ups = _unit(np.array([k.up for k in keys]))
        lens = np.tan(np.radians([k.fov_deg for k in keys]) / 2) if not self.affine else \
            np.array([k.scale for k in keys])
        self._log = np.column_stack([np.log(self._dist), np.log(lens)])  # (n, 2)
        for i in range(len(keys) - 1):
            if np.dot(self._dirs[i], self._dirs[i + 1]) < -1 + 1e-12:
                raise DegenerateInputError(
                    f"camera keys at t={times[i]} and t={times[i + 1]} look from opposite "
                    "sides; the arc between them is not unique: add a key in between"
                )
        self._vel = self._sphere_velocities() if interpolation == "smooth" else None

    def _sphere_velocities(self) -> np.ndarray:
        n, t, u = len(self.times), self.times, self._dirs
        vel = np.zeros((n, 3))
        for i in range(n):
            if n == 1:
                break
            if i == 0:
                vel[i] = sphere_log(u[0], u[1]) / (t[1] - t[0])
            elif i == n - 1:
                vel[i] = -sphere_log(u[i], u[i - 1]) / (t[i] - t[i - 1])
            else:
                vel[i] = (sphere_log(u[i], u[i + 1]) - sphere_log(u[i], u[i - 1])) / (
                    t[i + 1] - t[i - 1])
        return vel

    def _fd(self, values: np.ndarray) -> np.ndarray:
        """Catmull–Rom (finite-difference) derivatives of values (n, ...) over the key times."""
        t = self.times
        m = np.zeros_like(values)
        if len(t) > 1:
            m[0] = (values[1] - values[0]) / (t[1] - t[0])
            m[-1] = (values[-1] - values[-2]) / (t[-1] - t[-2])
            m[1:-1] = (values[2:] - values[:-2]) / (t[2:] - t[:-2]).reshape(
                (-1,) + (1,) * (values.ndim - 1))
        return m

    def state(self, t: float) -> CameraState:
        t = float(np.clip(as_real("t", t), self.start, self.end))
        i = int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0,
                        max(len(self.times) - 2, 0)))
        if len(self.times) == 1:
            return self._make(self._dirs[0], self._targets[0], self._ups[0], self._log[0])
        t0, t1 = self.times[i], self.times[i + 1]
        dt = t1 - t0
        s = (t - t0) / dt
        if self.interpolation == "slerp":
            d = slerp_directions(self._dirs[i], self._dirs[i + 1], s)
            target = (1 - s) * self._targets[i] + s * self._targets[i + 1]
            logs = (1 - s) * self._log[i] + s * self._log[i + 1]
        else:
            assert self._vel is not None
            b0, b3 = self._dirs[i], self._dirs[i + 1]
            b1 = sphere_exp(b0, self._vel[i] * dt / 3)
            b2 = sphere_exp(b3, -self._vel[i + 1] * dt / 3)
            # de Casteljau with slerps (Shoemake 1985, §5)
            c0, c1, c2 = (slerp_directions(b0, b1, s), slerp_directions(b1, b2, s),
                          slerp_directions(b2, b3, s))
            e0, e1 = slerp_directions(c0, c1, s), slerp_directions(c1, c2, s)
            d = slerp_directions(e0, e1, s)
            mt, ml = self._fd(self._targets), self._fd(self._log)
            target = _hermite(self._targets[i], self._targets[i + 1], mt[i], mt[i + 1], s, dt)
            logs = _hermite(self._log[i], self._log[i + 1], ml[i], ml[i + 1], s, dt)
        up = slerp_directions(self._ups[i], self._ups[i + 1], s)
        return self._make(d, target, up, logs)

    def _make(self, d: np.ndarray, target: np.ndarray, up: np.ndarray,
              logs: np.ndarray) -> CameraState:
        dist, lens = np.exp(logs)
        kw: dict[str, Any] = (
            {"fov_deg": None, "scale": float(lens)} if self.affine
            else {"fov_deg": float(np.degrees(2 * np.arctan(lens))), "scale": None}
        )
        return CameraState(target + dist * d, target.copy(), up, image_size=self.image_size,
                           model=self.model, **kw)

    def with_key(self, key: CameraKey) -> KeyframedPath:
        """A new path with ``key`` added (replacing a key at the same time)."""
        if not isinstance(key, CameraKey):
            raise InputError(f"with_key needs a CameraKey, got {type(key).__name__}")
        keys = [k for k in self.keys if k.time != key.time] + [key]
        return KeyframedPath(keys, interpolation=self.interpolation,
                             image_size=self.image_size, model=self.model)


@dataclass(frozen=True)
class OrbitPath(CameraPath):
    """An exact circle of latitude or meridian arc about ``target``: azimuth and elevation
    (DEGREES) run from their start to their end values over [start, end] with ``easing``
    ("linear" or "smooth" = smoothstep). Up is the tangent of increasing elevation, so the
    camera may pass over the poles. radius: metres. fov_deg (projective) or scale (affine)."""

    target: np.ndarray
    radius: float
    azimuth_deg: tuple[float, float]
    elevation_deg: tuple[float, float]
    start: float = 0.0
    end: float = 4.0
    easing: str = "linear"
    fov_deg: float | None = 40.0
    scale: float | None = None
    image_size: tuple[int, int] = (1024, 1024)
    model: str = "projective"

    def __post_init__(self) -> None:
        object.__setattr__(self, "target", as_points("target", self.target, (3,)).copy())
        if not isinstance(self.easing, str) or self.easing not in ("linear", "smooth"):
            raise InputError(f"unknown easing {self.easing!r}; use 'linear' or 'smooth'")
        if not as_real("radius", self.radius) > 0:
            raise InputError(f"radius must be positive, got {self.radius}")
        for name in ("start", "end"):
            object.__setattr__(self, name, as_real(name, getattr(self, name)))
        if not self.end > self.start:
            raise InputError(f"end ({self.end}) must be after start ({self.start})")
        for name in ("azimuth_deg", "elevation_deg"):
            try:
                a, b = getattr(self, name)
            except (TypeError, ValueError):
                raise InputError(f"{name} must be (start, end) degrees, got "
                                 f"{getattr(self, name)!r}") from None
            object.__setattr__(self, name, (as_real(name, a), as_real(name, b)))
        _check_camera(self.model, self.fov_deg, self.scale)
        object.__setattr__(self, "image_size", _image_size(self.image_size))

    def angles(self, t: float) -> tuple[float, float]:
        """(azimuth, elevation) in radians at time t."""
        u = np.clip((t - self.start) / (self.end - self.start), 0.0, 1.0)
        s = float(smoothstep(u)) if self.easing == "smooth" else float(u)
        a = np.radians(self.azimuth_deg[0] + s * (self.azimuth_deg[1] - self.azimuth_deg[0]))
        e = np.radians(self.elevation_deg[0]
                       + s * (self.elevation_deg[1] - self.elevation_deg[0]))
        return float(a), float(e)

    def state(self, t: float) -> CameraState:
        a, e = self.angles(as_real("t", t))
        d = np.array([np.cos(e) * np.sin(a), np.sin(e), np.cos(e) * np.cos(a)])
        up = np.array([-np.sin(e) * np.sin(a), np.cos(e), -np.sin(e) * np.cos(a)])
        return CameraState(self.target + self.radius * d, self.target.copy(), up, self.fov_deg,
                           self.scale, self.image_size, self.model)

    def shifted(self, dt: float) -> OrbitPath:
        return replace(self, start=self.start + dt, end=self.end + dt)


def orbit(target: object = (0.0, 0.0, 0.0), radius: float = 4.0, *, elevation_deg: float = 15.0,
          start_azimuth_deg: float = 0.0, turns: float = 1.0, start: float = 0.0,
          duration: float = 4.0, **camera: Any) -> OrbitPath:
    """A constant-speed orbit at fixed elevation, ``turns`` times round (negative: clockwise
    seen from above). camera: fov_deg / scale / image_size / model."""
    start_azimuth_deg, turns = as_real("start_azimuth_deg", start_azimuth_deg), as_real(
        "turns", turns)
    start, duration = as_real("start", start), as_real("duration", duration)
    return OrbitPath(np.asarray(target, float), radius,
                     (start_azimuth_deg, start_azimuth_deg + 360.0 * turns),
                     (elevation_deg, elevation_deg), start, start + duration, "linear", **camera)


def freeze_frame(target: object = (0.0, 0.0, 0.0), radius: float = 3.0, *,
                 arc_deg: float = 360.0, start_azimuth_deg: float = 0.0,
                 elevation_deg: float = 0.0, start: float = 0.0, duration: float = 3.0,
                 **camera: Any) -> OrbitPath:
    """The *Matrix* freeze-frame shot: a circle about the frozen subject at its own height,
    ``arc_deg`` round, easing in and out (the camera accelerates from rest and stops)."""
    start_azimuth_deg, arc_deg = as_real("start_azimuth_deg", start_azimuth_deg), as_real(
        "arc_deg", arc_deg)
    start, duration = as_real("start", start), as_real("duration", duration)
    return OrbitPath(np.asarray(target, float), radius,
                     (start_azimuth_deg, start_azimuth_deg + arc_deg),
                     (elevation_deg, elevation_deg), start, start + duration, "smooth", **camera)


def crane(target: object = (0.0, 0.0, 0.0), radius: float = 4.0, *, azimuth_deg: float = 0.0,
          top_deg: float = 85.0, bottom_deg: float = -20.0, start: float = 0.0,
          duration: float = 3.0, **camera: Any) -> OrbitPath:
    """A crane shot: from ``top_deg`` elevation down the meridian at ``azimuth_deg`` to
    ``bottom_deg``, easing in and out."""
    top_deg, bottom_deg = as_real("top_deg", top_deg), as_real("bottom_deg", bottom_deg)
    start, duration = as_real("start", start), as_real("duration", duration)
    if not -90 <= bottom_deg < top_deg <= 90:
        raise InputError(f"need -90 ≤ bottom_deg < top_deg ≤ 90, got {bottom_deg}, {top_deg}")
    return OrbitPath(np.asarray(target, float), radius, (azimuth_deg, azimuth_deg),
                     (top_deg, bottom_deg), start, start + duration, "smooth", **camera)
