"""Matching contour samples to the outline (vdanim.silhouette.match): along the normal to a
fraction of a pixel, outliers (distance, normals, one-to-one) rejected; the mask fields."""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.errors import InputError
from vdanim.silhouette.field import mask_field, normals_at
from vdanim.silhouette.match import match_outline
from vdanim.silhouette.segment import mask_boundary_points

H, W = 200, 220
C = np.array([110.0, 100.0])
R = 60.0


def disk(radius=R, centre=C):
    rows, cols = np.mgrid[0:H, 0:W]
    return np.hypot(cols + 0.5 - centre[0], rows + 0.5 - centre[1]) < radius


def circle(radius, n=180):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    u = np.column_stack([np.cos(a), np.sin(a)])
    return C + radius * u, u


@pytest.mark.parametrize("r", [48.0, 60.0, 71.5])
def test_samples_on_a_concentric_circle_match_the_disk_along_their_normals(r):
    field = mask_field(disk())
    p, n = circle(r)
    m = match_outline(p, n, field, max_distance=20)
    assert m.count >= 170
    # to a fraction of a pixel (a digital disk's edge strays ~0.3 px from the circle)
    np.testing.assert_allclose(m.distance, R - r, atol=0.35)
    assert abs(np.mean(m.distance) - (R - r)) < 0.1
    np.testing.assert_allclose(np.linalg.norm(m.target - C, axis=1), R, atol=0.35)
    np.testing.assert_array_equal(m.source, p[m.index])


def test_nearest_search_finds_the_same_points():
    mask = disk()
    field = mask_field(mask)
    p, n = circle(52.0)
    m = match_outline(p, n, field, max_distance=20, search="nearest",
                      boundary=mask_boundary_points(mask))
    assert m.count >= 170
    np.testing.assert_allclose(m.distance, 8.0, atol=0.5)


def test_too_far_and_opposite_normals_are_rejected():
    field = mask_field(disk())
    p, n = circle(40.0)
    assert match_outline(p, n, field, max_distance=10).count == 0        # 20 px away
    # normals pointing inward: the crossing along them goes into the figure
    q, u = circle(55.0)
    assert match_outline(q, -u, field, max_distance=20).count == 0
    # normals turned 80° from the outline's: rejected at 60°, kept at 90°
    rot = np.array([[np.cos(1.4), -np.sin(1.4)], [np.sin(1.4), np.cos(1.4)]])
    q2 = C + 59.0 * u
    tilted = u @ rot.T
    assert match_outline(q2, tilted, field, max_distance=20, max_angle=60).count == 0
    assert match_outline(q2, tilted, field, max_distance=20, max_angle=90).count > 100


def test_matches_are_one_to_one_and_trimmed():
    field = mask_field(disk())
    p, n = circle(55.0, n=90)
    twice = match_outline(np.concatenate([p, p]), np.concatenate([n, n]), field,
                          max_distance=20)
    assert twice.count == 90
    keep = match_outline(np.concatenate([p, p]), np.concatenate([n, n]), field,
                         max_distance=20, one_to_one=False)
    assert keep.count == 180
    # trim drops the farthest fraction
    far = np.concatenate([C + 55.0 * n, C + 45.0 * n])
    t = match_outline(far, np.concatenate([n, n]), field, max_distance=20, trim=0.5,
                      one_to_one=False)
    assert t.count == pytest.approx(90, abs=2)
    assert np.abs(t.distance).max() < 6.0


def test_mask_field_normals_point_out():
    mask = disk()
    field = mask_field(mask)
    p, u = circle(R)
    np.testing.assert_allclose(field.sample(p), 0.5, atol=0.15)     # a digital disk
    # σ = 1 px of blur leaves the staircase of a digital circle within ~15°
    assert np.einsum("ij,ij->i", field.normals(p), u).min() > 0.95
    local = normals_at(mask, p, sigma=1.5)
    assert np.einsum("ij,ij->i", local, u).min() > 0.99
    # a window of the image: the same normals with its origin given
    sub = mask[20:190, 30:200]
    np.testing.assert_allclose(normals_at(sub, p, 1.5, origin=(20, 30)), local, atol=1e-12)


def test_bad_options():
    field = mask_field(disk())
    p, n = circle(55.0)
    with pytest.raises(InputError, match="search"):
        match_outline(p, n, field, max_distance=5, search="closest")
    with pytest.raises(InputError, match="max_distance"):
        match_outline(p, n, field, max_distance=0)
    with pytest.raises(InputError, match="max_angle"):
        match_outline(p, n, field, max_distance=5, max_angle=200)
    with pytest.raises(InputError, match="trim"):
        match_outline(p, n, field, max_distance=5, trim=1.0)
    with pytest.raises(InputError, match="boundary"):
        match_outline(p, n, field, max_distance=5, search="nearest")
