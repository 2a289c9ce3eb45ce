"""The model's silhouette (vdanim.silhouette.contour): contour generators where they must be
(sphere, cylinder, analytically), hidden contour points dropped, the outer silhouette, the
projected mask."""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.camera import Camera
from vdanim.errors import InputError
from vdanim.silhouette.contour import contour_edges, facing, mesh_edges, model_silhouette

from .helpers import box, cylinder, uv_sphere

SIZE = (400, 400)


def test_mesh_edges_of_closed_open_and_nonmanifold_meshes():
    V, F = uv_sphere(n_lat=8, n_lon=12)
    e = mesh_edges(F, len(V))
    assert e.closed and e.n_nonmanifold == 0
    assert e.edges.shape[0] == 3 * len(F) // 2                 # Euler: every edge twice
    assert np.all(e.faces >= 0)
    tri = mesh_edges(np.array([[0, 1, 2]]), 3)
    assert not tri.closed and np.all(tri.faces[:, 1] == -1)
    fin = mesh_edges(np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4]]), 5)   # three faces on 0–1
    assert fin.n_nonmanifold == 1 and not np.any(np.all(fin.edges == [0, 1], axis=1))
    with pytest.raises(InputError, match="faces"):
        mesh_edges(np.array([[0, 1, 5]]), 3)


def test_a_border_edge_is_always_a_contour():
    e = mesh_edges(np.array([[0, 1, 2]]), 3)
    assert contour_edges(e, np.array([1.0])).size == 3


def test_sphere_contour_under_an_affine_camera_is_the_great_circle():
    r, s = 1.0, 150.0
    V, F = uv_sphere(r, n_lat=64, n_lon=128)
    view = np.array([0.3, 0.4, 1.0])
    cam = Camera.affine_look_at(view, (0, 0, 0), scale=s, image_size=SIZE)
    sil = model_silhouette(V, F, cam, SIZE[::-1])
    v = view / np.linalg.norm(view)
    assert sil.n_points > 500
    # on the great circle perpendicular to the view (to the mesh's resolution, 2π/128 rad)
    assert np.abs(sil.points @ v).max() < 0.06
    # projected at s·r from the image of the centre, all visible, all on the outer silhouette
    c = cam.project(np.zeros(3))
    rad = np.linalg.norm(sil.pixels - c, axis=1)
    assert np.abs(rad - s * r).max() < 0.01 * s * r
    assert sil.visible.all() and sil.outer.mean() > 0.98
    # the outer normals point away from the centre
    radial = (sil.pixels - c) / rad[:, None]
    o = sil.outer
    assert np.einsum("ij,ij->i", sil.normals[o], radial[o]).min() > 0.95
    # the projected mask is the disk of radius s·r
    assert sil.mask.sum() == pytest.approx(np.pi * (s * r) ** 2, rel=0.01)


def test_sphere_contour_under_a_projective_camera_is_where_rays_graze_it():
    V, F = uv_sphere(1.0, centre=(0.2, -0.1, 0.0), n_lat=64, n_lon=128)
    eye = np.array([1.0, 2.0, 5.0])
    cam = Camera.look_at(eye, (0, 0, 0), focal_px=300, image_size=SIZE)
    sil = model_silhouette(V, F, cam, SIZE[::-1])
    c = np.array([0.2, -0.1, 0.0])
    # the tangent cone: (X − c) ⊥ (X − eye)
    a = sil.points - c
    b = sil.points - eye
    cosang = np.einsum("ij,ij->i", a, b) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
    assert np.abs(cosang).max() < 0.05
    assert sil.visible.all() and sil.outer.mean() > 0.98


