"""vdanim.camera.geometry through the Camera methods: projection, centre, back-projected rays
(paper Eq. 3) and the closest point on a ray (paper Eq. 4), for projective and affine cameras."""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.camera import Camera
from vdanim.errors import InputError


def _cameras() -> dict[str, Camera]:
    proj = Camera.look_at((1.5, 2.0, 3.0), (0.0, 1.0, 0.0), (0, 1, 0), 900.0, (800, 600))
    K = np.array([[950.0, 3.0, 410.0], [0.0, 900.0, 290.0], [0.0, 0.0, 1.0]])
    _, R, t = proj.decompose()
    skewed = Camera.from_KRt(K, R, t)
    ortho = Camera.affine_look_at((-0.4, 0.3, 0.8), (0.0, 1.0, 0.0), (0, 1, 0), 220.0, (800, 600))
    P = ortho.P.copy()
    P[0] = 1.1 * P[0] - 0.2 * P[1]
    return {
        "projective": proj,
        "projective_skewed": skewed,
        "projective_negated": Camera(-3.0 * skewed.P),
        "orthographic": ortho,
        "affine": Camera(P, "affine"),
    }


CAMS = _cameras()
IDS = list(CAMS)


@pytest.fixture
def scene() -> np.ndarray:
    return np.random.default_rng(0).uniform([-0.5, 0.2, -0.5], [0.5, 1.8, 0.5], (20, 3))


@pytest.mark.parametrize("name", IDS)
def test_project_matches_homogeneous_product(name: str, scene: np.ndarray) -> None:
    cam = CAMS[name]
    h = np.column_stack([scene, np.ones(len(scene))]) @ cam.P.T
    np.testing.assert_allclose(cam.project(scene), h[:, :2] / h[:, 2:], rtol=1e-12)
    assert cam.project(scene[0]).shape == (2,)
    np.testing.assert_allclose(cam.project(scene[0]), cam.project(scene[:1])[0])


@pytest.mark.parametrize("name", IDS)
def test_center_is_the_null_vector(name: str) -> None:
    cam = CAMS[name]
    C = cam.center()
    assert C.shape == (4,)
    np.testing.assert_allclose(cam.P @ C, 0.0, atol=1e-9 * np.abs(cam.P).max())
    if cam.is_affine:
        assert C[3] == 0.0 and np.linalg.norm(C[:3]) == pytest.approx(1.0)
        np.testing.assert_allclose(C[:3], cam.viewpoint(), atol=1e-12)
    else:
        assert C[3] == 1.0


def test_projective_center_and_viewpoint_values() -> None:
    cam = CAMS["projective"]
    np.testing.assert_allclose(cam.center(), [1.5, 2.0, 3.0, 1.0], atol=1e-12)
    v = np.array([1.5, 1.0, 3.0]) / np.linalg.norm([1.5, 1.0, 3.0])
    np.testing.assert_allclose(cam.viewpoint((0, 1, 0)), v, atol=1e-12)
    # the viewpoint depends on the target for a finite camera
    np.testing.assert_allclose(cam.viewpoint((1.5, 2.0, 0.0)), [0, 0, 1], atol=1e-12)


@pytest.mark.parametrize("name", IDS)
def test_rays_pass_through_the_scene_points(name: str, scene: np.ndarray) -> None:
    cam = CAMS[name]
    origins, dirs = cam.ray(cam.project(scene))
    assert origins.shape == dirs.shape == (len(scene), 3)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0)
    lam = ((scene - origins) * dirs).sum(axis=1)
    np.testing.assert_allclose(origins + lam[:, None] * dirs, scene, atol=1e-9)
    if cam.is_affine:  # parallel rays along −viewpoint, origins nearest the world origin
        np.testing.assert_allclose(dirs, np.tile(-cam.viewpoint(), (len(scene), 1)), atol=1e-12)
        np.testing.assert_allclose(origins @ dirs[0], 0.0, atol=1e-9)
    else:  # from the centre, away from the camera: the scene is at positive distance
        np.testing.assert_allclose(origins, np.tile(cam.center()[:3], (len(scene), 1)))
        assert np.all(lam > 0)
    np.testing.assert_allclose(dirs @ cam.forward(), np.abs(dirs @ cam.forward()))


@pytest.mark.parametrize("name", IDS)
def test_closest_on_ray_eq4(name: str, scene: np.ndarray) -> None:
    cam = CAMS[name]
    rng = np.random.default_rng(1)
    pixels = cam.project(scene) + rng.normal(0.0, 20.0, (len(scene), 2))
    E = scene + rng.normal(0.0, 0.1, scene.shape)
    X = cam.closest_on_ray(pixels, E)
    assert X.shape == (len(scene), 3)
    np.testing.assert_allclose(cam.project(X), pixels, atol=1e-7)  # the constraints hold
    origins, dirs = cam.ray(pixels)
    lam = ((E - origins) * dirs).sum(axis=1)  # the foot of the perpendicular from E
    np.testing.assert_allclose(X, origins + lam[:, None] * dirs, atol=1e-9)
    # single pixel / point, and broadcasting one point over many pixels
    np.testing.assert_allclose(cam.closest_on_ray(pixels[3], E[3]), X[3], atol=1e-12)
    assert cam.closest_on_ray(pixels[3], E[3]).shape == (3,)
    many = cam.closest_on_ray(pixels, E[0])
    np.testing.assert_allclose(many[5], cam.closest_on_ray(pixels[5], E[0]), atol=1e-12)


def test_closest_on_ray_of_a_point_already_on_it() -> None:
    cam = CAMS["projective"]
    E = np.array([0.1, 1.2, -0.3])
    np.testing.assert_allclose(cam.closest_on_ray(cam.project(E), E), E, atol=1e-10)


def test_closest_on_ray_shape_errors() -> None:
    cam = CAMS["projective"]
    with pytest.raises(InputError, match="same number of rows"):
        cam.closest_on_ray(np.zeros((3, 2)), np.zeros((4, 3)))
    with pytest.raises(InputError, match=r"pixel must have shape \(2,?\)"):
        cam.closest_on_ray(np.zeros(3), np.zeros(3))
    with pytest.raises(InputError, match="NaN or inf"):
        cam.closest_on_ray([np.nan, 1.0], np.zeros(3))


@pytest.mark.parametrize("name", ["projective", "affine"])
def test_geometry_is_invariant_to_the_scale_of_P(name: str, scene: np.ndarray) -> None:
    cam = CAMS[name]
    other = Camera(-2.5 * cam.P, cam.model) if not cam.is_affine else Camera(4.0 * cam.P, "affine")
    px = cam.project(scene)
    np.testing.assert_allclose(other.project(scene), px, rtol=1e-12)
    np.testing.assert_allclose(other.viewpoint(), cam.viewpoint(), atol=1e-12)
    np.testing.assert_allclose(other.forward(), cam.forward(), atol=1e-12)
    for a, b in zip(other.ray(px), cam.ray(px), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-10)
    np.testing.assert_allclose(other.closest_on_ray(px, scene + 0.1),
                               cam.closest_on_ray(px, scene + 0.1), atol=1e-10)
