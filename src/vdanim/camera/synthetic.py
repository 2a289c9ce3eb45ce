"""Seeded synthetic scenes for tests, benchmarks and the demo: world points ``X`` (N, 3)
(+Y up, metres, a figure facing +Z) seen by a known camera, marks ``x`` (N, 2) in pixels.

Two regimes, as in the paper (§4.2): *close-ups*, perspective cameras whose distance is
comparable to the figure's depth, and *distant* views, where an affine camera fits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vdanim.camera.model import Camera

__all__ = [
    "MANNEQUIN_JOINTS",
    "TORSO_JOINTS",
    "torso_joints",
    "pinhole_camera",
    "mannequin_joints",
    "random_direction",
    "random_points",
    "closeup_camera",
    "distant_camera",
    "Scene",
    "make_scene",
]

#: A small standing mannequin (metres, +Y up, facing +Z), root = pelvis at (0, 1, 0); the
#: arms reach forward and one knee is bent, so the joints are far from coplanar.
MANNEQUIN_JOINTS: dict[str, tuple[float, float, float]] = {
    "pelvis": (0.0, 1.0, 0.0),
    "spine": (0.0, 1.25, -0.02),
    "neck": (0.0, 1.5, 0.0),
    "head": (0.0, 1.68, 0.04),
    "l_shoulder": (0.19, 1.45, 0.0),
    "l_elbow": (0.3, 1.22, 0.12),
    "l_wrist": (0.3, 1.1, 0.35),
    "r_shoulder": (-0.19, 1.45, 0.0),
    "r_elbow": (-0.32, 1.2, -0.05),
    "r_wrist": (-0.38, 0.98, 0.05),
    "l_hip": (0.1, 0.95, 0.0),
    "l_knee": (0.12, 0.55, 0.18),
    "l_ankle": (0.12, 0.2, 0.05),
    "r_hip": (-0.1, 0.95, 0.0),
    "r_knee": (-0.1, 0.52, 0.0),
    "r_ankle": (-0.1, 0.08, -0.05),
}


#: The six rigid marks a drawing has — pelvis, hips, shoulders, head — placed like the bundled
#: mannequin's (metres, +Y up, facing +Z): 0.33 m wide, 0.59 m tall and only 4.5 cm deep, a
#: thickness σ₃/σ₁ of 2 %. Nearly planar: the case the perspective priors are for.
TORSO_JOINTS: dict[str, tuple[float, float, float]] = {
    "pelvis": (0.0, 0.97, 0.028),
    "l_hip": (0.081, 0.88, 0.025),
    "r_hip": (-0.081, 0.88, 0.025),
    "l_shoulder": (0.165, 1.398, -0.017),
    "r_shoulder": (-0.165, 1.398, -0.017),
    "head": (0.0, 1.559, -0.016),
}


def torso_joints() -> tuple[list[str], np.ndarray]:
    """Names (6,) and positions (6, 3), metres, of :data:`TORSO_JOINTS`; row 0 is the root."""
    return list(TORSO_JOINTS), np.array(list(TORSO_JOINTS.values()), dtype=np.float64)


def pinhole_camera(viewpoint: object, target: object, distance: float, focal_px: float,
                   image_size: tuple[int, int] = (1024, 1024),
                   aim: object = (0.0, 0.0, 0.0)) -> Camera:
    """A pinhole that satisfies the perspective model's priors (square pixels, no skew, the
    principal point at the image centre, no roll): ``distance`` metres from ``target`` (3,)
    along ``viewpoint`` (3,), looking at ``target + aim`` (3,), focal ``focal_px`` pixels."""
    v = np.asarray(viewpoint, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    eye = target + distance * v / np.linalg.norm(v)
    return Camera.look_at(eye, target + np.asarray(aim, dtype=np.float64), (0, 1, 0), focal_px,
                          image_size)


def mannequin_joints() -> tuple[list[str], np.ndarray]:
    """Joint ``names`` (J,) and positions (J, 3), metres; joint 0 is the root (pelvis)."""
    return list(MANNEQUIN_JOINTS), np.array(list(MANNEQUIN_JOINTS.values()), dtype=np.float64)


def random_direction(rng: np.random.Generator, min_elevation: float = -0.6,
                     max_elevation: float = 0.8) -> np.ndarray:
    """A unit vector (3,) with azimuth uniform and elevation (radians) in the given range."""
    az = rng.uniform(0.0, 2.0 * np.pi)
    el = rng.uniform(min_elevation, max_elevation)
    return np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])


def random_points(rng: np.random.Generator, n: int, size: float = 1.0) -> np.ndarray:
    """``n`` points (n, 3) uniform in a figure-shaped box (0.6·size wide, 1.8·size tall,
    0.5·size deep) standing on the ground, centred on x = z = 0."""
    lo = np.array([-0.3, 0.0, -0.25]) * size
    hi = np.array([0.3, 1.8, 0.25]) * size
    return rng.uniform(lo, hi, size=(n, 3))


def closeup_camera(rng: np.random.Generator, target: np.ndarray,
                   image_size: tuple[int, int] = (1024, 1024), max_skew: float = 2.0) -> Camera:
    """A perspective close-up: 1.5–3 m from ``target`` (3,), focal 600–1000 px, a slightly
    off-centre principal point, unequal focal lengths and a skew up to ``max_skew`` pixels
    (a general 11-dof camera; ``max_skew=0`` for a 10-dof one)."""
    eye = target + rng.uniform(1.5, 3.0) * random_direction(rng)
    base = Camera.look_at(eye, target, (0, 1, 0), 1000.0, image_size)
    K, R, t = base.decompose()
    f = rng.uniform(600.0, 1000.0)
    K = np.array([
        [f, rng.uniform(-max_skew, max_skew), image_size[0] / 2 + rng.uniform(-30, 30)],
        [0.0, f * rng.uniform(0.95, 1.05), image_size[1] / 2 + rng.uniform(-30, 30)],
        [0.0, 0.0, 1.0],
    ])
    return Camera.from_KRt(K, R, t, image_size)


def distant_camera(rng: np.random.Generator, target: np.ndarray, model: str = "affine",
                   image_size: tuple[int, int] = (1024, 1024)) -> Camera:
    """A distant view of ``target`` (3,): a scaled orthographic camera (200–400 px per metre);
    for ``model='affine'`` with a random aspect ratio and skew (a general 8-dof camera)."""
    cam = Camera.affine_look_at(random_direction(rng), target, (0, 1, 0),
                                rng.uniform(200.0, 400.0), image_size, model=model)
    if model != "affine":
        return cam
    A = np.array([[rng.uniform(0.9, 1.1), rng.uniform(-0.1, 0.1)], [0.0, 1.0]])
    P = cam.P.copy()
    c = np.array(image_size, dtype=np.float64) / 2
    P[:2] = A @ P[:2]
    P[:2, 3] += c - A @ c  # keep the target at the image centre
    return Camera(P, "affine", image_size)


@dataclass(frozen=True, eq=False)
class Scene:
    """A seeded resection problem: ``camera`` (the truth), ``points3d`` (N, 3), exact
    ``pixels`` (N, 2) and noisy ``marks`` (N, 2), and the ``target`` (3,) used for
    viewpoints (the points' centroid)."""

    camera: Camera
    points3d: np.ndarray
    pixels: np.ndarray
    marks: np.ndarray
    target: np.ndarray


def make_scene(rng: np.random.Generator, n: int, model: str = "projective",
               sigma: float = 1.0) -> Scene:
    """``n`` random points, a close-up camera (``model='projective'``) or a distant camera of
    ``model``, and marks with Gaussian noise ``sigma`` pixels per coordinate."""
    X = random_points(rng, n)
    target = X.mean(axis=0)
    if model == "projective":
        cam = closeup_camera(rng, target)
    else:
        cam = distant_camera(rng, target, model)
    x = cam.project(X)
    return Scene(cam, X, x, x + rng.normal(0.0, sigma, size=x.shape), target)