def test_cylinder_contour_seen_from_the_side_is_its_two_side_lines():
    r, s = 0.5, 120.0
    V, F = cylinder(r, 2.0, n_around=128)
    cam = Camera.affine_look_at((0.0, 0.0, 1.0), (0, 0, 0), scale=s, image_size=SIZE)
    sil = model_silhouette(V, F, cam, SIZE[::-1])
    side = np.abs(sil.points[:, 1]) < 0.99                       # not on the caps' rims
    x = sil.points[side, 0]
    assert np.abs(np.abs(x) - r).max() < 0.002                   # x = ±r (cos(π/128) ≈ 1)
    assert np.abs(sil.points[side, 2]).max() < 0.05              # z ≈ 0: facing flips there
    cx = cam.project(np.zeros(3))[0]
    px = sil.pixels[side, 0]
    assert np.abs(np.abs(px - cx) - s * r).max() < 0.5
    assert sil.outer[side].all()


def test_contour_points_hidden_behind_another_part_do_not_pull():
    # a bar in front of a box, wider than it: it hides the middle of the box's left and
    # right sides
    near_V, near_F = box((-1.1, -0.2, 0.5), (1.1, 0.2, 0.9))
    far_V, far_F = box((-0.8, -0.6, -0.5), (0.8, 0.6, 0.1))
    V = np.concatenate([far_V, near_V])
    F = np.concatenate([far_F, near_F + len(far_V)])
    cam = Camera.affine_look_at((0.1, 0.05, 1.0), (0, 0, 0), scale=150, image_size=SIZE)
    sil = model_silhouette(V, F, cam, SIZE[::-1])
    far = sil.edges[:, 0] < len(far_V)
    near_only = model_silhouette(near_V, near_F, cam, SIZE[::-1])
    # the box's contour points that the bar covers (with a pixel to spare) are hidden …
    covered = near_only.raster.sample(sil.pixels) < np.inf
    probe_ok = np.ones(len(covered), bool)
    for d in ((2, 0), (-2, 0), (0, 2), (0, -2)):
        probe_ok &= near_only.raster.sample(sil.pixels + d) < np.inf
    hidden = far & covered & probe_ok
    assert hidden.sum() > 20
    assert not sil.visible[hidden].any()
    # … those it does not cover are visible and, on the box's outline, outer
    uncovered = far & (near_only.raster.sample(sil.pixels) == np.inf)
    for d in ((2, 0), (-2, 0), (0, 2), (0, -2)):
        uncovered &= near_only.raster.sample(sil.pixels + d) == np.inf
    assert uncovered.sum() > 100
    assert sil.visible[uncovered].all() and sil.outer[uncovered].mean() > 0.95
    # the bar is in front of everything: all of it visible; outer only beyond the box
    near = ~far
    assert sil.visible[near].mean() > 0.98
    far_alone = model_silhouette(far_V, far_F, cam, SIZE[::-1])
    over_box = near & (far_alone.raster.sample(sil.pixels) < np.inf)
    for d in ((2, 0), (-2, 0), (0, 2), (0, -2)):
        over_box &= far_alone.raster.sample(sil.pixels + d) < np.inf
    assert over_box.sum() > 50 and not sil.outer[over_box].any()
    assert sil.mask.sum() == (far_alone.mask | near_only.mask).sum()


def test_facing_is_positive_toward_the_camera():
    V, F = box((-1, -1, -1), (1, 1, 1), n=1)
    cam = Camera.affine_look_at((0.0, 0.0, 1.0), (0, 0, 0), scale=10, image_size=(40, 40))
    f = facing(cam, V, F)
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    np.testing.assert_array_equal(f > 1e-9, n[:, 2] > 1e-9)     # the +z faces face +z
    proj = Camera.look_at([0.0, 0.0, 5.0], [0, 0, 0], focal_px=50, image_size=(40, 40))
    np.testing.assert_array_equal(facing(proj, V, F) > 1e-9, n[:, 2] > 1e-9)


def test_bad_inputs():
    V, F = uv_sphere(n_lat=6, n_lon=8)
    cam = Camera.affine_look_at((0.0, 0.0, 1.0), (0, 0, 0), scale=10, image_size=(40, 40))
    with pytest.raises(InputError, match="Camera"):
        model_silhouette(V, F, "front", (40, 40))
    with pytest.raises(InputError, match="spacing"):
        model_silhouette(V, F, cam, (40, 40), spacing=0)
    with pytest.raises(InputError, match="vertices"):
        model_silhouette(V[:, :2], F, cam, (40, 40))
