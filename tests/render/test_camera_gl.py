"""The P → OpenGL clip-matrix conversion (vdanim.render.camera_gl), without a GL context."""

from __future__ import annotations

import numpy as np
import pytest

from _common import look_at as look_at_P
from vdanim.errors import DegenerateInputError, InputError
from vdanim.render.camera_gl import (
    camera_axes,
    camera_matrix,
    clip_from_camera,
    depth_range,
    gl_camera,
    is_affine,
    normalize_camera,
    point_depths,
)

SIZE = (640, 480)




def affine_P(direction, scale=200.0, size=SIZE, up=(0.0, 1.0, 0.0)):
    """Rows [s·r1, tx; s·r2, ty; 0 0 0 1] for a camera looking along -direction."""
    fwd = -np.asarray(direction, float) / np.linalg.norm(direction)
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    P = np.zeros((3, 4))
    P[0, :3], P[1, :3] = scale * right, scale * down
    P[:2, 3] = np.array(size) / 2
    P[2, 3] = 1.0
    return P, np.stack([right, down, fwd])


def project(P, X):
    x = X @ P[:, :3].T + P[:, 3]
    return x[:, :2] / x[:, 2:]


def to_ndc(C, X):
    c = X @ C[:, :3].T + C[:, 3]
    return c[:, :3] / c[:, 3:], c[:, 3]


def pixels_to_ndc(x, size):
    return 2.0 * x / np.asarray(size, float) - 1.0


@pytest.fixture
def points():
    return np.random.default_rng(3).uniform(-0.5, 0.5, (40, 3)) + [0.0, 1.0, 0.0]


@pytest.mark.parametrize("scale", [1.0, -2.5, 1e-3])
def test_projective_clip_matches_P(points, scale):
    P, _ = look_at_P([1.0, 1.5, 3.0], [0.0, 1.0, 0.0])
    Pn = normalize_camera(scale * P)
    near, far = depth_range(Pn, points)
    C = clip_from_camera(Pn, SIZE, near, far)
    ndc, w = to_ndc(C, points)
    assert np.all(w > 0), "w_clip must be positive in front of the camera, whatever P's sign"
    np.testing.assert_allclose(ndc[:, :2], pixels_to_ndc(project(P, points), SIZE), atol=1e-12)
    assert np.all((ndc[:, 2] > -1) & (ndc[:, 2] < 1)), "depth range must enclose the points"
    # depth order is kept: nearer (smaller metric depth) → smaller z_ndc
    d = point_depths(Pn, points)
    order = np.argsort(d)
    assert np.all(np.diff(ndc[order, 2]) > 0)


def test_projective_depth_is_metric_and_near_far_map_to_ndc_ends():
    P, R = look_at_P([0.0, 1.0, 4.0], [0.0, 1.0, 0.0])
    Pn = normalize_camera(-7.0 * P)
    X = np.array([[0.0, 1.0, 2.0], [0.3, 1.2, -1.0]])  # 2 m and 5 m in front
    np.testing.assert_allclose(point_depths(Pn, X), [2.0, 5.0], atol=1e-12)
    C = clip_from_camera(Pn, SIZE, 2.0, 5.0)
    ndc, _ = to_ndc(C, X)
    np.testing.assert_allclose(ndc[:, 2], [-1.0, 1.0], atol=1e-12)


def test_projective_point_behind_camera_has_negative_w():
    P, _ = look_at_P([0.0, 1.0, 4.0], [0.0, 1.0, 0.0])
    C = clip_from_camera(normalize_camera(-P), SIZE, 0.1, 10.0)
    _, w = to_ndc(C, np.array([[0.0, 1.0, 6.0]]))  # 2 m behind the camera
    assert w[0] < 0


def test_convention_pixel_origin_is_the_top_left_corner():
    """Pixel (0, 0) is the top-left corner of the image, (w, h) the bottom-right one."""
    P, _ = look_at_P([0.0, 0.0, 5.0], [0.0, 0.0, 0.0])
    Pn = normalize_camera(P)
    C = clip_from_camera(Pn, SIZE, 1.0, 10.0)
    # back-project the pixel corners at depth 5 (the plane z = 0) and map them
    Kinv = np.linalg.inv(P[:, :3])
    corners = np.array([[0, 0, 1], [SIZE[0], SIZE[1], 1]], float)
    X = (Kinv @ (corners.T * 5.0) - Kinv @ P[:, 3:]).T
    ndc, _ = to_ndc(C, X)
    np.testing.assert_allclose(ndc[:, :2], [[-1, -1], [1, 1]], atol=1e-12)


