"""The numpy z-buffer (vdanim.silhouette.raster): coverage by pixel centres, depths
interpolated for affine and perspective views, the nearest surface wins."""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.camera import Camera
from vdanim.errors import InputError
from vdanim.silhouette.contour import view_depth
from vdanim.silhouette.raster import rasterize


def _inside(tri: np.ndarray, px: np.ndarray) -> np.ndarray:
    """Point-in-triangle by the signs of the three edge functions (either orientation)."""
    s = []
    for k in range(3):
        a, b = tri[k], tri[(k + 1) % 3]
        s.append((b[0] - a[0]) * (px[:, 1] - a[1]) - (b[1] - a[1]) * (px[:, 0] - a[0]))
    s = np.stack(s, 1)
    return np.all(s >= 0, 1) | np.all(s <= 0, 1)


@pytest.mark.parametrize("tri", [
    [[3.2, 4.7], [27.9, 9.1], [11.4, 25.3]],
    [[3.2, 4.7], [11.4, 25.3], [27.9, 9.1]],          # the other orientation
    [[-5.0, 2.5], [18.5, 2.5], [6.0, 40.0]],          # clipped by the image, a flat top
    [[2.0, 2.0], [30.0, 3.0], [2.5, 3.5]],            # thin
])
def test_covered_pixels_are_those_whose_centre_is_inside(tri):
    tri = np.array(tri)
    H, W = 32, 36
    r = rasterize(tri, np.ones(3), np.array([[0, 1, 2]]), (H, W), perspective=False)
    rows, cols = np.mgrid[0:H, 0:W]
    centres = np.column_stack([cols.ravel() + 0.5, rows.ravel() + 0.5])
    expect = _inside(tri, centres).reshape(H, W)
    # pixel centres exactly on an edge may go either way
    assert (r.mask != expect).sum() <= 2
    assert np.all(r.face[r.face >= 0] == 0)


def test_affine_depth_is_the_plane_through_the_corners():
    tri = np.array([[2.0, 3.0], [40.0, 6.0], [10.0, 30.0]])
    z = np.array([1.0, 3.0, 2.0])
    r = rasterize(tri, z, np.array([[0, 1, 2]]), (34, 44), perspective=False)
    A = np.column_stack([tri, np.ones(3)])
    coef = np.linalg.solve(A, z)                   # depth = a x + b y + c
    r0, r1, c0, c1 = r.window
    rows, cols = np.nonzero(r.face >= 0)
    expect = coef[0] * (cols + c0 + 0.5) + coef[1] * (rows + r0 + 0.5) + coef[2]
    np.testing.assert_allclose(r.depth[rows, cols], expect, atol=1e-12)


def test_perspective_depth_is_where_the_pixel_ray_meets_the_triangle():
    cam = Camera.look_at([0.3, 0.2, 4.0], [0.0, 0.0, 0.0], focal_px=60, image_size=(64, 48))
    X = np.array([[-1.0, -0.8, -0.5], [1.2, -0.6, 0.7], [0.1, 1.0, -0.2]])
    r = rasterize(cam.project(X), view_depth(cam, X), np.array([[0, 1, 2]]), (48, 64),
                  perspective=True)
    r0, _, c0, _ = r.window
    rows, cols = np.nonzero(r.face >= 0)
    assert rows.size > 100
    o, d = cam.ray(np.column_stack([cols + c0 + 0.5, rows + r0 + 0.5]))
    n = np.cross(X[1] - X[0], X[2] - X[0])
    lam = ((X[0] - o) @ n) / (d @ n)
    hit = o + lam[:, None] * d
    np.testing.assert_allclose(r.depth[rows, cols], view_depth(cam, hit), rtol=1e-9)


def test_the_nearest_triangle_wins_and_draw_selects():
    sq = np.array([[2.0, 2.0], [20.0, 2.0], [20.0, 20.0], [2.0, 20.0]])
    V = np.concatenate([sq, sq + 6.0])
    z = np.r_[np.full(4, 5.0), np.full(4, 2.0)]           # the second square is nearer
    F = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    r = rasterize(V, z, F, (30, 30), perspective=False)
    r0, _, c0, _ = r.window
    assert r.face[10 - r0, 10 - c0] in (2, 3) and r.depth[10 - r0, 10 - c0] == 2.0
    assert r.face[4 - r0, 4 - c0] in (0, 1) and r.depth[4 - r0, 4 - c0] == 5.0
    only_far = rasterize(V, z, F, (30, 30), perspective=False,
                         draw=np.array([True, True, False, False]))
    assert only_far.mask[10, 10] and not only_far.mask[25, 25]
    np.testing.assert_array_equal(only_far.sample(np.array([[10.5, 10.5], [-3.0, 1.0]])),
                                  [5.0, np.inf])


def test_behind_the_camera_and_outside_the_image_draw_nothing():
    F = np.array([[0, 1, 2]])
    tri = np.array([[2.0, 2.0], [20.0, 2.0], [2.0, 20.0]])
    behind = rasterize(tri, np.array([1.0, -1.0, 1.0]), F, (30, 30), perspective=True)
    assert not behind.mask.any()
    away = rasterize(tri + 100.0, np.ones(3), F, (30, 30), perspective=False)
    assert not away.mask.any() and away.mask.shape == (30, 30)


def test_bad_inputs():
    tri = np.array([[2.0, 2.0], [20.0, 2.0], [2.0, 20.0]])
    with pytest.raises(InputError, match="faces must be"):
        rasterize(tri, np.ones(3), np.array([[0.0, 1.0, 2.0]]), (9, 9), perspective=False)
    with pytest.raises(InputError, match="faces index"):
        rasterize(tri, np.ones(3), np.array([[0, 1, 3]]), (9, 9), perspective=False)
    with pytest.raises(InputError, match="depth"):
        rasterize(tri, np.ones(4), np.array([[0, 1, 2]]), (9, 9), perspective=False)
    with pytest.raises(InputError, match="draw"):
        rasterize(tri, np.ones(3), np.array([[0, 1, 2]]), (9, 9), perspective=False,
                  draw=np.array([1]))