@pytest.mark.parametrize("scale", [1.0, 3.0, -0.5])
def test_affine_clip_matches_P(points, scale):
    P, R = affine_P([0.4, 0.3, 1.0])
    Pn = normalize_camera(scale * P)
    assert is_affine(Pn) and Pn[2, 3] == 1.0
    near, far = depth_range(Pn, points)
    C = clip_from_camera(Pn, SIZE, near, far)
    ndc, w = to_ndc(C, points)
    np.testing.assert_allclose(w, 1.0)
    np.testing.assert_allclose(ndc[:, :2], pixels_to_ndc(project(P, points), SIZE), atol=1e-12)
    assert np.all((ndc[:, 2] > -1) & (ndc[:, 2] < 1))
    # forward is m1 × m2 (the camera's +z): depth grows along R's third row
    _, _, fwd = camera_axes(Pn)
    np.testing.assert_allclose(fwd, R[2], atol=1e-12)
    d = point_depths(Pn, points)
    np.testing.assert_allclose(np.diff(d), np.diff(points @ R[2]), atol=1e-12)


def test_camera_axes_of_KRt_are_the_rows_of_R():
    P, R = look_at_P([2.0, 0.5, -3.0], [0.0, 1.0, 0.0])
    P = P.copy()
    P[0] += 0.01 * P[1]  # a little skew: x is no longer orthogonal to y in the image
    right, down, fwd = camera_axes(normalize_camera(P))
    np.testing.assert_allclose(np.stack([right, down, fwd]), R, atol=1e-12)


def test_depth_range_for_points_behind_and_in_front():
    P, _ = look_at_P([0.0, 1.0, 4.0], [0.0, 1.0, 0.0])
    Pn = normalize_camera(P)
    X = np.array([[0.0, 1.0, 5.0], [0.0, 1.0, 0.0]])  # one 1 m behind, one 4 m in front
    near, far = depth_range(Pn, X)
    assert 0 < near < 4.0 < far
    assert depth_range(Pn, np.array([[0.0, 1.0, 6.0]])) == (1.0, 2.0)  # nothing in front


def test_gl_camera_eye_points_to_camera():
    P, _ = look_at_P([1.0, 2.0, 3.0], [0.0, 1.0, 0.0])
    cam = gl_camera(P, SIZE, np.zeros((1, 3)))
    np.testing.assert_allclose(cam.eye, [1.0, 2.0, 3.0, 1.0], atol=1e-9)
    Pa, R = affine_P([0.0, 0.0, 1.0])
    cama = gl_camera(Pa, SIZE, np.zeros((1, 3)))
    np.testing.assert_allclose(cama.eye, [0.0, 0.0, 1.0, 0.0], atol=1e-12)
    assert cama.affine and not cam.affine


def test_camera_object_is_accepted_by_duck_typing():
    from vdanim.camera import Camera

    cam = Camera.look_at([0.0, 1.0, 3.0], [0.0, 1.0, 0.0], (0, 1, 0), 500.0, SIZE)
    np.testing.assert_array_equal(camera_matrix(cam), cam.P)

    class Bare:
        P = cam.P

    np.testing.assert_array_equal(camera_matrix(Bare()), cam.P)


@pytest.mark.parametrize(
    "P, message",
    [
        (np.zeros((3, 4)), "all zeros"),
        (np.array([[1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 0]]), "neither projective"),
        (np.array([[1.0, 0, 0, 0], [2.0, 0, 0, 0], [0, 0, 0, 1]]), "parallel"),
        (np.array([[1.0, 0, 0, 0], [0, 1, 0, 0], [1, 1, 0, 1]]), "singular"),
    ],
)
def test_degenerate_cameras_are_rejected(P, message):
    with pytest.raises(DegenerateInputError, match=message):
        normalize_camera(P)


def test_bad_camera_input_is_rejected():
    with pytest.raises(InputError, match=r"\(3, 4\)"):
        camera_matrix(np.eye(3))
    bad = np.ones((3, 4))
    bad[0, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        camera_matrix(bad)
    P, _ = look_at_P([0.0, 1.0, 4.0], [0.0, 1.0, 0.0])
    with pytest.raises(DegenerateInputError, match="near < far"):
        gl_camera(P, SIZE, np.zeros((1, 3)), near=2.0, far=1.0)
